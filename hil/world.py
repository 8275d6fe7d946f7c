"""The world with hardware in the loop: the arena's physics, the firmware in simavr, the radio.

The world still plays the camera (it publishes `swarm/frame`), but it no longer
moves the robots by their commands nor reports their sensors: each body is its
firmware (hil/bodies.py), commands reach it only through the real `swarm
gateway` process, the simulated coordinator on a pty (hil/xbee.py) and the
radio model (hil/radio.py), and its status frames go back the same way for the
gateway to publish on `swarm/sensors/<i>`.

Lockstep, step k: publish frame k; wait for every live agent's command k and
for the gateway to have written it; put the newest frame per address on the
air at t_k; run the firmware for H; write the status frames that have arrived
to the gateway and wait until it has published them (docs/hil.md has the
why of each). Simulated time never depends on the wall clock.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import queue
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import zenoh

from agents import keys
from agents.bus import Drops, Inbox, Stop, fetch, session_for
from agents.config import ZenohConfig
from agents.const import READY_TIMEOUT, STATS_PERIOD
from agents.messages import Frame, RunEnd, SensorReport, Stats, WheelCommand
from gateway import payload as pl
from hil import record
from hil import robotsim as rs
from hil.bodies import FirmwareBodies
from hil.config import HilConfig
from hil.radio import Radio
from hil.xbee import BROADCAST, SimXBee, Transmission, address, from_robot, to_robot
from world.plot import write_run
from world.scenario import Scenario
from world.sim import make_arena

if TYPE_CHECKING:
    from hil.camera import Camera

log = logging.getLogger(__name__)
PORT_NAME = "ttyXBEE"  # the coordinator's pty, as a symlink in the run directory
ROBOTS_NAME = "robots.toml"  # the gateway's robots file for the run


def port_path(out: Path) -> Path:
    return out / PORT_NAME


@dataclass(frozen=True)
class HilWorldConfig:
    scenario: Scenario
    zenoh: ZenohConfig
    out: Path
    hil: HilConfig
    build: Path  # where the firmware and harness are built
    ready_timeout: float = READY_TIMEOUT  # s wall
    progress: bool = True
    camera: bool = False  # the real tracker reads rendered images (hil/camera.py) and publishes the frames


class HilWorld:
    def __init__(self, cfg: HilWorldConfig) -> None:
        self.cfg = cfg
        sc = cfg.scenario
        self.arena = make_arena(sc)
        self.n = sc.robots
        self.drops = Drops()
        self.radio = Radio(cfg.hil.radio, sc.seed)
        self.junk = random.Random(sc.seed ^ 0x6A7B)
        self.by_address = {address(i): i for i in range(self.n)}
        self.tx: queue.SimpleQueue[tuple[float, Transmission]] = queue.SimpleQueue()  # (wall s, frame)
        self.held: list[tuple[float, Transmission]] = []  # taken off the queue, not yet on the air
        # Latencies, s: wall time from our frame through the agents and the gateway process to the
        # serial line, and from the serial line to the gateway's report on the bus; simulated time
        # on the air.
        self.frame_at = 0.0
        self._done: tuple[int, set[int]] = (-1, set())  # step, robots whose command is on the line
        self.written_at: list[list[float]] = [[] for _ in range(cfg.scenario.robots)]
        self.lat: dict[str, list[float]] = {"frame_to_serial": [], "air_down": [], "air_up": [], "serial_to_bus": []}
        self.alive: set[int] = set()
        self.gateway_alive = False
        self.latest: dict[int, WheelCommand] = {}
        self.reports = [0] * self.n  # SensorReports the gateway published, per robot
        self.expected = [0] * self.n  # status frames written to the gateway, per robot
        self.uplink: list[tuple[float, int, bytes]] = []  # (arrival s, robot, rf) not yet at the coordinator
        self.status: list[pl.Status | None] = [None] * self.n
        self.count = {"missed_commands": 0, "frames_missing": 0, "superseded": 0, "reports_missing": 0,
                      "garbage_bytes": 0, "garbage_frames": 0}
        self.garbage_due = sorted(cfg.hil.garbage, key=lambda g: g.at)
        self.camera: Camera | None = None
        if cfg.camera:
            from hil.camera import Camera  # OpenCV only for --camera: it costs the world's start-up

            self.camera = Camera(cfg.out, sc)
        self.tracked: Frame | None = None  # the tracker's newest frame
        self.tracker_alive = False

    # --- the bus --------------------------------------------------------------------
    def _drain(self, inbox: Inbox, timeout: float) -> None:
        item = inbox.get(timeout)
        if item is None:
            return
        key, payload, kind = item
        if kind == "alive":
            role, ident = keys.alive_role_id(key)
            up = payload == b"1"
            if role == keys.ROLE_GATEWAY:
                self.gateway_alive = up
            elif role == keys.ROLE_TRACKER:
                self.tracker_alive = up
            elif ident.isdigit():
                (self.alive.add if up else self.alive.discard)(int(ident))
        elif kind == WheelCommand.KIND:
            cmd = self.drops.decode(key, payload, WheelCommand.decode, self.cfg.scenario.limits)
            if cmd is not None and keys.cmd_key(cmd.robot) == key:
                self.latest[cmd.robot] = cmd
        elif kind == Frame.KIND:
            frame = self.drops.decode(key, payload, Frame.decode, self.cfg.scenario.limits)
            if frame is not None:
                self.tracked = frame
        elif kind == SensorReport.KIND:
            rep = self.drops.decode(key, payload, SensorReport.decode, self.cfg.scenario.limits)
            if rep is not None:
                self.reports[rep.robot] += 1
                if self.written_at[rep.robot]:
                    self.lat["serial_to_bus"].append(time.monotonic() - self.written_at[rep.robot].pop(0))

    def _wait(self, inbox: Inbox, cond: Any, timeout: float, stop: Stop) -> bool:
        deadline = time.monotonic() + timeout
        while not cond():
            left = deadline - time.monotonic()
            if left <= 0 or stop:
                return False
            self._drain(inbox, min(left, 0.005))
        return True

    # --- commands: gateway -> air -> firmware ------------------------------------------
    def _carries(self, tx: Transmission, robot: int, cmd: WheelCommand) -> bool:
        try:
            msg = pl.decode(tx.rf_data)
        except ValueError:
            return False
        want = (pl.speed_to_mm_s(cmd.left), pl.speed_to_mm_s(cmd.right))
        if isinstance(msg, pl.Command):
            return tx.dest == address(robot) and msg.seq == cmd.seq & 0xFFFF and (msg.left, msg.right) == want
        if isinstance(msg, pl.PackedCommand):
            return msg.slot(robot) == want
        return False

    def _forwarded(self, k: int) -> bool:
        """Has the gateway put every live agent's command k on the line? Takes frames off the
        queue only up to the one that completes the step: later ones belong to the next."""
        if self._done[0] != k:
            self._done = (k, set())
        pending = {i for i in self.alive if (c := self.latest.get(i)) is not None and c.seq == k} - self._done[1]
        while True:
            for at, tx in self.held:
                done = {i for i in pending if self._carries(tx, i, self.latest[i])}
                self.lat["frame_to_serial"] += [at - self.frame_at for _ in done]
                self._done[1].update(done)
                pending -= done
            if not pending:
                return True
            try:
                self.held.append(self.tx.get_nowait())
            except queue.Empty:
                return False

    def _on_air(self, xbee: SimXBee, bodies: FirmwareBodies, t: float) -> None:
        newest: dict[tuple[str, int], Transmission] = {}
        for _, tx in self.held:
            first = tx.rf_data[pl.PACKED_FIRST_OFFSET] if tx.dest == BROADCAST and len(tx.rf_data) > 3 else -1
            k = (tx.dest, first)
            if k in newest:
                self.count["superseded"] += 1
                old = newest[k]
                if old.frame_id:
                    xbee.transmit_status(old.kind, old.frame_id, True)  # merged into the newer one
            newest[k] = tx
        self.held = []
        for tx in newest.values():
            if tx.dest == BROADCAST:
                arrivals = self.radio.broadcast(t, len(tx.rf_data), [self.cfg.hil.link_up(i, t) for i in range(self.n)])
                for i, at in enumerate(arrivals):
                    if at is not None:
                        bodies.deliver(i, at, to_robot(tx.rf_data))
                        self.lat["air_down"].append(at - t)
                continue
            robot = self.by_address.get(tx.dest)
            at = None if robot is None else self.radio.unicast(t, len(tx.rf_data), self.cfg.hil.link_up(robot, t))
            if robot is not None and at is not None:
                bodies.deliver(robot, at, to_robot(tx.rf_data))
                self.lat["air_down"].append(at - t)
            if tx.frame_id:
                xbee.transmit_status(tx.kind, tx.frame_id, at is not None)

    # --- reports: firmware -> air -> gateway -------------------------------------------
    def _uplink(self, xbee: SimXBee, bodies: FirmwareBodies, t: float) -> None:
        for sent, robot, frame in bodies.take_outbox():
            if frame[3] != pl.FRAME_TX_REQUEST:
                continue
            rf = from_robot(frame)
            at = self.radio.unicast(sent, len(rf), self.cfg.hil.link_up(robot, sent))
            if at is not None:
                at += self.radio.serial_time(len(frame) + 3)  # + the RX frame's extra bytes to the host
                self.uplink.append((at, robot, rf))
                self.lat["air_up"].append(at - sent)
        self.uplink.sort()
        while self.uplink and self.uplink[0][0] <= t + 1e-9:
            _, robot, rf = self.uplink.pop(0)
            with contextlib.suppress(ValueError):  # the gateway counts what it cannot use
                self.status[robot] = pl.Status.decode(rf)
            xbee.robot_says(address(robot), rf)
            if self.gateway_alive:
                self.written_at[robot].append(time.monotonic())
                self.expected[robot] += 1

    def _faults(self, xbee: SimXBee, bodies: FirmwareBodies, t: float) -> None:
        while self.garbage_due and self.garbage_due[0].at <= t + 1e-9:
            g = self.garbage_due.pop(0)
            xbee.to_gateway(self.junk.randbytes(g.serial_bytes))
            self.count["garbage_bytes"] += g.serial_bytes
            for _ in range(g.robot_frames):
                # Never a command type: a random 7-byte 0x01 payload would be a valid command.
                kind = self.junk.choice([b for b in range(256) if b not in (pl.PAYLOAD_CMD, pl.PAYLOAD_CMD_PACKED)])
                rf = bytes([kind]) + self.junk.randbytes(self.junk.randrange(0, 20))
                for i in range(self.n):
                    bodies.deliver(i, t, to_robot(rf))
                self.count["garbage_frames"] += 1

    # --- the loop ------------------------------------------------------------------------
    def run(self, stop: Stop) -> dict[str, Any]:
        cfg, arena = self.cfg, self.arena
        harness = rs.build_harness(cfg.build)
        elves = [rs.build_robot(cfg.build, i) for i in range(self.n)]
        hang = [rs.symbol(e, rs.HANG_SYMBOL) for e in elves]
        sims: list[rs.RobotSim] = []
        xbee = SimXBee(port_path(cfg.out), on_transmit=lambda tx: self.tx.put((time.monotonic(), tx)))
        try:
            sims += [rs.RobotSim(harness, e) for e in elves]
            bodies = FirmwareBodies(sims, hang, cfg.hil.slice)
            for stall in cfg.hil.stalls:
                bodies.stall(stall.robot, stall.at)
            arena.bodies = bodies
            with session_for(cfg.zenoh) as s:
                return self._loop(s, xbee, bodies, stop)
        finally:
            for sim in sims:
                sim.close()
            xbee.close()

    def _loop(self, s: zenoh.Session, xbee: SimXBee, bodies: FirmwareBodies, stop: Stop) -> dict[str, Any]:
        cfg, sc, arena = self.cfg, self.cfg.scenario, self.arena
        inbox = Inbox()
        inbox.subscribe(s, keys.CMD_ALL, WheelCommand.KIND)
        inbox.subscribe(s, keys.SENSORS_ALL, SensorReport.KIND)
        inbox.liveliness(s, keys.ALIVE_AGENTS, "alive")
        inbox.liveliness(s, keys.alive_key(keys.ROLE_GATEWAY, 0), "alive")
        if self.camera is not None:
            inbox.subscribe(s, keys.FRAME, Frame.KIND)
            inbox.liveliness(s, keys.alive_key(keys.ROLE_TRACKER, 0), "alive")
        token = s.liveliness().declare_token(keys.alive_key(keys.ROLE_WORLD, 0))
        # With the camera, the tracker publishes the frames; we publish its images.
        frame_pub = s.declare_publisher(keys.FRAME if self.camera is None else keys.CAMERA,
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        try:
            self._wait(inbox, lambda: len(self.alive) == self.n and self.gateway_alive and (
                self.camera is None or self.tracker_alive), cfg.ready_timeout, stop)
            deadline = time.monotonic() + cfg.ready_timeout
            while not stop and time.monotonic() < deadline and not self._link_up(s):
                self._drain(inbox, 0.1)
            wall0 = time.monotonic()
            last_progress = 0.0
            while not stop and arena.t < sc.time_limit - 1e-9 and not all(t is not None for t in arena.reach_time):
                self._step(s, inbox, frame_pub, xbee, bodies, stop)
                if cfg.progress and time.monotonic() - last_progress > 1.0:
                    last_progress = time.monotonic()
                    reached = sum(t is not None for t in arena.reach_time)
                    sys.stderr.write(f"t={arena.t:7.2f} s  reached {reached}/{self.n}  (hil)\r")
            wall = time.monotonic() - wall0
            stats = self._gather(s)
            # The end of the run, once everybody's stats are in, as the world core announces it:
            # agents and the lockstep tracker exit on it. Not when stopped by a signal (nor there).
            if not stop:
                reason = "all reached" if all(t is not None for t in arena.reach_time) else "time limit"
                s.put(keys.END, RunEnd(reason, arena.t).encode())
        finally:
            frame_pub.undeclare()
            token.undeclare()
        summary = self.summary(wall, stats, bodies)
        write_run(cfg.out, arena, summary)
        return summary

    def _step(self, session: zenoh.Session, inbox: Inbox, frame_pub: zenoh.Publisher, xbee: SimXBee,
              bodies: FirmwareBodies, stop: Stop) -> None:
        arena, wait = self.arena, self.cfg.scenario.lockstep_timeout
        k = arena.k
        self.frame_at = time.monotonic()
        if self.camera is None:
            frame_pub.put(Frame(k, arena.t, arena.poses(), arena.target_messages()).encode())
        else:
            frame_pub.put(self.camera.image(k, arena.t, arena.poses()).encode())
            got = self._wait(inbox, lambda: self.tracked is not None and self.tracked.seq >= k, wait, stop)
            self.camera.score(k, self.tracked if got and self.tracked is not None and self.tracked.seq == k else None)
            self.frame_at = time.monotonic()  # the frame is out now: the latency figures start here
        if not self._wait(inbox, functools.partial(self._answered, k), wait, stop):
            self.count["missed_commands"] += 1
        if self.gateway_alive and not self._wait(inbox, functools.partial(self._forwarded, k), wait, stop):
            self.count["frames_missing"] += 1
        self._faults(xbee, bodies, arena.t)
        self._on_air(xbee, bodies, arena.t)
        arena.step({})
        reported = list(self.reports)
        self._uplink(xbee, bodies, arena.t)
        if self.gateway_alive and not self._wait(inbox, functools.partial(self._reported, list(self.expected)),
                                                 wait, stop):
            self.count["reports_missing"] += 1
        if any(self.reports[i] > seen for i, seen in enumerate(reported)):
            self._barrier(session)

    def _barrier(self, session: zenoh.Session) -> None:
        """A round trip to every agent after new reports, before the next frame. The router may
        forward a report to us before it has queued it for its agent; our next frame could then
        overtake it. An agent answers our get on the link the report travels, so by its answer
        the report is in its inbox (agents read sensors and frames in arrival order)."""
        fetch(session, keys.stats_key(keys.ROLE_AGENT, "*"), self.cfg.scenario.lockstep_timeout)

    def _answered(self, k: int) -> bool:
        return all((c := self.latest.get(i)) is not None and c.seq == k for i in self.alive)

    def _reported(self, want: list[int]) -> bool:
        return all(r >= w for r, w in zip(self.reports, want, strict=True))

    def _link_up(self, s: zenoh.Session) -> bool:
        for key, payload in fetch(s, keys.stats_key(keys.ROLE_GATEWAY, 0), 0.5):
            st = self.drops.decode(key, payload, Stats.decode, None)
            if st is not None and st.figures.get("link_up") == 1.0:
                return True
        return False

    def _gather(self, s: zenoh.Session) -> dict[str, Stats]:
        """Everybody's stats; the gateway's once they cover the whole run (it refreshes them every
        STATS_PERIOD of wall time, and a run can be shorter)."""
        deadline = time.monotonic() + 3 * STATS_PERIOD
        while True:
            out: dict[str, Stats] = {}
            for key, payload in fetch(s, keys.STATS_ALL, 1.0):
                msg = self.drops.decode(key, payload, Stats.decode, None)
                if msg is not None:
                    out[msg.process] = msg
            gw = out.get(f"{keys.ROLE_GATEWAY}/0")
            if not self.gateway_alive or time.monotonic() > deadline or (
                    gw is not None and gw.figures.get("reports", 0) >= sum(self.expected)):
                return out
            time.sleep(0.2)

    # --- the record ------------------------------------------------------------------------
    def summary(self, wall: float, stats: dict[str, Stats], bodies: FirmwareBodies) -> dict[str, Any]:
        dropped = {name: st.dropped for name, st in sorted(stats.items())}
        dropped[f"{keys.ROLE_WORLD}/0"] = dict(self.drops.counts)
        gw = stats.get(f"{keys.ROLE_GATEWAY}/0")
        figures = record.hil(self.cfg.hil, bodies, self.status, self.radio.counts.figures(self.arena.t), self.count,
                             self.lat, {} if gw is None else dict(gw.figures))
        out = self.arena.record(wall, dropped) | {"mode": "hil", "hil": figures}
        if self.camera is not None:
            tr = stats.get(f"{keys.ROLE_TRACKER}/0")
            out["tracker"] = self.camera.figures({} if tr is None else dict(tr.figures))
        return out


def main(cfg: HilWorldConfig) -> int:
    summary = HilWorld(cfg).run(Stop().install())
    return 0 if summary["steps"] > 0 else 1


