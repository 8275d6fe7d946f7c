"""Typed configuration from TOML, parsed at the edge.

Errors name the file, the key and the reason. Frozen dataclasses only; no
option dicts pass through the layers below.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from agents import const, registry
from agents.messages import Limits

TOPOLOGIES = ("global", "radius", "ring", "none")


class ConfigError(ValueError):
    """A configuration file that cannot be used; the text says where and why."""


class Table:
    """A TOML table that knows where it came from, for error messages."""

    def __init__(self, data: dict[str, Any], source: str, prefix: str = "") -> None:
        self.data, self.source, self.prefix = data, source, prefix

    def where(self, key: str) -> str:
        return f"{self.source}: {self.prefix}{key}"

    def fail(self, key: str, reason: str) -> ConfigError:
        return ConfigError(f"{self.where(key)}: {reason}")

    def has(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str) -> Table:
        v = self.data.get(key, {})
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        return Table(v, self.source, f"{self.prefix}{key}.")

    def tables(self, key: str) -> list[Table]:
        v = self.data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
            raise self.fail(key, "must be an array of tables ([[...]])")
        return [Table(t, self.source, f"{self.prefix}{key}[{i}].") for i, t in enumerate(v)]

    def num(self, key: str, default: float | None = None, lo: float | None = None,
            hi: float | None = None) -> float:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number, not {type(v).__name__}")
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}, got {v}")
        if hi is not None and v > hi:
            raise self.fail(key, f"must be <= {hi}, got {v}")
        return float(v)

    def whole(self, key: str, default: int | None = None, lo: int | None = None) -> int:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an integer, not {type(v).__name__}")
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}, got {v}")
        return v

    def text(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        v = self.data.get(key, default)
        if not isinstance(v, str):
            raise self.fail(key, "is required" if v is None else "must be a string")
        if choices and v not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def flag(self, key: str, default: bool) -> bool:
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(key, "must be true or false")
        return v

    def nums(self, key: str, length: int | None = None, default: list[float] | None = None) -> list[float]:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                          for x in v):
            raise self.fail(key, "must be an array of numbers")
        if length is not None and len(v) != length:
            raise self.fail(key, f"must have {length} numbers, got {len(v)}")
        return [float(x) for x in v]

    def points(self, key: str) -> list[tuple[float, float]]:
        v = self.data.get(key, [])
        if not isinstance(v, list):
            raise self.fail(key, "must be an array of [x, y] pairs")
        out = []
        for i, p in enumerate(v):
            if (not isinstance(p, list) or len(p) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in p)):
                raise self.fail(f"{key}[{i}]", "must be an [x, y] pair of numbers")
            out.append((float(p[0]), float(p[1])))
        return out

    def reject_unknown(self, allowed: set[str]) -> None:
        for key in self.data:
            if key not in allowed:
                raise self.fail(key, f"unknown key (known: {', '.join(sorted(allowed))})")


def read_toml(path: str | Path) -> Table:
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return Table(tomllib.load(fh), str(p))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, not a TOML file") from None
    except OSError as exc:  # permission, a device, ...
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text (byte {exc.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


@dataclass(frozen=True)
class TargetSpec:
    """A circular target area; with a path it is the moving target of Fig. 11."""

    x: float
    y: float
    radius: float
    path: tuple[tuple[float, float], ...] = ()  # waypoints after the start, cm
    speed: float = 0.0  # cm/s along the path
    trigger: float = const.TARGET_TRIGGER  # cm, a robot this close (centre to centre) starts it moving


def load_targets(t: Table, width: float, height: float) -> tuple[TargetSpec, ...]:
    """The `[[targets]]` of a scenario or arena file, every point inside the arena."""
    out = []
    for tt in t.tables("targets"):
        tt.reject_unknown({"x", "y", "radius", "path", "speed", "trigger"})
        spec = TargetSpec(tt.num("x"), tt.num("y"), tt.num("radius", const.TARGET_RADIUS, 1.0),
                          tuple(tt.points("path")), tt.num("speed", 0.0, 0.0),
                          tt.num("trigger", const.TARGET_TRIGGER, 0.0))
        for i, (px, py) in enumerate(((spec.x, spec.y), *spec.path)):
            if not (0 <= px <= width and 0 <= py <= height):
                raise tt.fail("path" if i else "x", f"point ({px}, {py}) is outside the arena")
        out.append(spec)
    return tuple(out)


@dataclass(frozen=True)
class ControllerConfig:
    """What a robot's controller is and how it is tuned (paper Sect. 5.2 defaults)."""

    name: str = "paper"
    w: float = const.INERTIA
    c1: float = const.C1
    c2: float = const.C2
    v_max: float = const.V_MAX  # cm/s
    sample_time: float = const.SAMPLE_TIME  # s, H
    steer_gain: float = 4.0  # 1/s, turn rate per rad of error angle
    obstacle_memory: float = 8.0  # s, how long a sensed obstacle is remembered
    lookahead: float = 12.0  # cm, how far ahead "near an obstacle area" looks
    resample: int = 10  # new rand(*) draws when the next position is near an obstacle
    park_margin: float = 1.0  # cm inside the target edge where a robot stops

    @classmethod
    def from_table(cls, t: Table) -> ControllerConfig:
        known = {f.name for f in fields(cls)}
        t.reject_unknown(known)
        d = cls()
        name = t.text("name", d.name)
        try:  # found now, so a run fails before it starts and names the key
            registry.resolve(name)
        except registry.ControllerNotFound as exc:
            raise t.fail("name", str(exc)) from None
        return cls(
            name=name,
            w=t.num("w", d.w, 0.0, 1.5), c1=t.num("c1", d.c1, 0.0, 10.0), c2=t.num("c2", d.c2, 0.0, 10.0),
            v_max=t.num("v_max", d.v_max, 0.1, const.V_MAX),
            sample_time=t.num("sample_time", d.sample_time, 0.001, 1.0),
            steer_gain=t.num("steer_gain", d.steer_gain, 0.1, 100.0),
            obstacle_memory=t.num("obstacle_memory", d.obstacle_memory, 0.0),
            lookahead=t.num("lookahead", d.lookahead, 0.0),
            resample=t.whole("resample", d.resample, 0),
            park_margin=t.num("park_margin", d.park_margin, 0.0),
        )


@dataclass(frozen=True)
class SharingConfig:
    """How gBest claims travel between agents: who hears whom, and what the link does
    to a claim (agents/sharing.py applies it at each agent's receiving edge)."""

    topology: str = "global"  # global: every agent; radius: within `radius`; ring: ids +-1; none: pBest only
    radius: float = 50.0  # cm, receiver to claimer, for topology "radius"
    loss: float = 0.0  # probability that one claim is lost on one link
    delay: float = 0.0  # s simulated, added to every claim
    jitter: float = 0.0  # s simulated, uniform extra delay in [0, jitter]

    @classmethod
    def from_table(cls, t: Table) -> SharingConfig:
        t.reject_unknown({f.name for f in fields(cls)})
        d = cls()
        return cls(topology=t.text("topology", d.topology, TOPOLOGIES), radius=t.num("radius", d.radius, 0.0),
                   loss=t.num("loss", d.loss, 0.0, 1.0), delay=t.num("delay", d.delay, 0.0),
                   jitter=t.num("jitter", d.jitter, 0.0))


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


def arena_limits(t: Table) -> Limits:
    arena = t.table("arena")
    robots = t.table("robots")
    return Limits(
        width=arena.num("width", const.ARENA_WIDTH, 10.0),
        height=arena.num("height", const.ARENA_HEIGHT, 10.0),
        robots=robots.whole("count", 6, 1),
        targets=max(1, len(t.tables("targets"))),
    )


def load_agent_config(path: str | Path, robot: int, zenoh: ZenohConfig, seed: int | None = None,
                      lockstep: bool = True) -> AgentConfig:
    """The agent's view of a scenario or site file: arena, robot count, controller, seed."""
    t = read_toml(path)
    limits = arena_limits(t)
    if not 0 <= robot < limits.robots:
        raise ConfigError(f"{t.source}: robots.count: robot id {robot} is not below {limits.robots}")
    return AgentConfig(
        robot=robot,
        seed=t.whole("seed", 0) if seed is None else seed,
        limits=limits,
        controller=ControllerConfig.from_table(t.table("controller")),
        zenoh=zenoh,
        lockstep=lockstep,
        sharing=SharingConfig.from_table(t.table("sharing")),
    )
