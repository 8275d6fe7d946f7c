"""The paper controllers of a process stepped together as arrays (agents/vecpaper.py)
give the commands each one's scalar `step` gives, to the bit."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from agents import const
from agents.membus import MemoryBus
from world.local import swarm_nodes
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def _run(sc, together: bool):
    """Every put (key, payload bytes) of an in-process run, its trail, summary and each agent's stats."""
    world, agents = swarm_nodes(sc, together=together)
    puts: list[tuple[str, bytes]] = []
    MemoryBus([*agents, world], lambda k, p, _now: puts.append((k, p))).run()
    stats = [(a.stats().figures, a.stats().dropped, sorted(a.core.gbest.items())) for a in agents]
    summary = {k: v for k, v in (world.summary or {}).items() if k not in ("wall_time_s", "speedup")}
    return puts, np.array(world.arena.trail), summary, stats, agents[0].group


def _same(sc, monkeypatch):
    alone = _run(sc, False)
    monkeypatch.setattr(const, "STEP_TOGETHER_MIN", 2)
    together = _run(sc, True)
    assert alone[4] is None and together[4] is not None, "one run each way"
    assert [k for k, _ in alone[0]] == [k for k, _ in together[0]]
    assert alone[0] == together[0], "every command and claim, byte for byte"
    assert np.array_equal(alone[1], together[1])
    assert alone[2:4] == together[2:4]
    assert together[4].batch.planned["arrays"] > 0 and together[4].batch.planned["alone"] > 0, \
        together[4].batch.planned  # pBest and the claim as arrays, and by each controller's plan
    return together[4].batch.finished


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "scenarios").glob("paper-*.toml")))
def test_paper_scenarios_step_together_to_the_bit(monkeypatch, name):
    sc = dataclasses.replace(load_scenario(ROOT / "scenarios" / name), time_limit=20.0)
    finished = _same(sc, monkeypatch)
    assert finished["arrays"] > 100, finished
    if "obstacles" in name:
        assert finished["alone"] > 0, "the drift round an obstacle went through the scalar end"


def test_a_crowd_steps_together_to_the_bit(monkeypatch):
    """100 robots packed near home: draws again, steps aside, many neighbours."""
    sc = dataclasses.replace(load_scenario(ROOT / "bench" / "scenarios" / "swarm-100.toml"), time_limit=6.0)
    finished = _same(sc, monkeypatch)
    assert finished["arrays"] > 10_000, finished


def test_numpy_cos_and_sin_are_maths_here():
    """The corridor tests take numpy's cos and sin (agents/vecpaper.py): on the machine
    the suite runs on they must give math's bits, or the runs above could drift apart."""
    import math

    a = np.random.default_rng(2).uniform(-4 * math.pi, 4 * math.pi, 200_000)
    assert np.array_equal(np.cos(a), [math.cos(x) for x in a.tolist()])
    assert np.array_equal(np.sin(a), [math.sin(x) for x in a.tolist()])


def test_a_host_of_100_agents_over_zenoh_is_the_in_process_run(tmp_path):
    """`swarm agent --ids` with 100 agents: one get to join, one peer watcher, the
    controllers stepped together, the calmed collector; lockstep over Zenoh gives the
    in-process run's figures."""
    import json
    import subprocess

    from swarm.launch import swarm_cmd
    from world.local import run_local

    text = (ROOT / "bench" / "scenarios" / "swarm-100.toml").read_text().replace("time_limit = 60.0",
                                                                                 "time_limit = 2.0")
    assert "time_limit = 2.0" in text
    sc = tmp_path / "s100.toml"
    sc.write_text(text)
    same = ("steps", "path_length_cm", "collisions", "reflex_steps")
    ref, _ = run_local(load_scenario(sc))
    out = tmp_path / "run"
    subprocess.run(swarm_cmd("run", str(sc), "--per-process", "100", "--out", str(out)), check=True,
                   capture_output=True, timeout=240)
    got = json.loads((out / "summary.json").read_text())
    assert {k: got[k] for k in same} == {k: ref[k] for k in same}
    gbest = {k: v for k, v in ref["gbest"].items() if k != "gbest_delay_sum_s"}
    assert {k: got["gbest"][k] for k in gbest} == gbest
    assert got["steps"] == 50 and got["missed_commands"] == 0


def _faulty_run(sc, together: bool):
    """An in-process run with a replayed frame and a broken one put on the frame key
    after step 20: every put, and each agent's figures and drop counts."""
    from agents import keys

    world, agents = swarm_nodes(sc, together=together)
    puts: list[tuple[str, bytes]] = []
    bus = MemoryBus([*agents, world], lambda k, p, _now: puts.append((k, p)))
    bus.run(until=lambda: world.arena.k >= 20)
    last = next(p for k, p in reversed(puts) if k == keys.FRAME)
    bus.inject(keys.FRAME, last)  # a replay: every agent drops it, none answers twice
    bus.inject(keys.FRAME, b"\xc1 not msgpack")
    bus.pump()
    return puts, [(a.stats().figures, a.stats().dropped) for a in agents], agents[0].group


def test_a_group_drops_a_replayed_and_a_broken_frame_as_each_agent_alone(monkeypatch):
    """The group's one frame check (agents/together.py) counts a replay and a bad frame
    in every agent, as each agent's own check does, and the run goes on the same."""
    sc = dataclasses.replace(load_scenario(ROOT / "scenarios" / "paper-1-one-target.toml"), time_limit=2.0)
    alone = _faulty_run(sc, False)
    monkeypatch.setattr(const, "STEP_TOGETHER_MIN", 2)
    together = _faulty_run(sc, True)
    assert alone[2] is None and together[2] is not None
    assert alone[0] == together[0]
    assert alone[1] == together[1]
    dropped = together[1][0][1]
    assert all(f["replayed_frames"] == 1 for f, _ in together[1])
    assert dropped["swarm/frame"] == 2 * sc.robots, dropped  # the host's one count: each agent's replay and bad frame


@pytest.mark.parametrize("resample", [0, 1, 3, 10, 40, 100])
def test_drawing_again_in_one_pass_is_the_loop_of_draws(resample):
    """PaperBatch's one-pass redraw (`_redraw`, `_peek`) against the scalar loop of
    PaperController.step on the same plans: robots crowded round every agent, so many
    draw again, some all `resample` times; over steps, so the values ahead run past a
    refill. Commands, velocities and every generator's next value the same; and the
    same again from `wheels`, the decisions as (left, right, claim) only."""
    import math

    import msgspec

    from agents.config import ControllerConfig
    from agents.controllers import PaperController, Plan
    from agents.messages import GBest
    from agents.registry import make_controller
    from agents.vecpaper import PaperBatch

    cfg = msgspec.structs.replace(ControllerConfig(), resample=resample)
    n = 40
    batch = PaperBatch([make_controller(cfg, 7, i) for i in range(n)])  # type: ignore[list-item]
    alone: list[PaperController] = [make_controller(cfg, 7, i) for i in range(n)]  # type: ignore[misc]
    bare = PaperBatch([make_controller(cfg, 7, i) for i in range(n)])  # type: ignore[list-item]
    rng = np.random.default_rng(resample)
    redrawn = 0
    for step in range(30):
        plans = []
        for i in range(n):
            p = (float(rng.uniform(50, 250)), float(rng.uniform(50, 250)))
            claim = GBest(0, i, 80.0, p[0], p[1], step * 0.04) if i % 3 == 0 else None
            near = rng.uniform(-20, 20, (int(rng.integers(0, 9)), 2)).tolist()
            robots = [(p[0] + dx, p[1] + dy) for dx, dy in near]
            plans.append(Plan(p, (p[0] + 30.0, p[1] + 5.0), (p[0] + 60.0, p[1] - 20.0), 80.0,
                              float(rng.uniform(-math.pi, math.pi)), 0, claim, robots,
                              float(rng.uniform(-math.pi, math.pi)), step * 0.04))
        want = []
        for c, pl in zip(alone, plans, strict=True):  # PaperController.step after its plan
            v = c._draw(pl.p, pl.pb, pl.gb)
            for k in range(c.cfg.resample):
                if not c.blocked(pl, c._direction(v, pl.theta)):
                    break
                redrawn += k == 0
                v = c._draw(pl.p, pl.pb, pl.gb)
            want.append(c.finish(pl, v, c._direction(v, pl.theta)))
        assert batch.step(list(range(n)), list(plans)) == want, step
        assert [c.velocity for c in batch.ctrls] == [c.velocity for c in alone]
        assert bare.wheels(list(range(n)), list(plans)) == [(d.left, d.right, d.claim) for d in want], step
        assert [c.velocity for c in bare.ctrls] == [c.velocity for c in alone]
    assert redrawn > (50 if resample else -1), redrawn
    # What each generator gives next is the same: the batch took as many values as the loop
    for r, (b, c) in enumerate(zip(batch.ctrls, alone, strict=True)):
        left = batch.buf[r, batch.at[r]:batch.end[r]].tolist()
        assert [*left, *b.rng.random(8).tolist()][:8] == c.rng.random(8).tolist()


def test_directions_as_arrays_are_the_scalar_ones_at_the_threshold_too():
    """PaperBatch._direction (numpy's hypot for the yes/no of `norm > 1e-9`) against
    PaperController._direction, for velocities of every size and ones whose norm is
    within an ulp or two of the threshold, where numpy's hypot may differ from math's."""
    import math

    from agents.controllers import PaperController
    from agents.vecpaper import PaperBatch

    rng = np.random.default_rng(5)
    v = rng.normal(size=(20000, 2)) * (10.0 ** rng.uniform(-12, 2, 20000))[:, None]
    unit = v[:2000] / np.hypot(v[:2000, 0], v[:2000, 1])[:, None]
    edge = [(u[0] * x, u[1] * x) for u in unit.tolist() for x in (math.nextafter(1e-9, 0.0), 1e-9,
                                                                    math.nextafter(1e-9, 1.0))]
    v = np.concatenate([v, np.array(edge), [[0.0, 0.0], [1e-9, 0.0], [0.0, -1e-9]]])
    fallback = rng.uniform(-math.pi, math.pi, len(v))
    want = [PaperController._direction((x, y), f) for (x, y), f in zip(v.tolist(), fallback.tolist(), strict=True)]
    assert PaperBatch._direction(v, fallback).tolist() == want
    assert sum(math.hypot(x, y) > 1e-9 for x, y in edge) not in (0, len(edge))  # both sides of it tried
