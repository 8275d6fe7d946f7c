"""The improved controller's pure pieces: the safe-set filter, the occupancy map, the planner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents import laws
from agents.const import SAMPLE_TIME, V_MAX
from agents.improved import swept
from agents.mapping import CELL, MAX_CELLS, Lattice, OccupancyGrid, Planner, line_free
from agents.messages import Pose
from agents.safety import CONTACT, filter_command, robot_bits, safe

GAP = 12.5


def test_the_filter_never_closes_on_a_robot_inside_the_safety_distance():
    """Property over random configurations: whatever is wanted, the command returned does
    not bring us nearer any robot already inside the gap, and stays within the motors."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(3000):
        pose = (float(rng.uniform(50, 150)), float(rng.uniform(50, 150)), float(rng.uniform(-math.pi, math.pi)))
        wanted = (float(rng.uniform(-V_MAX, V_MAX)), float(rng.uniform(-V_MAX, V_MAX)))
        movers = []
        for _ in range(int(rng.integers(1, 6))):
            a, r = rng.uniform(-math.pi, math.pi), rng.uniform(7.0, 30.0)
            q = (pose[0] + r * math.cos(a), pose[1] + r * math.sin(a))
            v = tuple(rng.uniform(-V_MAX, V_MAX, size=2).tolist())
            movers.append((q, v, GAP))
        out = filter_command(pose, wanted, float(rng.uniform(-math.pi, math.pi)), movers, V_MAX, 4.0)
        assert max(abs(out[0]), abs(out[1])) <= V_MAX + 1e-9
        x1, y1, _ = laws.drive(*pose, out[0], out[1], SAMPLE_TIME)
        for q, _, gap in movers:
            d0 = math.dist(pose[:2], q)
            if d0 < gap:
                checked += 1
                assert math.dist((x1, y1), q) >= d0 - 1e-9, (pose, wanted, movers, out)
    assert checked > 1000  # the property was exercised, not vacuous


def test_the_filter_passes_the_wanted_command_when_nobody_is_near():
    wanted = (V_MAX, V_MAX * 0.8)
    assert filter_command((50.0, 50.0, 0.0), wanted, 0.0, [((150.0, 50.0), (0.0, 0.0), GAP)], V_MAX, 4.0) == wanted


def test_the_filter_turns_aside_rather_than_stopping_for_a_robot_ahead():
    pose, ahead = (50.0, 50.0, 0.0), ((66.0, 50.0), (0.0, 0.0), GAP)
    assert not safe(pose, (V_MAX, V_MAX), [ahead])
    out = filter_command(pose, (V_MAX, V_MAX), 0.0, [ahead], V_MAX, 4.0)
    assert out != (V_MAX, V_MAX) and (out[0] + out[1]) / 2 > 0  # still going, round it


def test_a_hit_marks_the_map_and_the_robots_own_track_clears_it():
    g = OccupancyGrid(100, 100)
    g.hit([(50.0, 50.0)])
    assert g.occupied()[g.index((50.0, 50.0))]
    v = g.version
    g.passed((50.5, 50.5))  # we drove there: it was a robot, not a wall
    assert not g.occupied()[g.index((50.0, 50.0))] and g.version == v + 1


def test_map_memory_is_bounded_by_the_arena_not_the_run():
    g = OccupancyGrid(200, 150)
    size = g.evidence.nbytes
    rng = np.random.default_rng(1)
    for _ in range(5000):
        g.hit([tuple(rng.uniform(0, 200, 2).tolist())])
    assert g.evidence.nbytes == size == math.ceil(200 / CELL) * math.ceil(150 / CELL)


def test_map_cells_are_bounded_in_a_large_arena():
    g = OccupancyGrid(500, 500)
    assert g.nx * g.ny <= MAX_CELLS * 1.01 and g.cell > CELL


def test_the_way_goes_round_a_wall_and_there_is_none_through_a_closed_one():
    occ = np.zeros((20, 20), dtype=bool)
    occ[10, 0:15] = True
    lat = Lattice(20, 20)
    dist, pred = lat.tree(np.ones((20, 20)), occ, (18, 2))
    start = 2 * 20 + 2
    assert math.isfinite(dist[start]) and dist[start] > 30  # round the wall's end (straight through: 16)
    cells, k = [], start
    while k >= 0 and k != 18 * 20 + 2:
        k = int(pred[k])
        cells.append((k // 20, k % 20))
    assert cells[-1] == (18, 2) and not any(occ[c] for c in cells) and max(c[1] for c in cells) >= 15
    assert not line_free(occ, (2, 2), (18, 2))
    occ[10, :] = True
    dist, _ = lat.tree(np.ones((20, 20)), occ, (18, 2))
    assert not math.isfinite(dist[start])


def test_no_squeezing_diagonally_between_two_occupied_cells():
    occ = np.zeros((3, 3), dtype=bool)
    occ[1, 0] = occ[0, 1] = True  # (0, 0) is shut in but for the diagonal to (1, 1)
    dist, _ = Lattice(3, 3).tree(np.ones((3, 3)), occ, (2, 2))
    assert not math.isfinite(dist[0])


def test_the_planner_takes_a_gap_two_centimetres_wider_than_a_robot_when_it_is_the_way():
    pl = Planner(200, 150, clearance=5.5, wall=6.0)
    pl.grid.hit([(100.0, float(y)) for y in np.arange(0.5, 150, 1.0) if not 70.5 <= y <= 79.5])  # gap-narrow's
    h = pl.heading((60.0, 75.0), (160.0, 110.0))
    assert h is not None and abs(h) < 0.3  # straight at the gap, not round
    crossing = [pl.grid.centre(c)[1] for c in pl.path if abs(pl.grid.centre(c)[0] - 100.0) < 1.0]
    assert crossing and all(73.0 <= y <= 77.0 for y in crossing)


def test_the_planner_prefers_a_wide_way_to_a_narrow_one():
    pl = Planner(200, 150, clearance=5.5, wall=6.0)
    pl.grid.hit([(100.0, float(y)) for y in np.arange(0.5, 150, 1.0) if not (70.5 <= y <= 79.5 or 100 <= y <= 130)])
    pl.heading((60.0, 75.0), (160.0, 75.0))
    crossing = [pl.grid.centre(c)[1] for c in pl.path if abs(pl.grid.centre(c)[0] - 100.0) < 1.0]
    assert crossing and all(100 <= y <= 130 for y in crossing)  # the 30 cm opening, round, not the 9 cm one


def test_beams_that_do_not_fire_open_a_gap_a_slanted_hit_closed():
    g = OccupancyGrid(200, 150)
    g.hit([(96.0, 73.0)])  # a beam's end, in the gap, from a robot that saw the gap's corner
    assert g.occupied()[g.index((96.0, 73.0))]
    looking_in = Pose(0, 88.0, 75.0, 0.0, 0.0)
    for _ in range(3):
        g.clear(swept(looking_in, 0))  # the same robot square to the gap: nothing fires
    assert not g.occupied()[g.index((96.0, 73.0))]
    assert not swept(looking_in, 0b111).size  # every sensor firing sweeps nothing free


def test_the_planner_leaves_a_mapped_u_trap_the_way_it_came():
    # A U opening to the left (-x) with the robot inside it and the goal beyond its back.
    pl = Planner(200, 150, clearance=5.5, wall=6.0)
    wall = [(100.0, y) for y in np.arange(50, 101, 1.0)] + [(x, 50.0) for x in np.arange(60, 101, 1.0)] \
        + [(x, 100.0) for x in np.arange(60, 101, 1.0)]
    pl.grid.hit(wall)
    h = pl.heading((90.0, 75.0), (150.0, 75.0))
    assert h is not None and abs(laws.wrap(h - math.pi)) < math.pi / 2  # out through the opening, backwards
    assert pl.plans == 1
    pl.heading((89.0, 75.0), (150.0, 75.0))
    assert pl.plans == 1  # the path is kept while the map and the goal stay


@pytest.mark.parametrize("goal", [(150.0, 75.0), (20.0, 20.0)])
def test_the_planner_goes_straight_over_an_empty_map(goal):
    pl = Planner(200, 150, clearance=5.5, wall=6.0)
    h = pl.heading((50.0, 75.0), goal)
    assert h == pytest.approx(math.atan2(goal[1] - 75.0, goal[0] - 50.0)) and pl.plans == 0


def test_robot_bits_see_a_robot_ahead_and_to_each_side():
    assert robot_bits((50.0, 50.0, 0.0), [(60.0, 50.0)]) == 0b010
    assert robot_bits((50.0, 50.0, 0.0), [(57.0, 57.0)]) == 0b100
    assert robot_bits((50.0, 50.0, 0.0), [(57.0, 43.0)]) == 0b001
    assert robot_bits((50.0, 50.0, 0.0), [(40.0, 50.0), (70.0, 50.0)]) == 0  # behind, out of reach


def test_the_filter_does_not_drive_into_a_reflex_that_backs_us_into_a_robot():
    """Property over random crowds: near a target the filter's gap (9 cm) is inside the
    sensors' reach (12 cm), so a command that brings a robot into a sensor hands the wheels
    to Table 1 (its slow backward has no rear sensor; robots in their own slow forward
    come on). Whatever the filter returns, the reflex it sets off, followed for as long
    as it lasts, never closes on a robot inside contact distance (the old filter did,
    in 2 of these configurations)."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(3000):
        pose = (50.0, 50.0, float(rng.uniform(-math.pi, math.pi)))
        movers = []
        for _ in range(int(rng.integers(1, 5))):
            a, r = rng.uniform(-math.pi, math.pi), rng.uniform(8.0, 14.0)
            v = tuple((rng.uniform(-1, 1, 2) * 0.3 * V_MAX).tolist()) if rng.random() < 0.5 else (0.0, 0.0)
            movers.append(((50 + r * math.cos(a), 50 + r * math.sin(a)), v, 9.0))
        if robot_bits(pose, [m[0] for m in movers]):
            continue  # the reflex has the wheels this sampling whatever we ask
        heading = float(rng.uniform(-math.pi, math.pi))
        out = filter_command(pose, laws.steer(pose[2], heading, V_MAX, 4.0), heading, movers, V_MAX, 4.0)
        checked += 1
        x, y, th = laws.drive(*pose, out[0], out[1], SAMPLE_TIME)
        for k in range(1, 9):
            now = [(q[0] + v[0] * k * SAMPLE_TIME, q[1] + v[1] * k * SAMPLE_TIME) for q, v, _ in movers]
            action = laws.reflex(robot_bits((x, y, th), now))
            if action is None:
                break
            x1, y1, th = laws.drive(x, y, th, action[0], action[1], SAMPLE_TIME)
            for q0, (_, v, _) in zip(now, movers, strict=True):
                q1 = (q0[0] + v[0] * SAMPLE_TIME, q0[1] + v[1] * SAMPLE_TIME)
                d1 = math.dist((x1, y1), q1)
                assert d1 >= CONTACT or d1 >= math.dist((x, y), q0), (pose, movers, heading, out, k)
            x, y = x1, y1
    assert checked > 1000
