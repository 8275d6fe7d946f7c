"""The shared frame view (agents/sight.py) hands each agent what a full scan of the frame gave."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from agents import const
from agents.controllers import PaperController
from agents.messages import Frame, Pose, Target
from agents.sight import FrameView
from world.local import run_local
from world.scenario import load_scenario

BENCH = Path(__file__).resolve().parent.parent / "bench" / "scenarios"


def test_others_are_the_fresh_robots_within_the_radius_in_frame_order():
    rng = np.random.default_rng(7)
    n, now = 300, 10.0
    xy = rng.uniform(0, 300, (n, 2))
    ages = rng.choice([0.0, 0.1, const.POSE_STALE_AFTER + 0.05], n)
    order = rng.permutation(n)  # frames need not list robots by id
    poses = tuple(Pose(int(i), float(xy[i, 0]), float(xy[i, 1]), 0.0, now - float(ages[i])) for i in order)
    view = FrameView(Frame(1, now, poses, (Target(0, 5.0, 5.0, 10.0),)))
    radius = PaperController.SIGHT
    for robot in range(n):
        me = view.pose(robot)
        assert me is not None and me.robot == robot
        want = tuple(p for p in poses if p.robot != robot and now - p.stamp <= const.POSE_STALE_AFTER
                     and math.hypot(p.x - me.x, p.y - me.y) < radius)
        assert view.others(robot, radius) == want
        full = view.others(robot, math.inf)
        assert full == tuple(p for p in poses if p.robot != robot and now - p.stamp <= const.POSE_STALE_AFTER)
    assert view.pose(n) is None and view.others(n, radius) == ()


def test_the_paper_controller_decides_alike_with_every_robot_in_sight(monkeypatch):
    """SIGHT bounds every use the paper controller makes of other robots: a dense swarm
    of 100 runs the same trajectory when agents are handed every robot instead."""
    sc = dataclasses.replace(load_scenario(BENCH / "swarm-100.toml"), time_limit=6.0)
    near, arena = run_local(sc)
    near_trail = np.array(arena.trail)
    monkeypatch.setattr(PaperController, "SIGHT", math.inf)
    full, arena = run_local(sc)
    assert np.array_equal(near_trail, np.array(arena.trail))
    assert near["collisions"] == full["collisions"] and near["reflex_steps"] == full["reflex_steps"]
    assert sum(near["reflex_steps"]) > 0, "the run must bring robots close enough to matter"
