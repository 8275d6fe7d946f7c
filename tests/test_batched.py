"""In-process, a step's sensor reports and a frame's commands go between the world and
the agents' group as one item each way (agents/membus.py `Reports`, `Commands`): the
same run to the bit as a put per robot, every put a tap hears included."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from agents import const
from world.local import swarm_bus, swarm_nodes
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
WALL = ("wall_time_s", "speedup")


def _run(sc, batched: bool, freeze: tuple[float, float] | None = None):
    """Every put a tap hears, the trail, summary, each agent's figures, and how the bus
    carried the batches; `freeze`: agent 2 frozen from, and thawed at, these sim times."""
    world, agents = swarm_nodes(sc)
    puts: list[tuple[str, bytes, float]] = []
    bus = swarm_bus(world, agents, lambda k, p, now: puts.append((k, p, now)), batched=batched)
    if freeze is not None:
        bus.run(until=lambda: world.arena.t >= freeze[0])
        bus.freeze(agents[2])
        bus.pump(until=lambda: world.arena.t >= freeze[1])
        bus.thaw(agents[2])
        bus.pump()
    else:
        bus.run()
    stats = [(a.stats().figures, a.stats().dropped, sorted(a.core.gbest.items())) for a in agents]
    summary = {k: v for k, v in (world.summary or {}).items() if k not in WALL}
    return puts, np.array(world.arena.trail), summary, stats, bus.batches


def _same(sc, freeze: tuple[float, float] | None = None) -> dict[str, int]:
    one, whole = _run(sc, False, freeze), _run(sc, True, freeze)
    assert one[4] == {"whole": 0, "one_by_one": 0}
    assert [k for k, _, _ in one[0]] == [k for k, _, _ in whole[0]]
    assert one[0] == whole[0], "every report, frame, claim and command, byte for byte and at the same time"
    assert np.array_equal(one[1], whole[1])
    assert one[2] == whole[2]
    assert one[3] == whole[3]
    if freeze is None:  # a step's reports and a frame's commands, every step
        assert whole[4] == {"whole": 2 * whole[2]["steps"], "one_by_one": 0}, whole[4]
    return whole[4]


@pytest.mark.parametrize("name", ["paper-2-one-target-obstacles.toml", "paper-5-moving-target.toml"])
def test_six_robots_stepping_together_run_the_same_batched(monkeypatch, name):
    monkeypatch.setattr(const, "STEP_TOGETHER_MIN", 2)
    _same(dataclasses.replace(load_scenario(ROOT / "scenarios" / name), time_limit=12.0))


def test_a_crowd_of_100_runs_the_same_batched():
    sc = dataclasses.replace(load_scenario(ROOT / "bench" / "scenarios" / "swarm-100.toml"), time_limit=3.0)
    _same(sc)


def test_a_frozen_agent_makes_the_bus_put_one_by_one_and_the_run_stays_the_same(monkeypatch):
    """While agent 2 is frozen its report and command are not delivered (the world waits
    out its lockstep timeout), so the batches go one by one; once thawed, whole again."""
    monkeypatch.setattr(const, "STEP_TOGETHER_MIN", 2)
    sc = dataclasses.replace(load_scenario(ROOT / "scenarios" / "paper-1-one-target.toml"), time_limit=6.0)
    got = _same(sc, freeze=(1.0, 1.5))
    assert got["one_by_one"] > 0 and got["whole"] > 0, got
