"""Typed configuration from TOML, parsed at the edge.

Each table is a frozen msgspec Struct declaring its keys, types, defaults and
bounds once (agents/configfile.py turns a misfit into `file: key: reason`);
what spans keys is checked here after. No option dicts pass through the layers
below.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import msgspec
from msgspec import Meta

from agents import const, registry
from agents.configfile import ConfigError, Loose, Strict, Table, fail, load, read_toml
from agents.messages import Limits

Topology = Literal["global", "radius", "ring", "none"]
TOPOLOGIES: tuple[str, ...] = get_args(Topology)
AtLeast0 = Annotated[float, Meta(ge=0.0)]
Point = tuple[float, float]


class TargetSpec(Strict, frozen=True):
    """A circular target area; with a path it is the moving target of Fig. 11."""

    x: float
    y: float
    radius: Annotated[float, Meta(ge=1.0)] = const.TARGET_RADIUS  # cm
    path: tuple[Point, ...] = ()  # waypoints after the start, cm
    speed: AtLeast0 = 0.0  # cm/s along the path
    trigger: AtLeast0 = const.TARGET_TRIGGER  # cm, a robot this close (centre to centre) starts it moving


def check_targets(source: str, targets: tuple[TargetSpec, ...], width: float, height: float) -> None:
    """Every point of every `[[targets]]` (scenario or arena file) inside the arena."""
    for k, spec in enumerate(targets):
        for i, (px, py) in enumerate(((spec.x, spec.y), *spec.path)):
            if not (0 <= px <= width and 0 <= py <= height):
                raise fail(source, f"targets[{k}].{'path' if i else 'x'}", f"point ({px}, {py}) is outside the arena")


class ControllerConfig(Strict, frozen=True):
    """What a robot's controller is and how it is tuned (paper Sect. 5.2 defaults)."""

    name: str = "paper"
    w: Annotated[float, Meta(ge=0.0, le=1.5)] = const.INERTIA
    c1: Annotated[float, Meta(ge=0.0, le=10.0)] = const.C1
    c2: Annotated[float, Meta(ge=0.0, le=10.0)] = const.C2
    v_max: Annotated[float, Meta(ge=0.1, le=const.V_MAX)] = const.V_MAX  # cm/s
    sample_time: Annotated[float, Meta(ge=0.001, le=1.0)] = const.SAMPLE_TIME  # s, H
    steer_gain: Annotated[float, Meta(ge=0.1, le=100.0)] = 4.0  # 1/s, turn rate per rad of error angle
    obstacle_memory: AtLeast0 = 8.0  # s, how long a sensed obstacle is remembered
    lookahead: AtLeast0 = 12.0  # cm, how far ahead "near an obstacle area" looks
    resample: Annotated[int, Meta(ge=0)] = 10  # new rand(*) draws when the next position is near an obstacle
    park_margin: AtLeast0 = 1.0  # cm inside the target edge where a robot stops


def check_controller(c: ControllerConfig, source: str, key: str = "controller") -> ControllerConfig:
    """`c` if its name loads a controller: found now, so a run fails before it starts."""
    try:
        registry.resolve(c.name)
    except registry.ControllerNotFound as exc:
        raise fail(source, f"{key}.name", str(exc)) from None
    return c


class SharingConfig(Strict, frozen=True):
    """How gBest claims travel between agents: who hears whom, and what the link does
    to a claim (agents/sharing.py applies it at each agent's receiving edge)."""

    topology: Topology = "global"  # global: every agent; radius: within `radius`; ring: ids +-1; none: pBest only
    radius: AtLeast0 = 50.0  # cm, receiver to claimer, for topology "radius"
    loss: Annotated[float, Meta(ge=0.0, le=1.0)] = 0.0  # probability that one claim is lost on one link
    delay: AtLeast0 = 0.0  # s simulated, added to every claim
    jitter: AtLeast0 = 0.0  # s simulated, uniform extra delay in [0, jitter]


class Arena(Loose, frozen=True):
    width: Annotated[float, Meta(ge=10.0)] = const.ARENA_WIDTH  # cm
    height: Annotated[float, Meta(ge=10.0)] = const.ARENA_HEIGHT  # cm


class Robots(Loose, frozen=True):
    count: Annotated[int, Meta(ge=1)] = 6


class AgentFile(Loose, kw_only=True, frozen=True):
    """An agent's view of a scenario, arena or site file: the rest is other processes'."""

    seed: int = 0
    arena: Arena = msgspec.field(default_factory=Arena)
    robots: Robots = msgspec.field(default_factory=Robots)
    targets: tuple[dict[str, Any], ...] = ()
    controller: ControllerConfig = msgspec.field(default_factory=ControllerConfig)
    sharing: SharingConfig = msgspec.field(default_factory=SharingConfig)

    @property
    def limits(self) -> Limits:
        return Limits(self.arena.width, self.arena.height, self.robots.count, max(1, len(self.targets)))


@dataclass(frozen=True)
class ZenohConfig:
    """How a process joins the bus. Scouting is always off: every link is explicit."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    user: str = ""  # usrpwd authentication (deploy/README.md); empty: none
    password: str = field(default="", repr=False)
    root_ca: str = ""  # PEM file of the CA that signed the router's certificate, for tls/ endpoints
    config_file: str = ""  # a zenoh JSON5 file (the router's auth, access control, TLS); flags override it


@dataclass(frozen=True)
class AgentConfig:
    """Everything one agent process needs: which robot, where, how to steer."""

    robot: int
    seed: int
    limits: Limits
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    lockstep: bool = True
    sharing: SharingConfig = field(default_factory=SharingConfig)


def load_limits(path: str | Path) -> Limits:
    """The arena and robot count of a scenario, arena or site file."""
    return load(path, AgentFile).limits


def load_agent_config(path: str | Path, robot: int, zenoh: ZenohConfig, seed: int | None = None,
                      lockstep: bool = True) -> AgentConfig:
    """The agent's view of a scenario or site file: arena, robot count, controller, seed."""
    f = load(path, AgentFile)
    limits = f.limits
    if not 0 <= robot < limits.robots:
        raise fail(str(path), "robots.count", f"robot id {robot} is not below {limits.robots}")
    return AgentConfig(robot=robot, seed=f.seed if seed is None else seed, limits=limits,
                       controller=check_controller(f.controller, str(path)), zenoh=zenoh, lockstep=lockstep,
                       sharing=f.sharing)


# ConfigError, Table and read_toml are agents.configfile's, named here too for the loaders that import them from here.
__all__ = ["TOPOLOGIES", "AgentConfig", "AgentFile", "Arena", "ConfigError", "ControllerConfig", "Robots",
           "SharingConfig", "Table", "TargetSpec", "ZenohConfig", "check_controller", "check_targets",
           "load_agent_config", "load_limits", "read_toml"]
