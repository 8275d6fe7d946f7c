"""One contract for every controller (agents/contract.py), shipped or a user's, and what sets the improved one apart."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from agents import const, contract, registry
from agents.config import ConfigError, ControllerConfig, check_controller
from agents.messages import GBest, Pose, Target
from agents.protocol import Observation, Range
from agents.registry import make_controller

TARGET = Target(0, 150.0, 100.0, 25.0)


def observe(robot=0, t=0.0, x=20.0, y=20.0, theta=0.0, targets=(TARGET,), sensors=0, gbest=None, heard=(),
            others=(), withhold_positions=False):
    ranges = tuple(Range(g.target, math.hypot(x - g.x, y - g.y), g.radius) for g in targets)
    return Observation(robot, t, Pose(robot, x, y, theta, t), tuple(others),
                       () if withhold_positions else tuple(targets), sensors, gbest or {}, ranges, tuple(heard))


SHIPPED = registry.names()
EXAMPLE = "examples.adaptive_pso:AdaptivePSO"


@pytest.mark.parametrize("check", contract.CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("name", [*SHIPPED, EXAMPLE])
def test_contract(name, check):
    check(contract.maker(name))


USER_CONTROLLER = """
from typing import ClassVar
from agents.protocol import Decision, Observation

class Spin:
    HEARS_ALL_CLAIMS: ClassVar[bool] = False

    def __init__(self, cfg, rng):
        self.cfg = cfg

    def step(self, obs: Observation) -> Decision:
        return Decision(self.cfg.v_max * 2, -self.cfg.v_max, None, None, None)  # over the motor limit
"""


def test_a_user_controller_from_a_temporary_path_runs_through_the_contract(tmp_path, monkeypatch):
    (tmp_path / "my_spin.py").write_text(USER_CONTROLLER)
    monkeypatch.chdir(tmp_path)  # found from the current directory, as `swarm` does for a user's checkout
    outcomes = {o.check: o.failure for o in contract.run_all("my_spin:Spin")}
    assert set(outcomes) == {c.__name__ for c in contract.CHECKS}
    assert "over v_max" in (outcomes["commands_are_bounded_and_finite"] or "")
    assert "did not reach" in (outcomes["reaches_a_lone_target"] or "")
    assert outcomes["same_seed_same_decisions"] is None  # it is deterministic, so that one passes


def test_a_user_controller_by_file_path_in_a_scenario(tmp_path):
    (tmp_path / "ctl.py").write_text(USER_CONTROLLER)
    cfg = check_controller(ControllerConfig(name=f"{tmp_path / 'ctl.py'}:Spin"), "s.toml")
    c = make_controller(cfg, seed=1, robot=0)
    assert c.step(observe()).left == 2 * cfg.v_max


@pytest.mark.parametrize(("name", "reason"), [
    ("magic", "unknown controller 'magic'"),
    ("no_such_module_here:X", "no module named 'no_such_module_here'"),
    ("agents.laws:Nothing", "agents.laws has no Nothing"),
    ("agents.laws:wrap", "is not a controller"),
])
def test_controller_names_that_load_nothing_say_why(name, reason):
    with pytest.raises(ConfigError, match=rf"s.toml: controller.name: .*{re.escape(reason)}"):
        check_controller(ControllerConfig(name=name), "s.toml")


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
    from agents.rangefit import TargetFit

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
    from agents.rangefit import TargetFit

    fit = TargetFit()
    for k in range(30):  # a straight line: the target could be on either side of it
        fit.add(k * 0.04, 10.0 + k, 10.0, math.hypot(10.0 + k - 100.0, 10.0 - 60.0))
    assert fit.solve(1.2) is None


def test_improved_tracks_a_moving_target_velocity():
    from agents.rangefit import TargetFit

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


def test_after_the_reflex_the_improved_controller_does_not_turn_back_into_what_it_avoided():
    from agents.improved import REFLEX_AWAY, reflex_aware

    # By a wall on its right (the right sensor made it pivot left): the wanted heading
    # 20 deg to the right would turn it straight back; it goes a little left instead.
    assert reflex_aware(0.6, 0.25, const.SENSOR_RIGHT) == pytest.approx(0.6 + REFLEX_AWAY)
    assert reflex_aware(0.6, 0.95, const.SENSOR_LEFT) == pytest.approx(0.6 - REFLEX_AWAY)
    assert reflex_aware(0.6, 2.0, const.SENSOR_RIGHT) == 2.0  # turning away already: as wanted
    assert reflex_aware(0.0, 0.1, const.SENSOR_FRONT) == pytest.approx(-math.pi / 2)


def test_an_installed_package_names_its_controller_by_entry_point(monkeypatch):
    from importlib.metadata import EntryPoint

    ep = EntryPoint("adaptive", "examples.adaptive_pso:AdaptivePSO", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [ep] if group == registry.ENTRY_POINT_GROUP else [])
    registry.resolve.cache_clear()
    try:
        assert "adaptive" in registry.names()
        assert registry.resolve("adaptive").__name__ == "AdaptivePSO"
        assert check_controller(ControllerConfig(name="adaptive"), "s.toml").name == "adaptive"
    finally:
        registry.resolve.cache_clear()
