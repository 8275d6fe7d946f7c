"""One contract for every controller, and what sets the improved one apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents import const
from agents.config import ControllerConfig
from agents.controllers import Observation, Range, make_controller
from agents.messages import GBest, Pose, Target

TARGET = Target(0, 150.0, 100.0, 25.0)


def observe(robot=0, t=0.0, x=20.0, y=20.0, theta=0.0, targets=(TARGET,), sensors=0, gbest=None, heard=(),
            others=(), withhold_positions=False):
    ranges = tuple(Range(g.target, math.hypot(x - g.x, y - g.y), g.radius) for g in targets)
    return Observation(robot, t, Pose(robot, x, y, theta, t), tuple(others),
                       () if withhold_positions else tuple(targets), sensors, gbest or {}, ranges, tuple(heard))


@pytest.fixture(params=["paper", "improved"])
def name(request):
    return request.param


def test_commands_stay_within_the_motor_limit_and_are_finite(name):
    c = make_controller(ControllerConfig(name=name), seed=1, robot=0)
    rng = np.random.default_rng(0)
    for k in range(200):
        x, y, th = rng.uniform(5, 195), rng.uniform(5, 145), rng.uniform(-math.pi, math.pi)
        d = c.step(observe(t=k * 0.04, x=x, y=y, theta=th, sensors=int(rng.integers(0, 8))))
        assert math.isfinite(d.left) and math.isfinite(d.right)
        assert max(abs(d.left), abs(d.right)) <= const.V_MAX + 1e-9


def test_same_seed_same_decisions(name):
    def run(seed):
        c = make_controller(ControllerConfig(name=name), seed=seed, robot=3)
        return [(c.step(observe(t=k * 0.04, x=20 + k * 0.3, y=20 + k * 0.2, theta=0.5)).left) for k in range(50)]

    assert run(7) == run(7)


def test_a_robot_deep_inside_its_target_stands_still(name):
    c = make_controller(ControllerConfig(name=name), seed=1, robot=0)
    d = None
    for k in range(20):  # the improved one needs a few ranges to place the target
        d = c.step(observe(t=k * 0.04, x=TARGET.x + 1.0 - 0.01 * k, y=TARGET.y, theta=1.0,
                           heard=(GBest(0, 1, 40.0, 150.0, 60.0, 0.0), GBest(0, 2, 30.0, 120.0, 100.0, 0.0))))
    assert d is not None and (d.left, d.right) == (0.0, 0.0)
    assert d.target == 0


def test_the_first_sample_is_claimed_and_a_worse_one_is_not(name):
    c = make_controller(ControllerConfig(name=name), seed=1, robot=0)
    d = c.step(observe())
    assert d.claim is not None and d.claim.robot == 0 and d.claim.target == 0
    better = {0: GBest(0, 5, 1.0, 149.0, 100.0, 0.0)}
    assert c.step(observe(t=0.04, gbest=better)).claim is None


def test_each_robot_takes_the_nearest_target(name):
    far, near = Target(0, 190.0, 140.0, 20.0), Target(1, 60.0, 30.0, 20.0)
    c = make_controller(ControllerConfig(name=name), seed=1, robot=0)
    assert c.step(observe(targets=(far, near))).target == 1


def _drive(name, withhold, steps=250):
    """A lone robot driven by its own commands (Eq. (1)) for `steps` samplings."""
    from agents import laws

    c = make_controller(ControllerConfig(name=name), seed=2, robot=0)
    x, y, th = 20.0, 20.0, -2.0
    heard = (GBest(0, 1, math.hypot(60 - 150, 10 - 100), 60.0, 10.0, 0.0),
             GBest(0, 2, math.hypot(10 - 150, 60 - 100), 10.0, 60.0, 0.0))
    for k in range(steps):
        d = c.step(observe(t=k * 0.04, x=x, y=y, theta=th, heard=heard if k == 1 else (),
                           withhold_positions=withhold))
        x, y, th = laws.drive(x, y, th, d.left, d.right, 0.04)
    return math.hypot(x - TARGET.x, y - TARGET.y)


def test_the_improved_controller_finds_the_target_from_distances_alone():
    start = math.hypot(20 - TARGET.x, 20 - TARGET.y)
    # 10 s at 9.4 cm/s covers 94 cm of the 153, less a turn about: it must have found its way at once.
    assert _drive("improved", withhold=True) < start - 60


def test_the_paper_controller_needs_the_target_position():
    start = math.hypot(20 - TARGET.x, 20 - TARGET.y)
    assert _drive("paper", withhold=True, steps=50) == pytest.approx(start)  # Eq. (4) has nothing to go on


def test_improved_places_a_target_from_ranges():
    from agents.improved import TargetFit

    fit = TargetFit()
    rng = np.random.default_rng(3)
    for k in range(40):
        x, y = rng.uniform(0, 60, size=2)
        fit.add(k * 0.04, x, y, math.hypot(x - 120.0, y - 80.0))
    est = fit.solve(40 * 0.04)
    assert est is not None
    assert est[:2] == pytest.approx((120.0, 80.0), abs=0.05)
    assert np.hypot(*est[2:]) < 0.05


def test_improved_will_not_guess_from_collinear_ranges():
    from agents.improved import TargetFit

    fit = TargetFit()
    for k in range(30):  # a straight line: the target could be on either side of it
        fit.add(k * 0.04, 10.0 + k, 10.0, math.hypot(10.0 + k - 100.0, 10.0 - 60.0))
    assert fit.solve(1.2) is None


def test_improved_tracks_a_moving_target_velocity():
    from agents.improved import TargetFit

    fit = TargetFit()
    rng = np.random.default_rng(5)
    est = None
    for k in range(150):
        t = k * 0.04
        cx, cy = 100.0 + 3.0 * t, 80.0 - 1.0 * t
        x, y = rng.uniform(40, 90), rng.uniform(30, 70)
        fit.add(t, x, y, math.hypot(x - cx, y - cy))
        est = fit.solve(t)
    assert est is not None
    assert est[2:] == pytest.approx((3.0, -1.0), abs=0.2)


def test_controller_config_rejects_unknown_controllers():
    from agents.config import ConfigError, Table

    with pytest.raises(ConfigError, match=r"controller.name: must be one of"):
        ControllerConfig.from_table(Table({"name": "magic"}, "s.toml", "controller."))
