"""The gateway: Zenoh keys <-> XBee API frames on one serial port.

To the robots: every robot's command key (keys.CMD_ALL) -> Relay (staleness,
unicast or packed) -> transmit requests. From the robots: receive frames ->
Status payloads -> SensorReport on keys.sensors_key(robot), exactly what the
simulated world publishes, so an agent cannot tell which one it is talking to.

`GatewayNode` is the logic with no I/O (STYLE.md lesson 13): inputs are
commands `(key, payload, now)`, unescaped frames from the serial line and link
events; outputs are puts and frames to write. `run` owns Zenoh and the serial
link: zenoh's callbacks and the link's thread only queue items, one thread
feeds them to the node in arrival order. Statistics go out as a Stats message
on keys.stats_key(ROLE_GATEWAY, 0) (put every stats period, and answered as a
queryable): frames sent, transmit-status failures, bad frames of every kind,
frames of types the gateway does not use, and each robot's report age.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import time
from dataclasses import dataclass, field
from typing import Final

import zenoh

from agents import keys
from agents.bus import Drops, Inbox, Stop, session_for
from agents.messages import SensorReport, Stats, WheelCommand
from gateway import frames, relay
from gateway import payload as pl
from gateway.config import GatewayConfig
from gateway.link import ModuleInfo, SerialLink

log = logging.getLogger(__name__)

RADIO: Final = "radio"  # Inbox kind of a frame from the link
LINK: Final = "link"  # Inbox kind of a link state change
TX_STATUS_WAIT: Final = 1.0  # s, a unicast frame with no transmit status by then is counted as missing
NEVER: Final = -1.0  # report age of a robot never heard from (Stats figures must be finite)
PROCESS: Final = f"{keys.ROLE_GATEWAY}/0"


@dataclass
class RobotLink:
    last_report: float | None = None  # monotonic s
    tx_failed: int = 0
    status: pl.Status | None = None


@dataclass
class Counters:
    frames_sent: int = 0
    frames_unsent: int = 0  # port down or write failed
    tx_ok: int = 0
    tx_failed: int = 0
    tx_no_status: int = 0
    reports: int = 0
    bad_frame: int = 0  # passed the checksum, rejected by digi-xbee
    bad_payload: int = 0
    unknown_source: int = 0
    id_mismatch: int = 0
    other_frames: int = 0
    link_changes: int = 0
    extra: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Write:
    """One escaped frame for the serial line; robot None is a broadcast."""

    data: bytes
    robot: int | None
    frame_id: int


@dataclass(frozen=True)
class LinkFigures:
    """What the runner's serial link counted, for the stats."""

    up: bool = False
    connects: int = 0
    bytes_out: int = 0
    bytes_in: int = 0
    split: dict[str, int] = field(default_factory=dict)  # FrameSplitter counts


class GatewayNode:
    def __init__(self, cfg: GatewayConfig) -> None:
        self.cfg = cfg
        self.relay = relay.Relay(cfg.ids, cfg.mode, cfg.period, cfg.max_age)
        self.drops = Drops()
        self.count = Counters()
        self.robots = {r.robot: RobotLink() for r in cfg.robots}
        self.address = {r.robot: r.address64 for r in cfg.robots}
        self.by64 = {str(r.address64): r for r in cfg.robots}
        self.by16 = {str(r.address16): r for r in cfg.robots if r.address16 is not None}
        self.family = cfg.family
        self.module: ModuleInfo | None = None
        self.pending: dict[int, tuple[int, float]] = {}  # frame id -> (robot, sent at)
        self._frame_id = 0

    # --- to the robots ---------------------------------------------------------------
    def on_command(self, key: str, payload: bytes, now: float) -> None:
        cmd = self.drops.decode(key, payload, WheelCommand.decode, self.cfg.limits)
        if cmd is None:
            return
        if keys.cmd_key(cmd.robot) != key:
            self.drops.add(key, f"command for robot {cmd.robot} on the wrong key")
        elif cmd.robot not in self.robots:
            self.drops.add(key, f"robot {cmd.robot} has no radio address in the robots file")
        else:
            self.relay.offer(cmd, now)

    def _next_frame_id(self) -> int:
        self._frame_id = self._frame_id % 255 + 1  # 0 would mean "no transmit status"
        return self._frame_id

    def due(self, now: float) -> list[Write]:
        """The frames to write now (the relay decides); report each with `written`."""
        out = []
        for s in self.relay.due(now):
            if s.robot is None:
                # Broadcasts are never acknowledged: a transmit status would only cost serial bytes.
                fid, dest = frames.NO_STATUS_FRAME_ID, frames.BROADCAST_64
            else:
                fid, dest = self._next_frame_id(), self.address[s.robot]
            out.append(Write(frames.tx_frame(self.family, dest, s.data, fid), s.robot, fid))
        return out

    def written(self, w: Write, ok: bool, now: float) -> None:
        if not ok:
            self.count.frames_unsent += 1
            return
        self.count.frames_sent += 1
        if w.robot is not None:
            self.pending[w.frame_id] = (w.robot, now)

    def next_wake(self, now: float) -> float:
        return self.relay.next_due(now)

    def age(self, now: float) -> None:
        for fid, (_, at) in list(self.pending.items()):
            if now - at > TX_STATUS_WAIT:
                del self.pending[fid]
                self.count.tx_no_status += 1

    # --- from the robots ---------------------------------------------------------------
    def on_serial(self, raw: bytes, now: float) -> list[tuple[str, bytes]]:
        """One checksummed frame from the serial line -> the puts it causes. The one path every
        frame takes: whatever it cannot use, whatever the exception (digi-xbee raises more than
        ValueError on odd frames), is counted and dropped; the gateway never stops on a frame."""
        try:
            report = self._frame(raw, now)
        except Exception as exc:  # whatever it is: count it, never crash (see the docstring)
            self.count.bad_frame += 1
            log.debug("bad frame %s: %s: %s", raw.hex(), type(exc).__name__, exc)
            return []
        return [] if report is None else [(keys.sensors_key(report.robot), report.encode())]

    def _frame(self, raw: bytes, now: float) -> SensorReport | None:
        msg = frames.parse(raw)
        if isinstance(msg, frames.TxResult):
            robot, _ = self.pending.pop(msg.frame_id, (None, 0.0))
            if msg.ok:
                self.count.tx_ok += 1
            else:
                self.count.tx_failed += 1
                if robot is not None:
                    self.robots[robot].tx_failed += 1
            return None
        if isinstance(msg, frames.Other):
            self.count.other_frames += 1
            return None
        radio = (self.by64.get(str(msg.source64)) if msg.source64 is not None
                 else self.by16.get(str(msg.source16)))
        if radio is None:
            self.count.unknown_source += 1
            return None
        try:
            st = pl.Status.decode(msg.data)
        except ValueError:
            self.count.bad_payload += 1
            return None
        if st.robot_id != radio.robot:
            # A robot flashed with another's id would steer by the wrong packed slot: say so.
            self.count.id_mismatch += 1
            return None
        link = self.robots[radio.robot]
        link.last_report, link.status = now, st
        self.count.reports += 1
        return SensorReport(radio.robot, st.sensors, st.reflex_active,
                            self.relay.applied(radio.robot, st.last_seq), time.time())

    def on_link(self, up: bool, detail: str, info: ModuleInfo | None) -> None:
        self.count.link_changes += 1
        if up and info is not None and info.family != self.family:
            log.info("module speaks %s frames, not the configured %s: using %s", info.family,
                     self.family, info.family)
            self.family = info.family
        if up:
            self.module = info
        log.info("radio link %s: %s", "up" if up else "down", detail)

    # --- statistics ------------------------------------------------------------------
    def stats(self, now: float, link: LinkFigures) -> Stats:
        c, split = self.count, link.split
        fig: dict[str, float] = {
            "link_up": float(link.up), "connects": link.connects,
            "frames_sent": c.frames_sent, "frames_unsent": c.frames_unsent,
            "bytes_sent": link.bytes_out, "bytes_received": link.bytes_in,
            "tx_ok": c.tx_ok, "tx_failed": c.tx_failed, "tx_no_status": c.tx_no_status,
            "frames_received": split.get("frames", 0), "reports": c.reports,
            "bad_checksum": split.get("bad_checksum", 0), "bad_length": split.get("bad_length", 0),
            "truncated": split.get("truncated", 0), "garbage_bytes": split.get("garbage_bytes", 0),
            "bad_frame": c.bad_frame, "bad_payload": c.bad_payload,
            "unknown_source": c.unknown_source, "id_mismatch": c.id_mismatch,
            "other_frames": c.other_frames, "commands_expired": self.relay.expired,
        }
        fig["bad_frames"] = sum(fig[k] for k in ("bad_checksum", "bad_length", "truncated", "bad_frame",
                                                  "bad_payload"))
        for rid, rl in sorted(self.robots.items()):
            fig[f"report_age_s/{rid}"] = NEVER if rl.last_report is None else round(now - rl.last_report, 4)
            fig[f"tx_failed/{rid}"] = rl.tx_failed
            if rl.status is not None:
                # The robot's own counts of frames it could not use.
                fig[f"robot_bad_checksum/{rid}"] = rl.status.bad_checksum
                fig[f"robot_bad_length/{rid}"] = rl.status.bad_length
                fig[f"robot_bad_type/{rid}"] = rl.status.bad_type
                fig[f"robot_timed_out/{rid}"] = float(rl.status.timed_out)
        return Stats(PROCESS, dict(self.drops.counts), {k: float(v) for k, v in fig.items()})


# --- the runner: Zenoh and the serial link around the node -------------------------------
def _figures(link: SerialLink) -> LinkFigures:
    return LinkFigures(link.up, link.connects, link.bytes_out, link.bytes_in, dict(link.splitter.counts))


def run(cfg: GatewayConfig, stop: Stop) -> int:
    node = GatewayNode(cfg)
    events: queue.SimpleQueue[tuple[bool, str, ModuleInfo | None]] = queue.SimpleQueue()
    with session_for(cfg.zenoh) as s:
        inbox = Inbox()
        inbox.subscribe(s, keys.CMD_ALL, WheelCommand.KIND)
        stats_key = keys.stats_key(keys.ROLE_GATEWAY, 0)
        last_stats = [node.stats(time.monotonic(), LinkFigures()).encode()]  # replaced whole: no lock
        stats_q = s.declare_queryable(stats_key, lambda q: q.reply(stats_key, last_stats[0]))
        stats_pub = s.declare_publisher(stats_key)
        pubs = {keys.sensors_key(rid): s.declare_publisher(keys.sensors_key(rid),
                                                            congestion_control=zenoh.CongestionControl.BLOCK)
                for rid in cfg.ids}

        def frame_in(raw: bytes) -> None:
            with contextlib.suppress(queue.Full):
                inbox.queue.put_nowait(("", raw, RADIO))

        def state_in(up: bool, detail: str, info: ModuleInfo | None) -> None:
            events.put((up, detail, info))
            with contextlib.suppress(queue.Full):
                inbox.queue.put_nowait(("", b"", LINK))  # wakes the loop

        link = SerialLink(cfg.port, cfg.baud, frame_in, state_in, cfg.handshake, cfg.reconnect_period,
                          cfg.handshake_timeout)
        token = s.liveliness().declare_token(keys.alive_key(keys.ROLE_GATEWAY, 0))
        link.start()
        try:
            next_stats = time.monotonic()
            while not stop:
                now = time.monotonic()
                item = inbox.get(max(0.0, min(node.next_wake(now), next_stats - now)))
                now = time.monotonic()
                while not events.empty():
                    node.on_link(*events.get())
                if item is not None:
                    key, data, kind = item
                    if kind == RADIO:
                        for k, payload in node.on_serial(data, now):
                            pubs[k].put(payload)
                    elif kind == WheelCommand.KIND:
                        node.on_command(key, data, now)
                for w in node.due(now):
                    node.written(w, link.write(w.data), now)
                if now >= next_stats:
                    node.age(now)
                    last_stats[0] = node.stats(now, _figures(link)).encode()
                    stats_pub.put(last_stats[0])
                    next_stats = now + cfg.stats_period
        finally:
            link.stop()
            token.undeclare()
            stats_q.undeclare()
    return 0


def main(cfg: GatewayConfig) -> int:
    return run(cfg, Stop().install())
