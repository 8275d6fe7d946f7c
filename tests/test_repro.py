"""Lockstep over Zenoh with the CPU loaded by another process: every run identical
to the in-memory one. The suite runs 2; bench/repro.py runs the issue's 30."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from swarmkit import SCENARIOS

from swarm.launch import swarm_cmd
from world.local import run_local
from world.scenario import load_scenario

SHORT = (SCENARIOS / "paper-1-one-target.toml").read_text().replace("time_limit = 300.0", "time_limit = 8.0")
SAME = ("reach_time_s", "path_length_cm", "collisions", "steps", "reflex_steps")


def figures(s: dict) -> dict:
    return {k: s[k] for k in SAME} | {"gbest": {k: v for k, v in s["gbest"].items() if k != "gbest_delay_sum_s"}}


@pytest.mark.heavy(29)  # CPU s, children included (bench/suite_cpu.py)
def test_same_seed_over_zenoh_under_load_is_the_in_memory_run(tmp_path):
    sc = tmp_path / "short.toml"
    sc.write_text(SHORT)
    assert "time_limit = 8.0" in SHORT
    ref = figures(run_local(load_scenario(sc, 5))[0])
    assert ref["gbest"]["gbest_heard"] > 500  # claims flow every step: room for them to overtake
    # The two runs go at once, beside the burner: each loads the CPU for the other too (more
    # load than one run at a time, in half the wall, and the burner burns half as long).
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    runs: list[subprocess.Popen[bytes]] = []
    logs = [tmp_path / f"run{i}.log" for i in range(2)]
    try:
        for i, log in enumerate(logs):
            with log.open("wb") as fh:
                cmd = swarm_cmd("run", str(sc), "--seed", "5", "--out", str(tmp_path / f"run{i}"))
                runs.append(subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT))
        for r in runs:
            r.wait(timeout=180)
    finally:
        for p in [burner, *runs]:
            if p.poll() is None:
                p.kill()
            p.wait()
    for i, (r, log) in enumerate(zip(runs, logs, strict=True)):
        assert r.returncode == 0, log.read_text(errors="replace")[-2000:]
        assert figures(json.loads((tmp_path / f"run{i}" / "summary.json").read_text())) == ref, f"run {i} differs"
