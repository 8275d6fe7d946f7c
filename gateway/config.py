"""The gateway's typed configuration: robots.toml parsed at the edge (deploy/robots.toml)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import msgspec
from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
from msgspec import Meta

from agents import const
from agents.config import ZenohConfig
from agents.configfile import Strict, fail, load
from agents.messages import Limits
from gateway import frames, relay

BAUDS = (9600, 19200, 38400, 57600, 115200)
RECONNECT_PERIOD = 0.5  # s wall, between attempts to reopen a vanished port
HANDSHAKE_TIMEOUT = 1.0  # s wall, per AT query of XBeeDevice.open(); a module answers in ms

A = TypeVar("A")


@dataclass(frozen=True)
class RobotRadio:
    robot: int
    address64: XBee64BitAddress
    address16: XBee16BitAddress | None = None  # only to recognise 0x81 (16-bit source) frames


@dataclass(frozen=True)
class GatewayConfig:
    port: str  # pyserial port or URL
    robots: tuple[RobotRadio, ...]
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    baud: int = 38400
    mode: str = relay.PACKED
    family: str = frames.FAMILY_802154
    handshake: bool = True  # open the module with XBeeDevice (AT queries) on each connect
    period: float = const.SAMPLE_TIME  # s
    max_age: float = const.COMMAND_TIMEOUT  # s
    stats_period: float = const.STATS_PERIOD  # s
    reconnect_period: float = RECONNECT_PERIOD  # s
    handshake_timeout: float = HANDSHAKE_TIMEOUT  # s

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(r.robot for r in self.robots)

    @property
    def limits(self) -> Limits:
        # Commands carry no positions: only the robot id is checked against these.
        return Limits(const.ARENA_WIDTH, const.ARENA_HEIGHT, robots=max(self.ids) + 1)


class _Radio(Strict, frozen=True):
    baud: Literal[BAUDS] = 38400  # type: ignore[valid-type]
    mode: Literal[relay.MODES] = relay.PACKED  # type: ignore[valid-type]
    family: Literal[frames.FAMILIES] = frames.FAMILY_802154  # type: ignore[valid-type]
    handshake: bool = True


class _Robot(Strict, frozen=True):
    id: Annotated[int, Meta(ge=0, le=0xFF)]  # a u8 in the radio payload
    address: str
    address16: str | None = None


class RobotsFile(Strict, frozen=True):
    radio: _Radio = msgspec.field(default_factory=_Radio)
    robots: tuple[_Robot, ...] = ()


def _address(src: str, key: str, text: str, parse: Callable[[str], A]) -> A:
    try:
        return parse(text)
    except ValueError as exc:
        raise fail(src, key, str(exc)) from None


def load_gateway_config(path: str | Path, port: str, zenoh: ZenohConfig) -> GatewayConfig:
    src, f = str(path), load(path, RobotsFile)
    robots: list[RobotRadio] = []
    for i, r in enumerate(f.robots):
        if r.id in {rr.robot for rr in robots}:
            raise fail(src, f"robots[{i}].id", f"robot {r.id} listed twice")
        a64 = _address(src, f"robots[{i}].address", r.address, frames.address64)
        if str(a64) in {str(rr.address64) for rr in robots}:
            raise fail(src, f"robots[{i}].address", f"{a64} given to two robots")
        if a64 == frames.BROADCAST_64:
            raise fail(src, f"robots[{i}].address", "is the broadcast address")
        a16 = None if r.address16 is None else _address(src, f"robots[{i}].address16", r.address16, frames.address16)
        robots.append(RobotRadio(r.id, a64, a16))
    if not robots:
        raise fail(src, "robots", "at least one [[robots]] entry is needed")
    return GatewayConfig(port=port, robots=tuple(robots), zenoh=zenoh, baud=f.radio.baud, mode=f.radio.mode,
                         family=f.radio.family, handshake=f.radio.handshake)
