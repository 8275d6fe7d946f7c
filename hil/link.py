"""The radio path between the gateway's serial line and the firmware bodies, as the arena's bodies.

`RadioBodies` is what world.sim.Bodies asks for: each step it injects the faults
due, puts the newest command the gateway wrote for each robot on the air (radio model,
hil/radio.py), runs every firmware for H (hil/bodies.py), and writes the status
frames that reached the coordinator by the step's end to the gateway. The
coordinator (hil/xbee.py) hands the gateway's transmit requests over from its
thread into a queue; the world node asks `forwarded` whether a lockstep step's
commands are all on the line before it steps. Wall-clock stamps are the runner's
clock (time.monotonic), for the latency figures only: simulated time never
depends on them.
"""

from __future__ import annotations

import contextlib
import queue
import random
import time
from typing import Any

import numpy as np

from agents.messages import WheelCommand
from gateway import payload as pl
from hil import record
from hil.bodies import FirmwareBodies
from hil.config import HilConfig
from hil.radio import Radio
from hil.xbee import BROADCAST, SimXBee, Transmission, address, from_robot, to_robot


class RadioBodies:
    def __init__(self, cfg: HilConfig, seed: int, bodies: FirmwareBodies, xbee: SimXBee) -> None:
        self.cfg, self.bodies, self.xbee = cfg, bodies, xbee
        self.n = bodies.n
        self.radio = Radio(cfg.radio, seed)
        self.junk = random.Random(seed ^ 0x6A7B)
        self.by_address = {address(i): i for i in range(self.n)}
        self.tx: queue.SimpleQueue[tuple[float, Transmission]] = queue.SimpleQueue()  # (wall s, frame)
        self.held: list[tuple[float, Transmission]] = []  # taken off the queue, not yet on the air
        self.done: tuple[int, set[int]] = (-1, set())  # step, robots whose command is on the line
        self.written_at: list[list[float]] = [[] for _ in range(self.n)]  # wall s, reports to the gateway
        # Latencies, s: wall time from the frame through the agents and the gateway process to the
        # serial line, and from the serial line to the gateway's report on the bus; simulated time
        # on the air.
        self.lat: dict[str, list[float]] = {"frame_to_serial": [], "air_down": [], "air_up": [], "serial_to_bus": []}
        self.frame_at = 0.0  # wall s, when the agents got this step's frame
        self.expected = [0] * self.n  # status frames written to the gateway, per robot
        self.uplink: list[tuple[float, int, bytes]] = []  # (arrival s, robot, rf) not yet at the coordinator
        self.status: list[pl.Status | None] = [None] * self.n
        self.count = {"superseded": 0, "garbage_bytes": 0, "garbage_frames": 0}
        self.garbage_due = sorted(cfg.garbage, key=lambda g: g.at)
        self.air_times: list[float] = []  # s simulated, each step that put a gateway frame on the air
        self.gateway_up = False  # the world node keeps it: reports are expected only from a live gateway
        xbee.on_transmit = lambda tx: self.tx.put((time.monotonic(), tx))

    # --- world.sim.Bodies ---------------------------------------------------------------
    def drive(self, state: np.ndarray, sensors: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        t = self.bodies.t
        self._faults(t)
        self._on_air(t)
        state, reflexed = self.bodies.drive(state, sensors, dt)
        self._up(self.bodies.t)
        return state, reflexed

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
            # The seq too: a repeat of the last step's broadcast with the same speeds is not this step's.
            return msg.seq == cmd.seq & 0xFFFF and msg.slot(robot) == want
        return False

    def forwarded(self, k: int, cmds: dict[int, WheelCommand]) -> bool:
        """Has the gateway put each of these commands for step k on the line? Takes frames off
        the queue only up to the one that completes the step: later ones belong to the next."""
        if self.done[0] != k:
            self.done = (k, set())
        pending = set(cmds) - self.done[1]
        while True:
            for at, tx in self.held:
                got = {i for i in pending if self._carries(tx, i, cmds[i])}
                self.lat["frame_to_serial"] += [at - self.frame_at for _ in got]
                self.done[1].update(got)
                pending -= got
            if not pending:
                return True
            try:
                self.held.append(self.tx.get_nowait())
            except queue.Empty:
                return False

    def drain(self) -> None:
        """Real time: everything the gateway wrote since the last step goes on the air now."""
        with contextlib.suppress(queue.Empty):
            while True:
                self.held.append(self.tx.get_nowait())

    def _carried(self, tx: Transmission) -> frozenset[object]:
        """Whom a frame commands: its robot, a packed broadcast's slots, else the frame's own address."""
        data = tx.rf_data
        if tx.dest == BROADCAST and len(data) >= pl.PACKED_HEADER_LEN and data[0] == pl.PAYLOAD_CMD_PACKED:
            first = data[pl.PACKED_FIRST_OFFSET]
            return frozenset(range(first, first + data[pl.PACKED_COUNT_OFFSET]))
        robot = self.by_address.get(tx.dest)
        return frozenset([tx.dest if robot is None else robot])

    def _on_air(self, t: float) -> None:
        # Only the newest command reaches each robot: a frame every robot of which a later one
        # commands is merged into it. Per robot, not per frame: a broadcast the gateway made of
        # the one fresh command it held (its others had aged out while a loaded step ran)
        # is the whole step's broadcast's, whatever wall time it went at.
        covered: set[object] = set()
        newest: list[Transmission] = []
        for _, tx in reversed(self.held):
            carried = self._carried(tx)
            if carried <= covered:
                self.count["superseded"] += 1
                if tx.frame_id:
                    self.xbee.transmit_status(tx.kind, tx.frame_id, True)  # merged into the newer one
                continue
            covered |= carried
            newest.append(tx)
        newest.reverse()
        self.held = []
        if newest:
            self.air_times.append(t)
        for tx in newest:
            if tx.dest == BROADCAST:
                arrivals = self.radio.broadcast(t, len(tx.rf_data), [self.cfg.link_up(i, t) for i in range(self.n)])
                for i, at in enumerate(arrivals):
                    if at is not None:
                        self.bodies.deliver(i, at, to_robot(tx.rf_data))
                        self.lat["air_down"].append(at - t)
                continue
            robot = self.by_address.get(tx.dest)
            at = None if robot is None else self.radio.unicast(t, len(tx.rf_data), self.cfg.link_up(robot, t))
            if robot is not None and at is not None:
                self.bodies.deliver(robot, at, to_robot(tx.rf_data))
                self.lat["air_down"].append(at - t)
            if tx.frame_id:
                self.xbee.transmit_status(tx.kind, tx.frame_id, at is not None)

    # --- reports: firmware -> air -> gateway -------------------------------------------
    def _up(self, t: float) -> None:
        for sent, robot, frame in self.bodies.take_outbox():
            if frame[3] != pl.FRAME_TX_REQUEST:
                continue
            rf = from_robot(frame)
            at = self.radio.unicast(sent, len(rf), self.cfg.link_up(robot, sent))
            if at is not None:
                at += self.radio.serial_time(len(frame) + 3)  # + the RX frame's extra bytes to the host
                self.uplink.append((at, robot, rf))
                self.lat["air_up"].append(at - sent)
        self.uplink.sort()
        while self.uplink and self.uplink[0][0] <= t + 1e-9:
            _, robot, rf = self.uplink.pop(0)
            with contextlib.suppress(ValueError):  # the gateway counts what it cannot use
                self.status[robot] = pl.Status.decode(rf)
            self.xbee.robot_says(address(robot), rf)
            if self.gateway_up:
                self.written_at[robot].append(time.monotonic())
                self.expected[robot] += 1

    def reported(self, robot: int, now: float) -> None:
        """The gateway published one of this robot's reports (wall `now`)."""
        if self.written_at[robot]:
            self.lat["serial_to_bus"].append(now - self.written_at[robot].pop(0))

    def _faults(self, t: float) -> None:
        while self.garbage_due and self.garbage_due[0].at <= t + 1e-9:
            g = self.garbage_due.pop(0)
            self.xbee.to_gateway(self.junk.randbytes(g.serial_bytes))
            self.count["garbage_bytes"] += g.serial_bytes
            for _ in range(g.robot_frames):
                # Never a command type: a random 7-byte 0x01 payload would be a valid command.
                kind = self.junk.choice([b for b in range(256) if b not in (pl.PAYLOAD_CMD, pl.PAYLOAD_CMD_PACKED)])
                rf = bytes([kind]) + self.junk.randbytes(self.junk.randrange(0, 20))
                for i in range(self.n):
                    self.bodies.deliver(i, t, to_robot(rf))
                self.count["garbage_frames"] += 1

    def figures(self, counts: dict[str, Any], gateway: dict[str, float], t: float) -> dict[str, Any]:
        """The summary's `hil` block."""
        return record.hil(self.cfg, self.bodies, self.status, self.radio.counts.figures(t), counts | self.count,
                          self.lat, gateway)
