"""Experiments end to end: both modes agree, faults act as stated, sweeps resume,
recordings replay to the same poses."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from swarmkit import SCENARIOS, client_args, wait_for

from agents.bus import session_for
from agents.config import ZenohConfig
from swarm.launch import swarm_cmd
from swarm.recording import frames, pose_track, recording

FAULTY = """
name = "faulty"
seed = 5
time_limit = {limit}
[arena]
width = 200.0
height = 150.0
[robots]
count = 6
home = [0.0, 0.0, 50.0, 40.0]
[[targets]]
x = 160.0
y = 110.0
radius = 25.0
[sharing]
topology = "radius"
radius = 30.0
loss = 0.3
delay = 0.2
jitter = 0.1
"""


def _run(tmp: Path, name: str, *extra: str) -> tuple[dict, np.ndarray]:
    sc = tmp / "faulty.toml"
    if not sc.exists():
        sc.write_text(FAULTY.format(limit=20.0))
    out, rec = tmp / name, tmp / f"{name}.mcap"
    subprocess.run(swarm_cmd("run", str(sc), "--out", str(out), "--record", str(rec), *extra),
                   check=True, capture_output=True, timeout=120)
    return json.loads((out / "summary.json").read_text()), pose_track(frames(rec))[1]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, np.ndarray]:
    """The faulty scenario in-process, recorded, once for the module: the reference of the
    Zenoh run below and the recording the replay test plays back."""
    tmp = tmp_path_factory.mktemp("inproc")
    return (tmp, *_run(tmp, "local", "--in-process"))


def test_zenoh_and_in_process_give_the_same_trajectory_with_faults_and_hosted_agents(tmp_path, in_process):
    # Agents hosted three to a process over Zenoh against the in-process mode; radius
    # topology, loss, delay and jitter on: every draw must land the same in both.
    zs, zt = _run(tmp_path, "zenoh", "--per-process", "3")
    _, ls, lt = in_process
    assert zt.shape == lt.shape == (500, 6, 3)
    assert np.array_equal(zt, lt)
    assert zs["reach_time_s"] == ls["reach_time_s"] and zs["path_length_cm"] == ls["path_length_cm"]
    delay = "gbest_delay_sum_s"
    assert {k: v for k, v in zs["gbest"].items() if k != delay} == {k: v for k, v in ls["gbest"].items() if k != delay}
    assert abs(zs["gbest"][delay] - ls["gbest"][delay]) < 1e-6  # summed in another order
    # ... and the faults did what the scenario says, over the real transport.
    g = zs["gbest"]
    linked = g["gbest_heard"] - g["gbest_out_of_range"]
    assert g["gbest_out_of_range"] > 0
    assert abs(g["gbest_lost"] / linked - 0.3) < 0.05, g
    assert g["gbest_delivered"] <= linked - g["gbest_lost"]  # the rest were still held at the end
    mean_delay = g["gbest_delay_sum_s"] / g["gbest_delivered"]
    assert 0.2 + 0.04 <= mean_delay <= 0.2 + 0.1 + 0.04, mean_delay  # delay + mean jitter + one frame


def test_record_then_replay_gives_the_same_poses(tmp_path, fleet, router, in_process):
    rec_dir, _, original = in_process
    again = tmp_path / "again.mcap"
    with session_for(ZenohConfig(mode="client", connect=(router,))) as s, recording(s, again) as log:
        # The recorder's subscription must reach the router before the replay starts.
        wait_for(lambda: s.put("swarm/probe", b"") or log.count > 0, 10, "the recorder's subscription")
        probes = log.count
        fleet.start("replay", swarm_cmd("replay", str(rec_dir / "local.mcap"), "--speed", "20",
                                        *client_args(router)))
        fleet.children["replay"].proc.wait(timeout=60)
        assert fleet.children["replay"].proc.returncode == 0
        # Claims count too, so wait for the frames themselves: the last ones can still be in flight.
        wait_for(lambda: log.count >= probes + 500 * 6 * 2 + 500 and log.frames >= 500, 30, "every replayed message")
    got = frames(again)
    assert [f.seq for f in got] == list(range(500))
    assert np.array_equal(pose_track(got)[1], original)
    made = subprocess.run(swarm_cmd("plot", str(again), "--out", str(tmp_path / "plots")),
                          check=True, capture_output=True, text=True, timeout=60)
    assert "trajectories.png" in made.stdout
    assert (tmp_path / "plots" / "snapshots.png").stat().st_size > 10_000


SWEEP = """
name = "small"
scenarios = ["{sc}"]
seeds = {seeds}
mode = "in-process"
[set]
time_limit = {limit}
sharing.loss = 0.2
[vary]
sharing.topology = ["global", "ring"]
"""


def _sweep(tmp: Path, seeds: int, limit: float, scenario: Path = SCENARIOS / "paper-1-one-target.toml") -> Path:
    p = tmp / "sweep.toml"
    p.write_text(SWEEP.format(sc=scenario, seeds=seeds, limit=limit))
    return p


# Its target is too small for all to reach, so every trial runs its full time limit and the
# sweep is still going when the test interrupts it, however fast the controllers get.
SLOW = SCENARIOS.parent / "bench" / "scenarios" / "swarm-6.toml"


def _rows(out: Path) -> list[dict]:
    with (out / "results.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_small_sweep_in_both_modes_gives_the_same_results(tmp_path):
    sweep = _sweep(tmp_path, 1, 15.0)
    by_mode = {}
    for mode in ("in-process", "zenoh"):
        out = tmp_path / mode
        p = subprocess.run(swarm_cmd("experiment", str(sweep), "--out", str(out), "--mode", mode),
                           check=False, capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        rows = _rows(out)
        assert [r["sharing.topology"] for r in rows] == ["global", "ring"]
        assert {r["mode"] for r in rows} == {mode}
        by_mode[mode] = [{k: r[k] for k in ("reach_time_s", "path_length_cm", "gbest.gbest_lost")} for r in rows]
        cells = (out / "summary.md").read_text().split("## Comparisons")[0]
        assert cells.count("| paper-1-one-target |") == 2  # one row per cell
        assert (out / "sharing_topology.png").stat().st_size > 10_000
    assert by_mode["in-process"] == by_mode["zenoh"]


def test_interrupted_sweep_resumes_without_losing_or_redoing_trials(tmp_path):
    sweep, out = _sweep(tmp_path, 3, 15.0, SLOW), tmp_path / "out"
    proc = subprocess.Popen(swarm_cmd("experiment", str(sweep), "--out", str(out), "--jobs", "1"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(list(out.glob("trials/*/result.json"))) >= 2, 90, "two finished trials")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    done = {p: p.stat().st_mtime_ns for p in out.glob("trials/*/result.json")}
    assert 2 <= len(done) < 6
    assert len(_rows(out)) == len(done), "results.csv is written on interrupt too"
    again = subprocess.run(swarm_cmd("experiment", str(sweep), "--out", str(out), "--jobs", "2"),
                           check=False, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"{len(done)} already done" in again.stderr
    assert all(p.stat().st_mtime_ns == t for p, t in done.items()), "finished trials were not rerun"
    rows = _rows(out)
    assert len(rows) == 6 and len({r["trial"] for r in rows}) == 6
