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

from agents import const, registry
from agents.configfile import ConfigError, Loose, Strict, Table, doc, fail, load, read_toml
from agents.messages import Limits

Topology = Literal["global", "radius", "ring", "none"]
TOPOLOGIES: tuple[str, ...] = get_args(Topology)
Point = tuple[float, float]


class TargetSpec(Strict, frozen=True):
    """A circular target area; with a path it is the moving target of Fig. 11."""

    x: Annotated[float, doc("centre; at least one [[targets]] table, inside the arena", "cm")]
    y: Annotated[float, doc(unit="cm")]
    radius: Annotated[float, doc(unit="cm", ge=1.0)] = const.TARGET_RADIUS
    path: Annotated[tuple[Point, ...], doc("waypoints after the centre: a moving target", "cm",
                                           kind="[[x, y], ...]")] = ()
    speed: Annotated[float, doc("along the path", "cm/s", ge=0.0)] = 0.0
    trigger: Annotated[float, doc("a robot this close (centre to centre) starts it moving", "cm",
                                  ge=0.0)] = const.TARGET_TRIGGER


def check_targets(source: str, targets: tuple[TargetSpec, ...], width: float, height: float) -> None:
    """Every point of every `[[targets]]` (scenario or arena file) inside the arena."""
    for k, spec in enumerate(targets):
        for i, (px, py) in enumerate(((spec.x, spec.y), *spec.path)):
            if not (0 <= px <= width and 0 <= py <= height):
                raise fail(source, f"targets[{k}].{'path' if i else 'x'}", f"point ({px}, {py}) is outside the arena")


class ControllerConfig(Strict, frozen=True):
    """What a robot's controller is and how it is tuned (paper Sect. 5.2 defaults)."""

    name: Annotated[str, doc("docs/algorithm.md; or your own: pkg.module:Class, file.py:Class (README)",
                             choices=tuple(registry.BUILTIN))] = "paper"
    w: Annotated[float, doc("PSO inertia", ge=0.0, le=1.5)] = const.INERTIA
    c1: Annotated[float, doc("PSO cognitive (pBest) weight", ge=0.0, le=10.0)] = const.C1
    c2: Annotated[float, doc("PSO social (gBest) weight", ge=0.0, le=10.0)] = const.C2
    v_max: Annotated[float, doc("top wheel speed", "cm/s", ge=0.1, le=const.V_MAX)] = const.V_MAX
    sample_time: Annotated[float, doc("H, the PSO step", "s", ge=0.001, le=1.0)] = const.SAMPLE_TIME
    steer_gain: Annotated[float, doc("turn rate per rad of heading error", "1/s", ge=0.1, le=100.0)] = 4.0
    obstacle_memory: Annotated[float, doc("how long a sensed obstacle is remembered", "s", ge=0.0)] = 8.0
    lookahead: Annotated[float, doc("how far ahead 'near an obstacle' looks", "cm", ge=0.0)] = 12.0
    resample: Annotated[int, doc("new random draws when the next position is near an obstacle", ge=0)] = 10
    park_margin: Annotated[float, doc("inside the target edge where a robot stops", "cm", ge=0.0)] = 1.0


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

    topology: Annotated[Topology, doc("who hears whose gBest claims")] = "global"
    radius: Annotated[float, doc("receiver to claimer, for topology radius", "cm", ge=0.0)] = 50.0
    loss: Annotated[float, doc("probability that one claim is lost on one link", ge=0.0, le=1.0)] = 0.0
    delay: Annotated[float, doc("added to every claim", "s simulated", ge=0.0)] = 0.0
    jitter: Annotated[float, doc("uniform extra delay in [0, jitter]", "s simulated", ge=0.0)] = 0.0


class Arena(Loose, frozen=True):
    width: Annotated[float, doc(unit="cm", ge=10.0)] = const.ARENA_WIDTH
    height: Annotated[float, doc(unit="cm", ge=10.0)] = const.ARENA_HEIGHT


class ArenaTable(Arena, forbid_unknown_fields=True, frozen=True):
    """`[arena]` in a file that is the arena's own (a scenario, the tracker's arena): no other keys."""


class Robots(Loose, frozen=True):
    count: Annotated[int, doc(ge=1)] = 6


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
__all__ = ["TOPOLOGIES", "AgentConfig", "AgentFile", "Arena", "ArenaTable", "ConfigError", "ControllerConfig", "Robots",
           "SharingConfig", "Table", "TargetSpec", "ZenohConfig", "check_controller", "check_targets",
           "load_agent_config", "load_limits", "read_toml"]
