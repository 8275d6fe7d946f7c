"""Pure logic of the experiments: gBest topology and faults, sweep expansion, cell statistics."""

from __future__ import annotations

import dataclasses
import math
import random
import tomllib
from pathlib import Path

import numpy as np
import pytest

from agents import keys
from agents.config import ConfigError, SharingConfig
from agents.host import parse_ids
from agents.messages import Frame, GBest, Pose
from agents.sharing import Edge, hears
from swarm.sweep import Trial, cell_stats, dump_toml, expand, load_sweep, quantile, row, scenario_data

ROOT = Path(__file__).resolve().parent.parent


def frame(stamp: float, xy: dict[int, tuple[float, float]]) -> Frame:
    return Frame(round(stamp / 0.04), stamp, tuple(Pose(r, x, y, 0.0, stamp) for r, (x, y) in xy.items()), ())


def claim(robot: int, stamp: float, target: int = 0) -> GBest:
    return GBest(target, robot, 10.0, 50.0, 50.0, stamp)


def test_topologies_link_the_right_robots():
    f = frame(0.0, {0: (0, 0), 1: (30, 0), 2: (100, 0)})
    g, n, ring, rad = (SharingConfig(topology=t, radius=40.0) for t in ("global", "none", "ring", "radius"))
    assert hears(g, 6, 0, 5, None) and not hears(n, 6, 0, 1, f)
    assert [c for c in range(6) if hears(ring, 6, 0, c, None) and c != 0] == [1, 5]
    assert hears(rad, 6, 0, 1, f) and not hears(rad, 6, 0, 2, f)
    assert not hears(rad, 6, 0, 4, f), "a robot not in the frame is out of reach"


def test_loss_drops_the_stated_fraction_and_is_seeded():
    cfg = SharingConfig(loss=0.3)
    edges = [Edge(cfg, 0, 6, seed=7), Edge(cfg, 0, 6, seed=7)]
    got: list[list[GBest]] = [[], []]
    for k in range(4000):
        for e, out in zip(edges, got, strict=True):
            e.hear(claim(1 + k % 5, k * 0.04))
            out.extend(e.deliver(frame((k + 1) * 0.04, {})))
    c = edges[0].counts
    assert c.heard == 4000 and c.lost + c.delivered == 4000
    assert abs(c.lost / c.heard - 0.3) < 0.025
    assert got[0] == got[1], "same seed, same losses"
    assert Edge(cfg, 1, 6, seed=7).rng.random() != Edge(cfg, 0, 6, seed=7).rng.random()


def test_delay_and_jitter_hold_claims_for_the_stated_time():
    e = Edge(SharingConfig(delay=0.2, jitter=0.1), 0, 6, seed=1)
    for k in range(50):
        e.hear(claim(1, k * 0.04))
    delays = []
    t = 0.0
    while e.arrived or e.held:
        t += 0.04
        delays += [t - c.stamp for c in e.deliver(frame(t, {}))]
    assert len(delays) == 50
    assert all(0.2 - 1e-9 <= d <= 0.3 + 0.04 + 1e-9 for d in delays), delays
    assert max(delays) - min(delays) > 0.05, "jitter spreads the delays"


def test_arrival_order_does_not_change_what_is_delivered():
    cfg = SharingConfig(loss=0.5, jitter=0.2)
    claims = [claim(r, 0.0, t) for r in range(1, 6) for t in range(2)]
    outs = []
    for shuffle in range(3):
        e = Edge(cfg, 0, 6, seed=3)
        cs = claims[:]
        random.Random(shuffle).shuffle(cs)
        for c in cs:
            e.hear(c)
        outs.append([e.deliver(frame(k * 0.04, {})) for k in range(1, 10)])
    assert outs[0] == outs[1] == outs[2]


def test_own_claims_never_pass_the_edge():
    e = Edge(SharingConfig(), 2, 6, seed=0)
    e.hear(claim(2, 0.0))
    assert e.deliver(frame(0.04, {})) == [] and e.counts.heard == 0


SWEEP = """
name = "t"
scenarios = ["{sc}"]
seeds = 3
mode = "in-process"
[set]
time_limit = 20.0
sharing.radius = 40.0
[vary]
sharing.topology = ["global", "none"]
controller.w = [0.3, 0.5]
"""


def test_sweep_expands_into_cells_and_valid_scenarios(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP.format(sc=ROOT / "scenarios" / "paper-1-one-target.toml"))
    sw = load_sweep(p)
    trials = expand(sw)
    assert len(trials) == 12 and len({t.cell for t in trials}) == 4 and len({t.ident for t in trials}) == 12
    data = tomllib.loads(dump_toml(scenario_data(sw, trials[-1])))
    assert data["seed"] == 3 and data["controller"]["w"] == 0.5 and data["sharing"]["topology"] == "none"
    assert data["sharing"]["radius"] == 40.0 and data["time_limit"] == 20.0
    assert data["targets"][0]["radius"] == 25.0, "arrays of tables survive"
    p.write_text(SWEEP.format(sc="nowhere.toml"))
    with pytest.raises(ConfigError, match="no such file"):
        load_sweep(p)


def test_cell_statistics_count_unfinished_trials_as_never():
    assert quantile([1.0, 2.0, 3.0, 4.0], 0.5) == 2.5
    assert math.isinf(quantile([1.0, math.inf, math.inf], 0.5))
    t = Trial(Path("x.toml"), 1, (("sharing.loss", 0.5),))
    rows = [row(t, {"all_reached": ok, "time_to_all_reached_s": s if ok else None,
                    "collisions": {"robot_robot": 1, "robot_wall": 0, "robot_obstacle": 0},
                    "reach_time_s": [1.0, None]})
            for ok, s in ((True, 10.0), (True, 20.0), (False, 0), (True, 30.0))]
    assert rows[0]["sharing.loss"] == 0.5 and rows[0]["collisions.robot_robot"] == 1
    assert rows[0]["reach_time_s"] == "[1.0,null]"
    st = cell_stats(rows)
    assert st.n == 4 and st.success == 0.75 and st.median == 25.0 and st.collisions == 1.0
    assert math.isinf(st.q3)


def test_parse_ids():
    assert parse_ids("0-3,7,9-10") == [0, 1, 2, 3, 7, 9, 10]
    for bad in ("", "3-1", "a", "1-"):
        with pytest.raises(ValueError):
            parse_ids(bad)


def _swarm_run(sc):
    """Trail, summary and every agent's figures and gBest of an in-process run."""
    from world.local import swarm_bus, swarm_nodes

    world, agents = swarm_nodes(sc)
    swarm_bus(world, agents).run()
    figures = [(a.stats().figures, a.stats().dropped, sorted(a.core.gbest.items())) for a in agents]
    return np.array(world.arena.trail), world.summary, figures, agents


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "scenarios").glob("paper-*.toml")))
def test_one_claim_inbox_per_process_changes_nothing(monkeypatch, name):
    """The process's one sorted claim batch, each agent taking the best of the others'
    claims, gives what every agent hearing and taking every claim gave: same trails,
    summary, gBest and stats figures (gbest_* sums included, to the bit)."""
    import agents.host
    from world.scenario import load_scenario

    sc = dataclasses.replace(load_scenario(ROOT / "scenarios" / name), time_limit=20.0)
    trail, summary, figures, agents_ = _swarm_run(sc)
    assert agents_[0].edge.batch is not None and all(a.edge.batch is agents_[0].edge.batch for a in agents_)
    assert keys.GBEST_ALL in agents_[0].routes() and keys.GBEST_ALL not in agents_[1].routes()
    monkeypatch.setattr(agents.host, "shares_claims", lambda cfgs: False)
    trail2, summary2, figures2, agents2 = _swarm_run(sc)
    assert agents2[0].edge.batch is None
    assert np.array_equal(trail, trail2)
    assert summary == summary2
    assert figures == figures2
    assert sum(f["gbest_delivered"] for f, _, _ in figures) > 0, "claims must have flowed"
