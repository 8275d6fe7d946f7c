"""One contract for every pose source (STYLE.md lesson 10): the simulated world and
the camera tracker reading a rendered video put frames that mean the same thing
(agents/messages.Frame), so an agent cannot tell which it is talking to."""

from __future__ import annotations

from itertools import pairwise

import cv2
import numpy as np
import pytest
from trackerkit import HD, arena, walk

from agents import keys
from agents.config import ZenohConfig
from agents.membus import MemoryBus
from agents.messages import Frame, Limits
from tracker import render
from tracker.node import TrackerConfig, TrackerNode, _Outputs
from world.local import swarm_nodes
from world.scenario import load_scenario

FRAMES = 12


def world_frames() -> tuple[list[Frame], Limits]:
    from swarmkit import SCENARIOS

    sc = load_scenario(SCENARIOS / "paper-1-one-target.toml", 5)
    world, agents = swarm_nodes(sc)
    got: list[bytes] = []
    bus = MemoryBus([*agents, world], tap=lambda k, p, _t: got.append(p) if k == keys.FRAME else None)
    bus.run(until=lambda: len(got) >= FRAMES)
    return [Frame.decode(p, sc.limits) for p in got], sc.limits


def tracker_frames() -> tuple[list[Frame], Limits]:
    a = arena()
    rng = np.random.default_rng(12)
    rig = render.random_rig(a, HD, rng)
    ren = render.Renderer(a, rig, rng)
    start = render.random_robots(a, rng, spacing=20.0, margin=15.0)
    node = TrackerNode(TrackerConfig("rendered", a, rig.intrinsics, ZenohConfig()))
    cfg = node.cfg
    got: list[bytes] = []
    for k in range(FRAMES):
        img = ren.render(walk(start, k, a), rng)
        ok, jpg = cv2.imencode(".jpg", img)
        assert ok
        node.step(cv2.imdecode(jpg, cv2.IMREAD_COLOR), k / 25.0, lambda f: got.append(f.encode()), _Outputs(cfg), 25.0)
    limits = Limits(a.width, a.height, a.robots, len(a.targets))
    return [Frame.decode(p, limits) for p in got], limits


@pytest.mark.parametrize("source", [world_frames, tracker_frames], ids=["world", "tracker"])
def test_every_pose_source_puts_frames_that_mean_the_same(source):
    frames, limits = source()
    assert len(frames) == FRAMES
    # seq counts frames from 0 within one epoch; the epoch is a start time (> 0), the same throughout.
    assert [f.seq for f in frames] == list(range(FRAMES))
    assert len({f.epoch for f in frames}) == 1 and frames[0].epoch > 0
    # stamps advance, one clock for the frame and its poses; a pose seen in a frame carries its stamp.
    assert all(b.stamp > a.stamp for a, b in pairwise(frames))
    assert all(b.advances(a.epoch, a.seq, a.stamp) for a, b in pairwise(frames))
    assert all(p.stamp <= f.stamp for f in frames for p in f.poses)
    seen = [p for f in frames[2:] for p in f.poses if p.stamp == f.stamp]
    assert len(seen) >= (FRAMES - 2) * limits.robots * 0.9, "most robots are seen in most frames"
    # targets are the arena's areas, with their radius, in every frame.
    assert all(f.targets and all(t.radius > 0 for t in f.targets) for f in frames)
