"""Robot bodies driven by their firmware: one `robotsim` per robot, in lock-step with the world.

The arena's seam (world.sim.Bodies): each step the world's sensor geometry is
put on the firmware's sensor pins (a change fires its PCINT1 reflex
interrupt), the frames the radio delivered are fed to its UART at their
arrival times, and the body moves with the wheel speeds its PWM duty and
direction pins give (firmware README calibration: duty 255 = V_MAX), read
every `slice` of simulated time. Whatever the robot sends on its UART comes
back as unescaped frames stamped with the simulated time they were complete.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from agents import laws
from hil import robotsim as rs
from hil.xbee import Cutter

SLICE: Final = 0.004  # s of simulated time between reads of the motor pins
# s: a pin change's PCINT1 reflex has run by then. On the chip that takes microseconds; simavr
# fast-forwards a sleeping core to its next timer event (the firmware's 1 ms tick) and only then
# sees the pin, so in simulation the reflex starts up to 1 ms after the edge.
PIN_SETTLE: Final = 0.00105
REFLEX_MATCH: Final = 0.3  # cm/s, wheels this close to Table 1's action count as the reflex driving


@dataclass
class BodyLog:
    """What one firmware body did, for the summary and the fault checks."""

    pin_changes: int = 0  # each a PCINT1 interrupt in the firmware
    frames_in: int = 0  # frames fed to its UART
    stills: list[tuple[float, bool]] = field(default_factory=list)  # (t, motors still) at each change
    stalls: list[float] = field(default_factory=list)  # s, when its main loop was hung


class FirmwareBodies:
    def __init__(self, sims: list[rs.RobotSim], hang_at: list[int], slice_s: float = SLICE) -> None:
        self.sims, self.hang_at, self.slice = sims, hang_at, slice_s
        self.n = len(sims)
        self.t = 0.0  # s, simulated; equals each robotsim's clock at step boundaries
        self.inbox: list[list[tuple[float, bytes]]] = [[] for _ in sims]  # (arrival s, escaped frame)
        self.outbox: list[tuple[float, int, bytes]] = []  # (s, robot, unescaped frame) since last take
        self.stall_due: list[list[float]] = [[] for _ in sims]
        self.log = [BodyLog() for _ in sims]
        self.motors: list[rs.Motors | None] = [None] * self.n
        self._pins: list[int | None] = [None] * self.n
        self._cutters = [Cutter() for _ in sims]

    def deliver(self, robot: int, at: float, frame: bytes) -> None:
        self.inbox[robot].append((at, frame))
        self.inbox[robot].sort(key=lambda x: x[0])

    def stall(self, robot: int, at: float) -> None:
        """Hang the robot's main loop at `at` (its interrupts still run): the watchdog's case."""
        self.stall_due[robot].append(at)

    def take_outbox(self) -> list[tuple[float, int, bytes]]:
        out, self.outbox = sorted(self.outbox), []
        return out

    def _script(self, i: int, bits: int, t0: float, t1: float) -> tuple[list[str], list[float]]:
        """robotsim commands for robot i over [t0, t1), and each segment's length."""
        lines: list[str] = []
        cuts = {t0 + j * self.slice for j in range(1, round((t1 - t0) / self.slice))}
        if bits != self._pins[i]:
            lines += rs.sensor_lines(bits)
            if self._pins[i] is not None:
                self.log[i].pin_changes += 1
            self._pins[i] = bits
            cuts.add(t0 + PIN_SETTLE)  # read the motors again once the reflex interrupt has run
        cuts |= {at for at, _ in self.inbox[i] if t0 < at < t1}
        cuts |= {at for at in self.stall_due[i] if t0 < at < t1}
        edges = [t0, *sorted(c for c in cuts if c < t1 - 1e-9), t1]
        spans: list[float] = []
        for a, b in itertools.pairwise(edges):
            while self.inbox[i] and self.inbox[i][0][0] <= a + 1e-12:
                lines.append(rs.uart_line(self.inbox[i].pop(0)[1]))
                self.log[i].frames_in += 1
            for at in [s for s in self.stall_due[i] if s <= a + 1e-12]:
                self.stall_due[i].remove(at)
                self.log[i].stalls.append(a)
                lines.append(f"jump {self.hang_at[i]}")
            lines += ["motors", f"run {(b - a) * 1e6:.3f}"]
            spans.append(b - a)
        return lines, spans

    def drive(self, state: np.ndarray, sensors: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        t0, t1 = self.t, round(self.t + dt, 9)
        scripts = [self._script(i, int(sensors[i]), t0, t1) for i in range(self.n)]
        for sim, (lines, _) in zip(self.sims, scripts, strict=True):
            sim.send(lines)  # every robot's simavr runs while we read the first one's replies
        reflexed = np.zeros(self.n, dtype=int)
        for i, (sim, (lines, spans)) in enumerate(zip(self.sims, scripts, strict=True)):
            replies = iter(zip(lines, sim.replies(lines), strict=True))
            seg = 0
            t = t0
            for line, words in replies:
                if line == "motors":
                    m = rs.parse_motors(words)
                    self._note(i, t, m)
                    left, right = m.speeds()
                    x, y, th = state[i]
                    state[i] = laws.drive(x, y, th, left, right, spans[seg])
                elif line.startswith("run "):
                    t = round(t + spans[seg], 9)
                    seg += 1
                    if words[1] != "-":
                        for frame in self._cutters[i].feed(bytes.fromhex(words[1])):
                            self.outbox.append((t, i, frame))
            reflex = laws.reflex(int(sensors[i]))
            last = self.motors[i]
            if reflex is not None and last is not None:
                got = last.speeds()
                reflexed[i] = int(abs(got[0] - reflex[0]) < REFLEX_MATCH and abs(got[1] - reflex[1]) < REFLEX_MATCH)
        self.t = t1
        return state, reflexed

    def _note(self, i: int, t: float, m: rs.Motors) -> None:
        prev = self.motors[i]
        if prev is None or prev.still != m.still:
            self.log[i].stills.append((round(t, 9), m.still))
        self.motors[i] = m

    def resets(self) -> list[int]:
        return [sim.resets() for sim in self.sims]

    def close(self) -> None:
        for sim in self.sims:
            sim.close()
