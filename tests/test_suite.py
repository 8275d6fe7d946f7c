"""The benchmark suite (scenarios/bench) in the test suite: a handful of fast scenarios,
several seeds each, in-process; and `swarm compare` writing where it is told."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import msgspec
import pytest

from swarm import compare
from swarm.cli import parser
from world.local import run_local
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "scenarios" / "bench"
FAST = ["lone-small", "tiny-arena"]  # small arenas: a few simulated seconds each


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("name", FAST)
def test_improved_reaches_every_target_without_touching_anything(name, seed):
    sc = load_scenario(BENCH / f"{name}.toml", seed=seed)
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
    summary, _ = run_local(sc)
    assert summary["all_reached"], summary["reach_time_s"]
    assert summary["collisions"] == {"robot_robot": 0, "robot_wall": 0, "robot_obstacle": 0}
    assert summary["lower_bound_s"] <= summary["time_to_all_reached_s"]


def test_the_suite_is_varied_enough():
    found = compare.suite(BENCH)
    assert len(found) >= 20
    scenarios = [load_scenario(p) for p in found]
    assert {s.robots for s in scenarios} >= {1, 20}
    assert {len(s.targets) for s in scenarios} >= {1, 2, 3}
    assert any(any(t.path for t in s.targets) for s in scenarios)
    assert min(s.limits.width for s in scenarios) == 100.0 and max(s.limits.width for s in scenarios) == 500.0


def test_compare_writes_to_an_output_folder_not_the_shipped_docs(tmp_path):
    assert parser().parse_args(["compare"]).out == Path("out/compare/results.md")
    shipped = (ROOT / "docs" / "results.md").read_text()
    out = tmp_path / "cmp" / "results.md"
    cfg = compare.CompareConfig(seeds=1, out=out, workers=1, scenarios=(BENCH / "lone-small.toml",),
                                controllers=("improved", f"{ROOT / 'examples' / 'adaptive_pso.py'}:AdaptivePSO"))
    body = compare.run(cfg)
    assert out.read_text() == body and "| lone-small | improved | 1/1 |" in body
    trials = [json.loads(line) for line in (tmp_path / "cmp" / "trials.jsonl").read_text().splitlines()]
    assert [t["controller"] for t in trials] == list(cfg.controllers)
    assert (ROOT / "docs" / "results.md").read_text() == shipped
    again = tmp_path / "again.md"
    assert compare.render_saved([tmp_path / "cmp" / "trials.jsonl"], again) == 0
    assert "| lone-small | improved | 1/1 |" in again.read_text()


def test_two_robots_standing_by_each_other_do_not_wait_for_ever():
    """Paper-1 seed 20 starts robots 4 and 5 inside each other's gap, 5 by the wall. Before
    the stall rule both pivoted on the spot for the whole 150 s; now a robot standing beside
    one that stands too leaves it (docs/results.md, rounds 9 and 10)."""
    sc = load_scenario(ROOT / "scenarios" / "paper-1-one-target.toml", seed=20)
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
    summary, _ = run_local(sc)
    assert summary["all_reached"], summary["reach_time_s"]
    assert summary["collisions"] == {"robot_robot": 0, "robot_wall": 0, "robot_obstacle": 0}
    assert summary["time_to_all_reached_s"] < 40.0  # the others take 20-27 s on seeds 1-10
