"""The paper's laws, one by one, without a network."""

import math

import pytest

from agents import const, laws


def test_pso_velocity_is_eq6():
    v = laws.pso_velocity((1.0, 2.0), (0.0, 0.0), (4.0, 0.0), (0.0, 8.0), (0.5, 0.5, 0.25, 0.25),
                          w=0.5, c1=1.5, c2=1.5)
    # w V + c1 r1 (pBest - P) + c2 r2 (gBest - P), per axis
    assert v == pytest.approx((0.5 + 1.5 * 0.5 * 4.0, 1.0 + 1.5 * 0.25 * 8.0))
    assert laws.pso_position((1.0, 1.0), v, 0.04) == pytest.approx((1.0 + 0.04 * v[0], 1.0 + 0.04 * v[1]))


def test_pso_at_rest_on_its_best_stays():
    assert laws.pso_velocity((0, 0), (3, 4), (3, 4), (3, 4), (1, 1, 1, 1), 0.5, 1.5, 1.5) == (0, 0)


def test_error_angle_wraps():
    assert laws.error_angle(math.radians(170), math.radians(-170)) == pytest.approx(math.radians(-20))
    assert laws.bearing((0, 0), (0, -5)) == pytest.approx(-math.pi / 2)


def test_nearest_target_breaks_ties_by_id():
    assert laws.nearest((0, 0), [(1, (10, 0)), (0, (0, 10)), (2, (20, 0))]) == (0, 10.0)
    assert laws.nearest((0, 0), []) is None


@pytest.mark.parametrize(("left", "right"), [(5.0, 5.0), (-3.0, 4.0), (9.4, -9.4), (0.0, 2.0)])
def test_kinematics_and_its_inverse(left, right):
    v, omega = laws.body_velocity(left, right)
    assert laws.wheel_speeds(v, omega) == pytest.approx((left, right))


def test_drive_straight_and_pivot():
    x, y, th = laws.drive(0.0, 0.0, math.pi / 2, 9.4, 9.4, 1.0)
    assert (x, y, th) == pytest.approx((0.0, 9.4, math.pi / 2), abs=1e-9)
    x, y, th = laws.drive(5.0, 5.0, 0.0, -3.0, 3.0, 0.5)  # pivot: turns, does not move
    assert (x, y) == pytest.approx((5.0, 5.0))
    assert th == pytest.approx(3.0 * 2 / const.WHEEL_BASE * 0.5)


def test_drive_arc_matches_fine_euler_integration():
    x, y, th = 0.0, 0.0, 0.3
    for _ in range(10_000):
        v, om = laws.body_velocity(4.0, 7.0)
        x, y, th = x + v * math.cos(th) * 1e-4, y + v * math.sin(th) * 1e-4, th + om * 1e-4
    assert laws.drive(0.0, 0.0, 0.3, 4.0, 7.0, 1.0) == pytest.approx((x, y, laws.wrap(th)), abs=1e-3)


def test_steer_turns_towards_the_goal_within_the_motor_limit():
    left, right = laws.steer(0.0, math.radians(30), const.V_MAX, 4.0)
    assert right > left  # left turn
    assert max(abs(left), abs(right)) <= const.V_MAX + 1e-9
    left, right = laws.steer(0.0, math.radians(150), const.V_MAX, 4.0)
    assert left == pytest.approx(-right)  # beyond 90 deg: pivot on the spot


def test_corridor():
    assert laws.corridor_blocked((0, 0), 0.0, [(5, 1)], 2.0, 10.0)
    assert not laws.corridor_blocked((0, 0), 0.0, [(5, 3)], 2.0, 10.0)
    assert not laws.corridor_blocked((0, 0), 0.0, [(-5, 0)], 2.0, 10.0)  # behind


@pytest.mark.parametrize("bits", range(8))
def test_reflex_is_table1(bits):
    expected = {
        0b100: (const.REFLEX_PIVOT_SPEED, -const.REFLEX_PIVOT_SPEED),  # right pivot
        0b010: (-const.REFLEX_SLOW_SPEED, -const.REFLEX_SLOW_SPEED),  # slow backward
        0b001: (-const.REFLEX_PIVOT_SPEED, const.REFLEX_PIVOT_SPEED),  # left pivot
        0b110: (const.REFLEX_PIVOT_SPEED, -const.REFLEX_PIVOT_SPEED),
        0b101: (const.REFLEX_SLOW_SPEED, const.REFLEX_SLOW_SPEED),  # slow forward
        0b011: (-const.REFLEX_PIVOT_SPEED, const.REFLEX_PIVOT_SPEED),
        0b111: (-const.REFLEX_SLOW_SPEED, -const.REFLEX_SLOW_SPEED),
    }
    assert laws.reflex(bits) == expected.get(bits)
