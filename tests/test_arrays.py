"""The array forms of per-robot laws give the scalar answers to the bit: every body's
drive and reflex at once (world/drive.py), every close pair at once (agents/grid.py)."""

from __future__ import annotations

import numpy as np
import pytest

from agents import grid, laws
from world import drive


def _states(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.stack([rng.uniform(0, 600, n), rng.uniform(0, 450, n), rng.uniform(-np.pi, np.pi, n)], axis=1)


@pytest.mark.parametrize("n", [1, 6, drive.SCALAR_MAX, drive.SCALAR_MAX + 1, 5000])  # few: a loop of laws.drive
def test_every_body_drives_as_laws_drive_to_the_bit(n):
    rng = np.random.default_rng(13 + n)
    state = _states(rng, n)
    left, right = rng.uniform(-9.4, 9.4, n), rng.uniform(-9.4, 9.4, n)
    right[::7] = left[::7]  # straight on: the other branch of laws.drive
    left[::11] = right[::11] = 0.0
    right[::13] = left[::13] + 1e-12  # a turn below laws.drive's threshold
    got = drive.drive(state, left, right, 0.04)
    want = [laws.drive(x, y, th, lw, rw, 0.04) for (x, y, th), lw, rw in
            zip(state.tolist(), left.tolist(), right.tolist(), strict=True)]
    assert np.array_equal(got, np.array(want))


@pytest.mark.parametrize("n", [6, drive.SCALAR_MAX, drive.SCALAR_MAX + 1, 400])  # few: robot by robot
def test_wheels_are_the_command_or_the_reflex_as_the_firmware_runs_them(n):
    rng = np.random.default_rng(14 + n)
    sensors = rng.integers(0, 8, n)
    commands = {i: (float(a), float(b)) for i, (a, b) in enumerate(rng.uniform(-9, 9, (n, 2))) if i % 5}
    left, right, ran = drive.wheels(n, commands, sensors)
    for i in range(n):
        cmd, reflex = commands.get(i), laws.reflex(int(sensors[i]))
        want = (0.0, 0.0) if cmd is None else reflex if reflex is not None else cmd
        assert (left[i], right[i], bool(ran[i])) == (*want, cmd is not None and reflex is not None), i
    assert (left.dtype, right.dtype, ran.dtype, left.shape, ran.shape) == (float, float, bool, (n,), (n,))
    if n >= 100:
        assert ran.any() and not ran.all()


@pytest.mark.parametrize("n", [0, 1, 2, 6, 100, 200, 201, 1000])
def test_close_pairs_are_the_cell_lists_pairs(monkeypatch, n):
    rng = np.random.default_rng(n)
    xy = rng.uniform(0, 10 * max(1.0, np.sqrt(n)), (n, 2))
    xy[: n // 4] = np.round(xy[: n // 4] / 7.0) * 7.0  # points exactly a reach apart: the strict <
    want = grid.near_pairs(xy, 7.0) if n else (np.zeros(0, int), np.zeros(0, int))
    got = grid.close_pairs(xy, 7.0)
    monkeypatch.setattr(grid, "BRUTE_MAX", 10**9)
    brute = grid.close_pairs(xy, 7.0)
    for a in (got, brute):
        assert np.array_equal(a[0], want[0]) and np.array_equal(a[1], want[1])
    if n >= 100:
        assert len(want[0]) > 0


@pytest.mark.parametrize("n", [6, 150, 300])
def test_others_xy_are_the_others_positions_in_their_order(n):
    """FrameView.others_xy (the batch's robots in sight) against `others`, stale poses,
    robots out of id order and one the frame lacks included."""
    from agents import const
    from agents.controllers import PaperController
    from agents.messages import Frame, Pose, Target
    from agents.sight import FrameView

    rng = np.random.default_rng(n)
    xy = rng.uniform(0, 10 * np.sqrt(n), (n, 2))
    ages = rng.choice([0.0, const.POSE_STALE_AFTER + 0.05], n, p=[0.8, 0.2])
    poses = tuple(Pose(int(i), float(xy[i, 0]), float(xy[i, 1]), 0.0, 5.0 - float(ages[i]))
                  for i in rng.permutation(n))
    view = FrameView(Frame(1, 5.0, poses, (Target(0, 5.0, 5.0, 10.0),)))
    seen = 0
    for robot in range(n + 1):
        for radius in (PaperController.SIGHT, np.inf):
            want = [(p.x, p.y) for p in view.others(robot, radius)]
            assert view.others_xy(robot, radius) == want
            seen += len(want)
    assert seen > n


@pytest.mark.parametrize("k", [3, 40, 300])
def test_a_hosts_delay_sums_at_once_are_each_edges_fold(monkeypatch, k):
    """Ready.delay_sums (a host's edges folded together) against Ready.delay_sum edge by
    edge, to the bit: edges with claims of their own, sums far from zero, blocks of rows."""
    from agents import inbox as sharing
    from agents.messages import Frame, GBest

    rng = np.random.default_rng(k)
    frame = Frame(50, 2.0, (), ())
    claims = sorted((GBest(0, int(rng.integers(0, 60)), 1.0, 0.0, 0.0, float(s), int(s / 0.04))
                     for s in rng.uniform(0.0, 1.96, k)), key=sharing.claim_order)
    ready = sharing.Ready(frame, claims)
    robots = list(range(80))
    starts = [float(v) for v in rng.uniform(0, 1e4, len(robots))]
    want = [ready.delay_sum(a, r) for a, r in zip(starts, robots, strict=True)]
    monkeypatch.setattr(sharing, "FOLD_CELLS", 7 * (k + 1))  # blocks of 7 edges
    assert ready.delay_sums(starts, robots) == want
    assert len(set(want)) > 1 and any(r in ready.own for r in robots)
