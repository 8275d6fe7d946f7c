"""The gateway's typed configuration: robots.toml parsed at the edge (deploy/robots.toml)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress

from agents import const
from agents.config import Table, ZenohConfig, read_toml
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


def _address(t: Table, key: str, parse: Callable[[str], A]) -> A:
    try:
        return parse(t.text(key))
    except ValueError as exc:
        raise t.fail(key, str(exc)) from None


def load_gateway_config(path: str | Path, port: str, zenoh: ZenohConfig) -> GatewayConfig:
    t = read_toml(path)
    t.reject_unknown({"radio", "robots"})
    radio = t.table("radio")
    radio.reject_unknown({"baud", "mode", "family", "handshake"})
    baud = radio.whole("baud", 38400)
    if baud not in BAUDS:
        raise radio.fail("baud", f"must be one of {', '.join(map(str, BAUDS))}, got {baud}")
    robots: list[RobotRadio] = []
    seen_ids: set[int] = set()
    seen_addr: set[str] = set()
    for r in t.tables("robots"):
        r.reject_unknown({"id", "address", "address16"})
        rid = r.whole("id", lo=0)
        if rid > 0xFF:
            raise r.fail("id", f"must be <= 255 (a u8 in the radio payload), got {rid}")
        if rid in seen_ids:
            raise r.fail("id", f"robot {rid} listed twice")
        a64 = _address(r, "address", frames.address64)
        if str(a64) in seen_addr:
            raise r.fail("address", f"{a64} given to two robots")
        if a64 == frames.BROADCAST_64:
            raise r.fail("address", "is the broadcast address")
        a16 = _address(r, "address16", frames.address16) if r.has("address16") else None
        seen_ids.add(rid)
        seen_addr.add(str(a64))
        robots.append(RobotRadio(rid, a64, a16))
    if not robots:
        raise t.fail("robots", "at least one [[robots]] entry is needed")
    return GatewayConfig(
        port=port, robots=tuple(robots), zenoh=zenoh, baud=baud,
        mode=radio.text("mode", relay.PACKED, relay.MODES),
        family=radio.text("family", frames.FAMILY_802154, frames.FAMILIES),
        handshake=radio.flag("handshake", True),
    )
