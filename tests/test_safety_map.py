"""The improved controller's pure pieces: the safe-set filter, the occupancy map, the planner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents import laws
from agents.const import SAMPLE_TIME, V_MAX
from agents.mapping import CELL, OccupancyGrid, Planner, astar, inflate, line_free
from agents.safety import CONTACT, WALL_CONTACT, filter_command, reflex_safe, robot_bits, safe, wall_gap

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


def test_astar_goes_round_a_wall_and_finds_none_through_a_closed_one():
    b = np.zeros((20, 20), dtype=bool)
    b[10, 0:15] = True
    path = astar(b, (2, 2), (18, 2))
    assert path is not None and path[0] == (2, 2) and path[-1] == (18, 2)
    assert all(not b[c] for c in path) and max(c[1] for c in path) >= 15
    assert not line_free(b, (2, 2), (18, 2))
    b[10, :] = True
    assert astar(b, (2, 2), (18, 2)) is None


def test_inflate_grows_by_a_disc():
    b = np.zeros((9, 9), dtype=bool)
    b[4, 4] = True
    g = inflate(b, 2)
    assert g[4, 6] and g[6, 4] and g[5, 5] and not g[6, 6]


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



def test_robot_bits_see_the_arena_walls_when_told_them():
    assert robot_bits((8.0, 50.0, math.pi), [], (100.0, 100.0)) == 0b010  # facing the wall 4.5 cm off
    assert robot_bits((5.0, 50.0, math.pi), [], (100.0, 100.0)) == 0b111  # 1.5 cm off: the side beams too
    assert robot_bits((5.0, 50.0, math.pi), []) == 0  # not told the arena: robots only
    assert robot_bits((50.0, 50.0, 0.0), [], (100.0, 100.0)) == 0


def test_the_reflex_check_knows_a_wall_behind():
    """Front sensor on a robot coming at us, a wall 0.7 cm behind: Table 1 backs us into
    the wall (it has no rear sensor). Told the arena, the check says so."""
    pose, movers = (4.2, 50.0, 0.0), [((15.2, 50.0), (-2.0, 0.0), 9.0)]
    assert robot_bits(pose, [movers[0][0]]) == 0b010
    assert reflex_safe(pose, (0.0, 0.0), movers)
    assert not reflex_safe(pose, (0.0, 0.0), movers, arena=(100.0, 100.0))


def test_the_filter_does_not_drive_into_a_reflex_that_backs_us_into_a_wall():
    """Property over random crowds coming at a robot that has its back to a wall:
    whatever the filter returns, the reflex it sets off (robots and walls firing the
    sensors), followed while it lasts, never closes on the wall inside WALL_CONTACT.
    The filter not told the arena does, in 2 of these 738 configurations."""
    rng = np.random.default_rng(7)
    arena = (100.0, 100.0)
    checked = 0
    for _ in range(3000):
        pose = (float(rng.uniform(3.6, 6.0)), 50.0, float(rng.uniform(-0.8, 0.8)))
        movers = []
        for _ in range(int(rng.integers(1, 4))):
            a, r, s = rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(8.0, 14.0), rng.uniform(0, 0.3 * V_MAX)
            q, v = (pose[0] + r * math.cos(a), 50 + r * math.sin(a)), (-s * math.cos(a), -s * math.sin(a))
            movers.append((q, v, 9.0))
        if robot_bits(pose, [m[0] for m in movers], arena):
            continue  # the reflex has the wheels this sampling whatever we ask
        heading = float(rng.uniform(-math.pi, math.pi))
        out = filter_command(pose, laws.steer(pose[2], heading, V_MAX, 4.0), heading, movers, V_MAX, 4.0, arena)
        checked += 1
        x, y, th = laws.drive(*pose, out[0], out[1], SAMPLE_TIME)
        for k in range(1, 9):
            now = [(q[0] + v[0] * k * SAMPLE_TIME, q[1] + v[1] * k * SAMPLE_TIME) for q, v, _ in movers]
            action = laws.reflex(robot_bits((x, y, th), now, arena))
            if action is None:
                break
            x1, y1, th = laws.drive(x, y, th, action[0], action[1], SAMPLE_TIME)
            w1 = wall_gap((x1, y1), arena)
            assert w1 >= WALL_CONTACT or w1 >= wall_gap((x, y), arena), (pose, movers, heading, out, k)
            x, y = x1, y1
    assert checked > 500


def test_the_filter_does_not_back_into_a_wall_to_keep_clear_of_a_robot():
    """A robot 0.3 cm off the bottom wall, facing away from it, another coming at it:
    told the arena, the filter does not take its slow reverse into the wall."""
    arena, pose = (100.0, 100.0), (50.0, 3.8, math.pi / 2)
    movers = [((50.0, 17.8), (0.0, -5.0), 12.5)]
    heading = math.pi / 2
    wanted = laws.steer(pose[2], heading, V_MAX, 4.0)
    blind = filter_command(pose, wanted, heading, movers, V_MAX, 4.0)
    told = filter_command(pose, wanted, heading, movers, V_MAX, 4.0, arena)
    assert wall_gap(laws.drive(*pose, *blind, SAMPLE_TIME)[:2], arena) < wall_gap(pose[:2], arena)
    assert wall_gap(laws.drive(*pose, *told, SAMPLE_TIME)[:2], arena) >= wall_gap(pose[:2], arena) - 1e-9
