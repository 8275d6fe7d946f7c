"""Sweeps on a Dask distributed cluster started by the test on loopback (a scheduler
and two worker processes): the same results.csv as the local pool, a worker killed
mid-trial whose trial re-runs on the other, Ctrl-C and resume as on the local pool."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from swarmkit import SCENARIOS, dump_logs, wait_for

from swarm.launch import Fleet, free_port, swarm_cmd, wait_port
from swarm.sweep import expand, load_sweep

SWEEP = """
name = "cluster"
scenarios = ["{sc}"]
seeds = {seeds}
mode = "in-process"
[set]
time_limit = {limit}
[vary]
sharing.topology = ["global", "ring"]
{extra}"""
# Its target is too small for all to reach: every trial runs its whole time limit.
SLOW = SCENARIOS.parent / "bench" / "scenarios" / "swarm-6.toml"
WALL = ("wall_time_s", "speedup")  # the only columns that depend on the machine


@pytest.fixture
def cluster(fleet: Fleet) -> Iterator[str]:
    port = free_port()
    addr = f"127.0.0.1:{port}"
    fleet.start("scheduler", [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"])
    wait_port(port, 60)
    for name in ("w1", "w2"):
        # No nanny: a killed worker stays dead, so its trial must run on the other one.
        fleet.start(name, [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://{addr}", "--host",
                           "127.0.0.1", "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", name])
    from distributed import Client

    with Client(f"tcp://{addr}", timeout=60, set_as_default=False) as c:
        try:
            c.wait_for_workers(2, timeout=120)
        except TimeoutError:
            raise AssertionError("two dask workers did not join\n" + dump_logs(fleet)) from None
    yield addr
    # Workers before their scheduler: a worker told to stop while its scheduler is closing
    # can hang in distributed's close (a cancelled plugin removal) until SIGKILL, 3 s later.
    fleet.stop(["w1", "w2"])


def _sweep(tmp: Path, sc: Path, seeds: int, limit: float, extra: str = "") -> Path:
    p = tmp / "sweep.toml"
    p.write_text(SWEEP.format(sc=sc, seeds=seeds, limit=limit, extra=extra))
    return p


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as fh:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(fh)]


@pytest.mark.heavy(62)  # CPU s, children included (bench/suite_cpu.py)
def test_a_sweep_gives_the_same_results_csv_on_the_cluster_as_on_the_local_pool(tmp_path, cluster):
    # both controllers: the study runs the improved one, whose planner state must not leak between trials.
    # 8 s simulated (was 15): state left by a trial acts from the next one's first step, and by 8 s
    # the improved trials already differ by topology (seed 1: five of the six paths).
    sweep = _sweep(tmp_path, SCENARIOS / "paper-1-one-target.toml", 2, 8.0,
                   'controller.name = ["paper", "improved"]\n')
    sw = load_sweep(sweep)
    for name, extra in (("local", ["--jobs", "2"]), ("dask", ["--executor", f"dask://{cluster}"])):
        p = subprocess.run(swarm_cmd("experiment", str(sweep), "--out", str(tmp_path / name), *extra),
                           capture_output=True, text=True, timeout=240, check=False)
        assert p.returncode == 0, p.stderr
    local, dask = _rows(tmp_path / "local"), _rows(tmp_path / "dask")
    assert len(local) == 8 and [r["trial"] for r in local] == [t.ident for t in expand(sw)]
    assert dask == local
    assert (tmp_path / "dask" / "summary.md").read_text() == (tmp_path / "local" / "summary.md").read_text()


def _folders(out: Path) -> set[str]:
    return {p.parent.name for p in out.glob("trials/*/result.json")}


@pytest.mark.heavy(31)  # CPU s, children included (bench/suite_cpu.py)
def test_a_worker_killed_mid_trial_has_its_trial_re_run_on_the_other(tmp_path, cluster, fleet):
    from distributed import Client

    sweep, out = _sweep(tmp_path, SLOW, 2, 40.0), tmp_path / "out"
    fleet.start("sweep", swarm_cmd("experiment", str(sweep), "--out", str(out), "--executor", f"dask://{cluster}"))
    with Client(f"tcp://{cluster}", timeout=60, set_as_default=False) as c:
        names = {a: w["name"] for a, w in c.scheduler_info()["workers"].items()}

        def busy() -> tuple[str, list[str]] | None:
            for a, keys in c.processing().items():
                if keys and a in names:
                    return a, [str(k) for k in keys]
            return None

        got = wait_for(busy, 120, "a worker running a trial", step=0.05)
        assert isinstance(got, tuple)
        victim, keys = got
        done_before = _folders(out)
        fleet.signal(names[victim], signal.SIGKILL)
        fleet.children[names[victim]].proc.wait(timeout=30)
        # trial-<folder>-<8 hex>: the trials that were on the dead worker
        lost = {k.removeprefix("trial-").rsplit("-", 1)[0] for k in keys}
        assert not lost & done_before
        wait_for(lambda: len(c.scheduler_info()["workers"]) == 1, 60, "the scheduler to drop the dead worker")
    assert fleet.children["sweep"].proc.wait(timeout=240) == 0, dump_logs(fleet)
    rows = _rows(out)
    assert sorted(r["trial"] for r in rows) == sorted(t.ident for t in expand(load_sweep(sweep)))
    assert lost <= _folders(out)


@pytest.mark.heavy(38)  # CPU s, children included (bench/suite_cpu.py)
def test_an_interrupted_cluster_sweep_cancels_its_tasks_and_resumes(tmp_path, cluster, fleet):
    from distributed import Client

    sweep, out = _sweep(tmp_path, SLOW, 3, 15.0), tmp_path / "out"
    fleet.start("sweep", swarm_cmd("experiment", str(sweep), "--out", str(out), "--executor", f"dask://{cluster}"))
    wait_for(lambda: len(_folders(out)) >= 2, 240, "two finished trials")
    fleet.signal("sweep", signal.SIGINT)
    assert fleet.children["sweep"].proc.wait(timeout=60) == 130, dump_logs(fleet)
    log = (fleet.log_dir / "sweep.log").read_text()
    assert "interrupted; finished trials are kept" in log
    kept = {p: p.stat().st_mtime_ns for p in out.glob("trials/*/result.json")}
    assert 2 <= len(kept) < 6
    with Client(f"tcp://{cluster}", timeout=60, set_as_default=False) as c:
        wait_for(lambda: c.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) == 0, 60,
                 "the interrupted sweep's tasks to be cancelled")
    fleet.start("again", swarm_cmd("experiment", str(sweep), "--out", str(out), "--executor", f"dask://{cluster}"))
    assert fleet.children["again"].proc.wait(timeout=240) == 0, dump_logs(fleet)
    assert f"6 trials, {len(kept)} already done" in (fleet.log_dir / "again.log").read_text()
    assert len(_rows(out)) == 6
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # nothing finished was run again
