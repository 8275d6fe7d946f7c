"""Scenarios: everything a user tunes for one run, loaded from TOML."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from agents import const
from agents.config import ConfigError, ControllerConfig, SharingConfig, Table, arena_limits, read_toml
from agents.messages import Limits

CLOCKS = ("lockstep", "realtime")


@dataclass(frozen=True)
class TargetSpec:
    """A circular target area; with a path it is the moving target of Fig. 11."""

    x: float
    y: float
    radius: float
    path: tuple[tuple[float, float], ...] = ()  # waypoints after the start, cm
    speed: float = 0.0  # cm/s along the path
    trigger: float = 15.0  # cm, a robot this close (centre to centre) starts it moving


@dataclass(frozen=True)
class Rect:
    x0: float
    y0: float
    x1: float
    y1: float


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    seed: int
    limits: Limits
    home: Rect  # region where robots start, cm
    min_spacing: float  # cm between robot centres at the start
    targets: tuple[TargetSpec, ...]
    obstacles: tuple[Rect, ...]
    controller: ControllerConfig
    time_limit: float  # s simulated
    clock: str = "lockstep"
    step: float = const.SAMPLE_TIME  # s
    lockstep_timeout: float = const.LOCKSTEP_TIMEOUT  # s wall
    command_timeout: float = const.COMMAND_TIMEOUT  # s
    sharing: SharingConfig = field(default_factory=SharingConfig)  # the agents' gBest edge, reported only

    @property
    def robots(self) -> int:
        return self.limits.robots


def _rect(t: Table, key: str, limits: Limits) -> Rect:
    x0, y0, x1, y1 = t.nums(key, 4)
    if not (x0 < x1 and y0 < y1):
        raise t.fail(key, "must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
    if x0 < 0 or y0 < 0 or x1 > limits.width or y1 > limits.height:
        raise t.fail(key, f"must lie inside the {limits.width} x {limits.height} cm arena")
    return Rect(x0, y0, x1, y1)


def load_scenario(path: str | Path, seed: int | None = None, clock: str | None = None) -> Scenario:
    t = read_toml(path)
    t.reject_unknown({"name", "seed", "time_limit", "arena", "robots", "targets", "obstacles",
                      "controller", "clock", "sharing"})
    limits = arena_limits(t)
    t.table("arena").reject_unknown({"width", "height"})
    robots = t.table("robots")
    robots.reject_unknown({"count", "home", "min_spacing"})
    home = _rect(robots, "home", limits)
    targets = []
    for tt in t.tables("targets"):
        tt.reject_unknown({"x", "y", "radius", "path", "speed", "trigger"})
        spec = TargetSpec(tt.num("x"), tt.num("y"), tt.num("radius", 15.0, 1.0),
                          tuple(tt.points("path")), tt.num("speed", 0.0, 0.0), tt.num("trigger", 15.0, 0.0))
        for i, (px, py) in enumerate(((spec.x, spec.y), *spec.path)):
            if not (0 <= px <= limits.width and 0 <= py <= limits.height):
                raise tt.fail("path" if i else "x", f"point ({px}, {py}) is outside the arena")
        targets.append(spec)
    if not targets:
        raise t.fail("targets", "at least one [[targets]] is required")
    obstacles = []
    for ot in t.tables("obstacles"):
        ot.reject_unknown({"rect"})
        obstacles.append(_rect(ot, "rect", limits))
    clk = t.table("clock")
    clk.reject_unknown({"mode", "step", "lockstep_timeout", "command_timeout"})
    return Scenario(
        name=t.text("name", Path(path).stem),
        source=str(path),
        seed=t.whole("seed", 0) if seed is None else seed,
        limits=limits,
        home=home,
        min_spacing=robots.num("min_spacing", 12.0, const.ROBOT_DIAMETER),
        targets=tuple(targets),
        obstacles=tuple(obstacles),
        controller=ControllerConfig.from_table(t.table("controller")),
        time_limit=t.num("time_limit", 300.0, 1.0),
        clock=clock or clk.text("mode", "lockstep", CLOCKS),
        step=clk.num("step", const.SAMPLE_TIME, 0.001, 1.0),
        lockstep_timeout=clk.num("lockstep_timeout", const.LOCKSTEP_TIMEOUT, 0.01),
        command_timeout=clk.num("command_timeout", const.COMMAND_TIMEOUT, 0.01),
        sharing=SharingConfig.from_table(t.table("sharing")),
    )


__all__ = ["ConfigError", "Rect", "Scenario", "TargetSpec", "load_scenario"]
