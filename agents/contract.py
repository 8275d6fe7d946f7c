"""The controller contract: what every controller must do, shipped or a user's.

Each check builds fresh controllers through `make` and raises ContractFailure
saying what went wrong. tests/test_controllers.py runs them on every shipped
controller and on a user controller loaded from a temporary path;
`swarm check-controller pkg.module:Class` runs them on anyone's.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass

import msgspec
import numpy as np

from agents import const, laws
from agents.config import ControllerConfig
from agents.messages import GBest, Pose, Target
from agents.protocol import Controller, Decision, Observation, Range
from agents.registry import make_controller

Make = Callable[[int, int], Controller]  # (seed, robot) -> a fresh controller
TARGET = Target(0, 150.0, 100.0, 25.0)
H = const.SAMPLE_TIME


class ContractFailure(AssertionError):
    """A controller that breaks the contract; the text says how."""


def _check(ok: bool, why: str) -> None:
    if not ok:
        raise ContractFailure(why)


def observe(robot: int = 0, t: float = 0.0, x: float = 20.0, y: float = 20.0, theta: float = 0.0,
            targets: tuple[Target, ...] = (TARGET,), sensors: int = 0, gbest: dict[int, GBest] | None = None,
            heard: tuple[GBest, ...] = (), others: tuple[Pose, ...] = (), reflex: bool = False) -> Observation:
    """An observation as the agent builds it (agents/agent.py)."""
    ranges = tuple(Range(g.target, math.hypot(x - g.x, y - g.y), g.radius) for g in targets)
    return Observation(robot, t, Pose(robot, x, y, theta, t), others, targets, sensors, gbest or {}, ranges,
                       heard, reflex, (const.ARENA_WIDTH, const.ARENA_HEIGHT))


def _valid(d: Decision, robot: int, targets: tuple[Target, ...]) -> None:
    _check(math.isfinite(d.left) and math.isfinite(d.right), f"wheel speeds not finite: {d.left}, {d.right}")
    _check(max(abs(d.left), abs(d.right)) <= const.V_MAX + 1e-9,
           f"wheel speed over v_max {const.V_MAX} cm/s: {d.left:.2f}, {d.right:.2f}")
    ids = {t.target for t in targets}
    _check(d.target is None or d.target in ids, f"decision names target {d.target}, not one of {sorted(ids)}")
    if d.claim is not None:
        c = d.claim
        _check(c.robot == robot, f"claim made for robot {c.robot}, not the robot itself ({robot})")
        _check(c.target in ids, f"claim for unknown target {c.target}")
        _check(all(math.isfinite(v) for v in (c.fitness, c.x, c.y)), f"claim with non-finite figures: {c}")


def commands_are_bounded_and_finite(make: Make) -> None:
    """Any pose, sensor bits, robots nearby, reflex on or off: finite, within the motors' limit."""
    c = make(1, 0)
    rng = np.random.default_rng(0)
    for k in range(300):
        x, y, th = rng.uniform(5, 195), rng.uniform(5, 145), rng.uniform(-math.pi, math.pi)
        others = tuple(Pose(j, float(rng.uniform(5, 195)), float(rng.uniform(5, 145)), 0.0, k * H)
                       for j in range(1, int(rng.integers(0, 4)) + 1))
        _valid(c.step(observe(t=k * H, x=x, y=y, theta=th, sensors=int(rng.integers(0, 8)), others=others,
                              reflex=bool(rng.integers(0, 2)))), 0, (TARGET,))


def same_seed_same_decisions(make: Make) -> None:
    """Lockstep runs are reproducible only if a controller is a function of its seed and inputs."""
    def run(seed: int) -> list[tuple[float, float]]:
        c = make(seed, 3)
        out = []
        for k in range(60):
            d = c.step(observe(robot=3, t=k * H, x=20 + k * 0.3, y=20 + k * 0.2, theta=0.5))
            out.append((d.left, d.right))
        return out

    _check(run(7) == run(7), "two controllers with the same seed decided differently on the same inputs")


def no_target_known_is_no_failure(make: Make) -> None:
    """With no target known (a frame without areas) a controller must not fail."""
    c = make(1, 0)
    for k in range(5):
        d = c.step(observe(t=k * H, targets=()))
        _valid(d, 0, ())


def a_robot_deep_inside_its_target_stands_still(make: Make) -> None:
    """Robots that have arrived leave room for those still coming."""
    c = make(1, 0)
    d = None
    heard = (GBest(0, 1, 40.0, 150.0, 60.0, 0.0), GBest(0, 2, 30.0, 120.0, 100.0, 0.0))
    for k in range(20):  # a controller that places targets from ranges needs a few
        d = c.step(observe(t=k * H, x=TARGET.x + 1.0 - 0.01 * k, y=TARGET.y, theta=1.0, heard=heard))
    assert d is not None
    _check((d.left, d.right) == (0.0, 0.0), f"a robot 1 cm from its target's centre drives: {d.left}, {d.right}")
    _check(d.target == 0, f"a robot inside target 0 names target {d.target}")


def claims_only_what_beats_the_gbest(make: Make) -> None:
    """The first sample is news and is claimed; one worse than the known gBest is not."""
    c = make(1, 0)
    d = c.step(observe())
    _check(d.claim is not None and d.claim.target == 0, "the first sample of a target was not claimed")
    better = {0: GBest(0, 5, 1.0, 149.0, 100.0, 0.0)}
    _check(c.step(observe(t=H, gbest=better)).claim is None, "claimed a spot worse than the gBest it was given")


def takes_the_nearest_target(make: Make) -> None:
    """Fig. 3: each robot goes for its nearest target."""
    far, near = Target(0, 190.0, 140.0, 20.0), Target(1, 60.0, 30.0, 20.0)
    _check(make(1, 0).step(observe(targets=(far, near))).target == 1, "did not take the nearest target")


def reaches_a_lone_target(make: Make) -> None:
    """A lone robot driven by its own commands (Eq. (1)) gets into a target area 130 cm away
    within 60 s (14 s at v_max)."""
    c = make(2, 0)
    x, y, th = 20.0, 20.0, -2.0
    for k in range(int(60 / H)):
        d = c.step(observe(t=k * H, x=x, y=y, theta=th))
        left, right = laws.clamp_wheels(d.left, d.right, const.V_MAX)
        x, y, th = laws.drive(x, y, th, left, right, H)
        if math.hypot(x - TARGET.x, y - TARGET.y) <= TARGET.radius:
            return
    raise ContractFailure(f"a lone robot did not reach the target in 60 s (ended at {x:.0f}, {y:.0f})")


CHECKS: tuple[Callable[[Make], None], ...] = (
    commands_are_bounded_and_finite, same_seed_same_decisions, no_target_known_is_no_failure,
    a_robot_deep_inside_its_target_stands_still, claims_only_what_beats_the_gbest, takes_the_nearest_target,
    reaches_a_lone_target,
)


def maker(name: str, cfg: ControllerConfig | None = None) -> Make:
    """Fresh controllers of one registry name with the paper's parameters."""
    conf = msgspec.structs.replace(cfg or ControllerConfig(), name=name)
    return lambda seed, robot: make_controller(conf, seed, robot)


@dataclass(frozen=True)
class Outcome:
    check: str
    failure: str | None  # None: passed


def run_all(name: str) -> list[Outcome]:
    """Every check on one controller; an exception inside the controller is a failure too."""
    make = maker(name)
    out = []
    for check in CHECKS:
        try:
            check(make)
            out.append(Outcome(check.__name__, None))
        except Exception as exc:
            out.append(Outcome(check.__name__, f"{type(exc).__name__}: {exc}"))
    return out


def main(name: str) -> int:
    """`swarm check-controller`: one line per check; exit 1 if any fails."""
    from agents import registry

    try:
        registry.resolve(name)
    except registry.ControllerNotFound as exc:
        print(f"swarm check-controller: {exc}", file=sys.stderr)
        return 2
    outcomes = run_all(name)
    for o in outcomes:
        print(f"{'ok  ' if o.failure is None else 'FAIL'} {o.check}" + ("" if o.failure is None else f": {o.failure}"))
    failed = sum(o.failure is not None for o in outcomes)
    print(f"{name}: {len(outcomes) - failed}/{len(outcomes)} contract checks passed")
    return 1 if failed else 0
