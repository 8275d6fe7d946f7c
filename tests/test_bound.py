"""The obstacle-aware lower bound (world/bound.py) against hand-computed cases."""

from __future__ import annotations

import math

import pytest

from agents.const import ROBOT_DIAMETER, ROBOT_RADIUS, V_MAX
from agents.laws import wrap
from world.bound import Graph, bound_s, crosses, grown, straight
from world.scenario import Rect

R = ROBOT_RADIUS


def test_without_obstacles_the_bound_is_the_straight_line():
    starts, targets = [(10.0, 10.0), (40.0, 20.0)], [((150.0, 100.0), 20.0)]
    assert bound_s(200, 150, [], starts, targets) == pytest.approx(
        (math.dist((10, 10), (150, 100)) - 20) / V_MAX)
    assert straight((10.0, 10.0), targets) == pytest.approx(math.dist((10, 10), (150, 100)) - 20)


def test_a_robot_inside_the_target_needs_no_time():
    assert bound_s(200, 150, [], [(150.0, 100.0)], [((150.0, 100.0), 20.0)]) == 0.0


def _tangent_then_arc(p: tuple[float, float], c: tuple[float, float], r: float, leave: float, side: int) -> float:
    """Length from p along a tangent onto the circle (c, r), then round it to the angle
    `leave` (rad), the way a taut string wraps a post; `side` picks the tangent point
    (-1 clockwise of the line to p as seen from c, +1 the other)."""
    d = math.dist(p, c)
    toward_p = math.atan2(p[1] - c[1], p[0] - c[0])
    touch = toward_p + side * math.acos(r / d)
    return math.sqrt(d * d - r * r) + r * abs(wrap(leave - touch))


def test_a_wall_between_robot_and_target_is_gone_round_over_its_end():
    # A wall x 95..105 from the floor to y 80 in a 200 x 100 arena; the robot at (20, 50),
    # the target (radius 10) at (180, 50). By symmetry about x = 100 the taut path wraps
    # the two top corners of the wall grown by the robot radius, 3.5 cm, and runs the
    # 10 cm across the top between them.
    wall = Rect(95.0, 0.0, 105.0, 80.0)
    half = _tangent_then_arc((20.0, 50.0), (95.0, 80.0), R, math.pi / 2, -1)
    exact = 2 * half + 10.0 - 10.0  # to the centre, less the target's radius
    got = Graph(200, 100, [wall]).shortest((20.0, 50.0), [((180.0, 50.0), 10.0)])
    # The polygon lies inside the rounded corner: never longer, and cuts at most 1 cm.
    assert exact - 1.0 <= got <= exact + 1e-9
    assert got > straight((20.0, 50.0), [((180.0, 50.0), 10.0)]) + 10.0


def _gap(width: float) -> list[Rect]:
    """Two blocks across the arena's middle with a gap of `width` cm at y = 50."""
    return [Rect(95.0, 0.0, 105.0, 50.0 - width / 2), Rect(95.0, 50.0 + width / 2, 105.0, 100.0)]


def test_a_gap_two_centimetres_wider_than_a_robot_is_passed_straight():
    got = Graph(200, 100, _gap(ROBOT_DIAMETER + 2.0)).shortest((20.0, 50.0), [((180.0, 50.0), 10.0)])
    assert got == pytest.approx(150.0, abs=1e-6)  # 160 cm centre to centre, less 10


def test_a_gap_narrower_than_a_robot_cannot_be_passed():
    assert Graph(200, 100, _gap(ROBOT_DIAMETER - 1.0)).shortest((20.0, 50.0), [((180.0, 50.0), 10.0)]) == math.inf


def test_a_narrow_gap_with_a_way_round_takes_the_way_round():
    # Same narrow gap, but the lower block stops 20 cm short of the floor: round its foot.
    blocks = [Rect(95.0, 20.0, 105.0, 46.0), Rect(95.0, 52.0, 105.0, 100.0)]
    got = Graph(200, 100, blocks).shortest((20.0, 50.0), [((180.0, 50.0), 10.0)])
    exact = 2 * _tangent_then_arc((20.0, 50.0), (95.0, 20.0), R, -math.pi / 2, 1) + 10.0 - 10.0
    assert exact - 1.0 <= got <= exact + 1e-9


def test_segments_may_slide_along_a_grown_edge_but_not_cross_it():
    poly = grown(Rect(10.0, 10.0, 20.0, 20.0), 1.0)
    assert crosses((0.0, 15.0), (30.0, 15.0), poly)
    assert not crosses((10.0, 21.0), (20.0, 21.0), poly)  # along the top edge
    assert not crosses((0.0, 30.0), (30.0, 30.0), poly)
