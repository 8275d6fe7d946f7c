"""Paper experiments 2 (obstacles) and 5 (moving target) as real multi-process runs over Zenoh."""

from __future__ import annotations

import json
import subprocess

import pytest
from swarmkit import SCENARIOS

from swarm.launch import swarm_cmd

RUNS = [
    ("paper-2-one-target-obstacles", "paper", 1),
    ("paper-2-one-target-obstacles", "improved", 1),
    ("paper-5-moving-target", "paper", 1),
    ("paper-5-moving-target", "improved", 1),
]


@pytest.mark.parametrize(("name", "controller", "seed"), RUNS, ids=[f"{n}-{c}" for n, c, _ in RUNS])
def test_every_robot_reaches_with_no_obstacle_collision(tmp_path, name, controller, seed):
    scenario = tmp_path / f"{name}.toml"
    text = (SCENARIOS / f"{name}.toml").read_text()
    scenario.write_text(text.replace('name = "paper"  # or "improved"', f'name = "{controller}"'))
    assert f'name = "{controller}"' in scenario.read_text()
    out = tmp_path / "out"
    proc = subprocess.run(swarm_cmd("run", str(scenario), "--out", str(out), "--seed", str(seed)),
                          check=False, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == controller
    assert s["all_reached"], s["reach_time_s"]
    assert s["collisions"]["robot_obstacle"] == 0
    assert s["collisions"]["robot_wall"] == 0
    if name.endswith("moving-target"):
        tr = s["tracking"]
        assert tr["started_s"] is not None and len(tr["mean_distance_cm"]) == 6
        assert max(tr["inside_fraction"]) > 0.0
    assert (out / "snapshots.png").exists() and (out / "trajectories.png").exists()
