"""The CLI explains itself: help on every flag, --version, --set, scenario check, progress."""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import tomllib
from pathlib import Path

import pytest
from swarmkit import SCENARIOS

from agents.config import ConfigError
from swarm import cli, overrides
from swarm.launch import swarm_cmd
from swarm.progress import Progress


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    out: dict[str, argparse.ArgumentParser] = {}
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                out[name] = sp
                out |= {f"{name} {k}": v for k, v in _subparsers(sp).items()}
    return out


def test_every_subcommand_and_flag_has_help() -> None:
    p = cli.parser()
    subs = _subparsers(p)
    assert {"run", "view", "echo", "hz", "replay", "plot", "scenario", "experiment"} <= set(subs)
    top = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    assert all(c.help for c in top._choices_actions), "a subcommand without help"
    missing = [f"{name} {a.option_strings or a.dest}" for name, sp in subs.items() for a in sp._actions
               if not isinstance(a, argparse._HelpAction) and not a.help]
    assert not missing, missing


def test_top_level_help_is_for_users_and_version_prints(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert "swarm demo" in out and "Parse, build the config" not in out
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("swarm 0.")


def test_tracker_calibrate_help_is_its_own(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["tracker", "calibrate", "--help"])
    out = capsys.readouterr().out
    assert "--square-size" in out and "--dump" not in out and "--connect" not in out
    with pytest.raises(SystemExit):
        cli.main(["tracker", "--help"])
    assert "--square-size" not in capsys.readouterr().out


def test_tracker_without_an_action_still_tracks() -> None:
    a = cli.parser().parse_args(cli._default_action(["tracker", "--camera", "0", "--arena", "a.toml"]))
    assert a.action == "track" and a.camera == "0" and a.func.__name__ == "tracker"


def test_overrides_set_nested_keys_array_items_and_bare_words() -> None:
    data = {"robots": {"count": 6}, "targets": [{"x": 1.0}, {"x": 2.0}]}
    got = overrides.apply(data, ["robots.count=12", "controller.name=improved", "controller.w=0.7",
                                 "targets.1.x=5", "robots.home=[0, 0, 10, 10]"])
    assert got == {"robots": {"count": 12, "home": [0, 0, 10, 10]}, "controller": {"name": "improved", "w": 0.7},
                   "targets": [{"x": 1.0}, {"x": 5}]}
    assert data["robots"]["count"] == 6  # the input is not changed
    for bad in ("robots.count", "=3", "robots..count=1", "targets.7.x=1", "robots.count.x=1"):
        with pytest.raises(ConfigError, match="--set"):
            overrides.apply(data, [bad])


def test_run_with_set_overrides_records_the_scenario_it_ran(tmp_path: Path) -> None:
    out = tmp_path / "run"
    p = subprocess.run(swarm_cmd("run", str(SCENARIOS / "paper-1-one-target.toml"), "--in-process", "--out", str(out),
                                 "--set", "robots.count=3", "--set", "controller.name=improved",
                                 "--set", "time_limit=4"), check=False, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == 3 and summary["controller"] == "improved" and summary["sim_time_s"] <= 4.0
    ran = tomllib.loads((out / "scenario.toml").read_text())
    assert ran["robots"]["count"] == 3 and ran["time_limit"] == 4


def test_camera_without_hil_is_refused_before_anything_runs(tmp_path: Path) -> None:
    from swarm.run import RunConfig, run

    with pytest.raises(ConfigError, match="--camera runs with --hil"):
        run(RunConfig(SCENARIOS / "paper-1-one-target.toml", tmp_path / "out", in_process=True, camera=True))
    assert not (tmp_path / "out").exists()


def test_scenario_check_validates_without_running(tmp_path: Path) -> None:
    ok = subprocess.run(swarm_cmd("scenario", "check", str(SCENARIOS / "paper-5-moving-target.toml")),
                        check=False, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "ok: paper-5-moving-target" in ok.stdout and "1 moving" in ok.stdout
    bad = subprocess.run(swarm_cmd("scenario", "check", str(SCENARIOS / "paper-5-moving-target.toml"),
                                   "--set", "controller.w=9"), check=False, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert "paper-5-moving-target.toml (with --set): controller.w: must be <= 1.5" in bad.stderr
    typo = tmp_path / "typo.toml"
    typo.write_text("robot_count = 3\n" + (SCENARIOS / "paper-1-one-target.toml").read_text())  # a top-level key
    bad = subprocess.run(swarm_cmd("scenario", "check", str(typo)), check=False, capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and f"{typo}: robot_count: unknown key" in bad.stderr, bad.stderr


def test_experiment_takes_set_overrides_of_the_sweep(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('name = "tiny"\nscenarios = ["paper-1-one-target.toml"]\nseeds = 5\nmode = "in-process"\n'
                     '[set]\ntime_limit = 60.0\n[vary]\nsharing.topology = ["global", "ring"]\n')
    # The copy in --out must still find the scenario beside the original sweep.
    (tmp_path / "paper-1-one-target.toml").write_text((SCENARIOS / "paper-1-one-target.toml").read_text())
    out = tmp_path / "out"
    p = subprocess.run(swarm_cmd("experiment", str(sweep), "--out", str(out), "--jobs", "1",
                                 "--set", "seeds=1", "--set", "set.time_limit=3"),
                       check=False, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    trials = sorted(out.glob("trials/*/scenario.toml"))
    assert len(trials) == 2  # 1 seed x 2 topologies, not 5 x 2
    assert all(tomllib.loads(t.read_text())["time_limit"] == 3 for t in trials)
    assert "\r" not in p.stderr  # progress as whole lines when stderr is not a terminal


def test_progress_prints_whole_lines_when_not_a_terminal() -> None:
    buf = io.StringIO()
    bar = Progress(100, "trials", "study", stream=buf, period=3600)
    for i in range(1, 100):
        bar.update(i)
    bar.close("2 failed")
    assert "\r" not in buf.getvalue()
    assert buf.getvalue().splitlines() == ["study: 1/100 trials", "study: 99/100 trials  2 failed"]


def test_a_run_s_progress_in_a_log_file_is_lines(tmp_path: Path) -> None:
    p = subprocess.run(swarm_cmd("run", str(SCENARIOS / "paper-1-one-target.toml"), "--out", str(tmp_path / "o"),
                                 "--set", "time_limit=3"), check=False, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "\r" not in p.stderr
    assert any(line.endswith("reached 0/6  alive 6") or "s simulated" in line for line in p.stderr.splitlines())
