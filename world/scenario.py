"""Scenarios: everything a user tunes for one run, loaded from TOML."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, get_args

import msgspec

from agents import const
from agents.config import (
    ArenaTable,
    ConfigError,
    ControllerConfig,
    Robots,
    SharingConfig,
    TargetSpec,
    check_controller,
    check_targets,
)
from agents.configfile import Strict, doc, fail, load
from agents.messages import Limits

Clock = Literal["lockstep", "realtime"]
Until = Literal["all-reached", "target-path-end"]  # when a run stops, besides its time limit
CLOCKS: tuple[str, ...] = get_args(Clock)
UNTILS: tuple[str, ...] = get_args(Until)
Box = tuple[float, float, float, float]  # x0, y0, x1, y1 (cm)
BOX = "[x0, y0, x1, y1]"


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


# --- the file's shape (docs/scenarios.md, swarm/scenario_ref.py) ------------------------

class _Robots(Robots, forbid_unknown_fields=True, kw_only=True, frozen=True):
    home: Annotated[Box, doc("where robots start; inside the arena, x0 < x1, y0 < y1", "cm", kind=BOX)]
    min_spacing: Annotated[float, doc("between robot centres at the start", "cm", ge=const.ROBOT_DIAMETER)] = 12.0


class _Obstacle(Strict, frozen=True):
    rect: Annotated[Box, doc("one per [[obstacles]] table, inside the arena", "cm", kind=BOX)]


class _Clock(Strict, frozen=True):
    mode: Annotated[Clock, doc("`--lockstep` / `--realtime` override it")] = "lockstep"
    step: Annotated[float, doc("simulated time per world step", "s", ge=0.001, le=1.0)] = const.SAMPLE_TIME
    lockstep_timeout: Annotated[float, doc("a command missing this long counts as stop", "s wall",
                                           ge=0.01)] = const.LOCKSTEP_TIMEOUT
    command_timeout: Annotated[float, doc("a command older than this means stop", "s",
                                          ge=0.01)] = const.COMMAND_TIMEOUT


class ScenarioFile(Strict, kw_only=True, frozen=True):
    """A scenario file's keys, in the order docs/scenarios.md lists them."""

    name: Annotated[str | None, doc("the run's name in summaries and pictures", shown="the file's stem")] = None
    seed: Annotated[int, doc("seeds every random draw; `--seed` overrides it")] = 0
    time_limit: Annotated[float, doc("the run stops here if not all reached", "s simulated", ge=1.0)] = 300.0
    arena: ArenaTable = msgspec.field(default_factory=ArenaTable)
    robots: _Robots
    targets: tuple[TargetSpec, ...] = ()
    obstacles: tuple[_Obstacle, ...] = ()
    controller: ControllerConfig = msgspec.field(default_factory=ControllerConfig)
    until: Annotated[Until, doc("when the run stops besides its time limit: every robot reached, or a moving "
                                "target's path ended")] = "all-reached"
    hold: Annotated[float, doc("the run goes on this long after `until` is met", "s simulated", ge=0.0)] = 0.0
    clock: _Clock = msgspec.field(default_factory=_Clock)
    sharing: SharingConfig = msgspec.field(default_factory=SharingConfig)


def _rect(src: str, key: str, box: Box, limits: Limits) -> Rect:
    x0, y0, x1, y1 = box
    if not (x0 < x1 and y0 < y1):
        raise fail(src, key, "must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
    if x0 < 0 or y0 < 0 or x1 > limits.width or y1 > limits.height:
        raise fail(src, key, f"must lie inside the {limits.width} x {limits.height} cm arena")
    return Rect(x0, y0, x1, y1)


def _check_obstacles(src: str, obstacles: tuple[Rect, ...], home: Rect, targets: tuple[TargetSpec, ...]) -> None:
    """What would only show inside the world, after every process started: robots that
    cannot be placed, a target no robot can enter."""
    for i, o in enumerate(obstacles):
        key = f"obstacles[{i}].rect"
        if o.x0 < home.x1 and home.x0 < o.x1 and o.y0 < home.y1 and home.y0 < o.y1:
            raise fail(src, key, f"obstacle {i} {[o.x0, o.y0, o.x1, o.y1]} overlaps the home region robots.home "
                       f"{[home.x0, home.y0, home.x1, home.y1]}: robots start there")
        for k, tg in enumerate(targets):
            if o.x0 <= tg.x - tg.radius and tg.x + tg.radius <= o.x1 and o.y0 <= tg.y - tg.radius \
                    and tg.y + tg.radius <= o.y1:
                raise fail(src, key, f"obstacle {i} covers the whole of target {k} (targets[{k}]): "
                           "no robot could reach it")


def load_scenario(path: str | Path, seed: int | None = None, clock: str | None = None) -> Scenario:
    src = str(path)
    f = load(path, ScenarioFile)
    limits = Limits(f.arena.width, f.arena.height, f.robots.count, max(1, len(f.targets)))
    home = _rect(src, "robots.home", f.robots.home, limits)
    check_targets(src, f.targets, limits.width, limits.height)
    if not f.targets:
        raise fail(src, "targets", "at least one [[targets]] is required")
    obstacles = tuple(_rect(src, f"obstacles[{i}].rect", o.rect, limits) for i, o in enumerate(f.obstacles))
    _check_obstacles(src, obstacles, home, f.targets)
    if f.until == "target-path-end" and not any(s.path for s in f.targets):
        raise fail(src, "until", "target-path-end needs a target with a path")
    return Scenario(
        name=Path(path).stem if f.name is None else f.name, source=src,
        seed=f.seed if seed is None else seed, limits=limits, home=home, min_spacing=f.robots.min_spacing,
        targets=f.targets, obstacles=obstacles, controller=check_controller(f.controller, src),
        time_limit=f.time_limit, clock=clock or f.clock.mode, step=f.clock.step,
        lockstep_timeout=f.clock.lockstep_timeout, command_timeout=f.clock.command_timeout,
        sharing=f.sharing, until=f.until, hold=f.hold,
    )


__all__ = ["ConfigError", "Rect", "Scenario", "TargetSpec", "load_scenario"]  # TargetSpec: agents.config
