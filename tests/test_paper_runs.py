"""Paper experiments 2 (obstacles) and 5 (moving target), both controllers, in-process:
the same world and agent nodes as over Zenoh on the in-memory bus, whose runs are the
Zenoh runs exactly (test_experiment.py, test_repro.py). The full paper run over Zenoh is
test_swarm.py's."""

from __future__ import annotations

import pytest
from swarmkit import SCENARIOS

from world.local import run_local
from world.scenario import load_scenario

RUNS = [
    ("paper-2-one-target-obstacles", "paper", 1),
    ("paper-2-one-target-obstacles", "improved", 1),
    ("paper-5-moving-target", "paper", 1),
    ("paper-5-moving-target", "improved", 1),
]
# paper-5 improved: 2093 steps at ~19 ms a step of the improved controller, 40 CPU s in-process
# (5 for the paper controller). Unmarked, it came last in its worker's slice and ran alone.
HEAVY = {("paper-5-moving-target", "improved"): 45}  # CPU s, children included (bench/suite_cpu.py)


@pytest.mark.parametrize(("name", "controller", "seed"), [
    pytest.param(n, c, s, id=f"{n}-{c}", marks=[pytest.mark.heavy(HEAVY[n, c])] if (n, c) in HEAVY else [])
    for n, c, s in RUNS])
def test_every_robot_reaches_with_no_obstacle_collision(tmp_path, pictures, name, controller, seed):
    scenario = tmp_path / f"{name}.toml"
    text = (SCENARIOS / f"{name}.toml").read_text()
    scenario.write_text(text.replace('name = "paper"  # or "improved"', f'name = "{controller}"'))
    assert f'name = "{controller}"' in scenario.read_text()
    out = tmp_path / "out"
    s, _ = run_local(load_scenario(scenario, seed), out)
    assert s["controller"] == controller
    assert s["all_reached"], s["reach_time_s"]
    assert s["collisions"]["robot_obstacle"] == 0
    assert s["collisions"]["robot_wall"] == 0
    if name.endswith("moving-target"):
        tr = s["tracking"]
        assert tr["started_s"] is not None and len(tr["mean_distance_cm"]) == 6
        assert max(tr["inside_fraction"]) > 0.0
    assert (out / "snapshots.png").exists() and (out / "trajectories.png").exists()
