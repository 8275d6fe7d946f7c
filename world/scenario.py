"""Scenarios: everything a user tunes for one run, loaded from TOML."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from agents import const
from agents.config import (
    ConfigError,
    ControllerConfig,
    SharingConfig,
    Table,
    TargetSpec,
    arena_limits,
    load_targets,
    read_toml,
)
from agents.messages import Limits

CLOCKS = ("lockstep", "realtime")
UNTILS = ("all-reached", "target-path-end")  # when a run stops, besides its time limit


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
    until: str = "all-reached"  # or "target-path-end": every moving target at its path's end
    hold: float = 0.0  # s simulated the run goes on after `until` is met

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


def _check_obstacles(t: Table, obstacles: list[Rect], home: Rect, targets: tuple[TargetSpec, ...]) -> None:
    """What would only show inside the world, after every process started: robots that
    cannot be placed, a target no robot can enter."""
    for i, (o, ot) in enumerate(zip(obstacles, t.tables("obstacles"), strict=True)):
        if o.x0 < home.x1 and home.x0 < o.x1 and o.y0 < home.y1 and home.y0 < o.y1:
            raise ot.fail("rect", f"obstacle {i} {[o.x0, o.y0, o.x1, o.y1]} overlaps the home region robots.home "
                          f"{[home.x0, home.y0, home.x1, home.y1]}: robots start there")
        for k, tg in enumerate(targets):
            if o.x0 <= tg.x - tg.radius and tg.x + tg.radius <= o.x1 and o.y0 <= tg.y - tg.radius \
                    and tg.y + tg.radius <= o.y1:
                raise ot.fail("rect", f"obstacle {i} covers the whole of target {k} (targets[{k}]): "
                              "no robot could reach it")


def load_scenario(path: str | Path, seed: int | None = None, clock: str | None = None) -> Scenario:
    t = read_toml(path)
    t.reject_unknown({"name", "seed", "time_limit", "arena", "robots", "targets", "obstacles",
                      "controller", "clock", "sharing", "until", "hold"})
    limits = arena_limits(t)
    t.table("arena").reject_unknown({"width", "height"})
    robots = t.table("robots")
    robots.reject_unknown({"count", "home", "min_spacing"})
    home = _rect(robots, "home", limits)
    targets = load_targets(t, limits.width, limits.height)
    if not targets:
        raise t.fail("targets", "at least one [[targets]] is required")
    obstacles = []
    for ot in t.tables("obstacles"):
        ot.reject_unknown({"rect"})
        obstacles.append(_rect(ot, "rect", limits))
    _check_obstacles(t, obstacles, home, targets)
    until = t.text("until", "all-reached", UNTILS)
    if until == "target-path-end" and not any(s.path for s in targets):
        raise t.fail("until", "target-path-end needs a target with a path")
    clk = t.table("clock")
    clk.reject_unknown({"mode", "step", "lockstep_timeout", "command_timeout"})
    return Scenario(
        name=t.text("name", Path(path).stem),
        source=str(path),
        seed=t.whole("seed", 0) if seed is None else seed,
        limits=limits,
        home=home,
        min_spacing=robots.num("min_spacing", 12.0, const.ROBOT_DIAMETER),
        targets=targets,
        obstacles=tuple(obstacles),
        controller=ControllerConfig.from_table(t.table("controller")),
        time_limit=t.num("time_limit", 300.0, 1.0),
        clock=clock or clk.text("mode", "lockstep", CLOCKS),
        step=clk.num("step", const.SAMPLE_TIME, 0.001, 1.0),
        lockstep_timeout=clk.num("lockstep_timeout", const.LOCKSTEP_TIMEOUT, 0.01),
        command_timeout=clk.num("command_timeout", const.COMMAND_TIMEOUT, 0.01),
        sharing=SharingConfig.from_table(t.table("sharing")),
        until=until,
        hold=t.num("hold", 0.0, 0.0),
    )


__all__ = ["ConfigError", "Rect", "Scenario", "TargetSpec", "load_scenario"]  # TargetSpec: agents.config
