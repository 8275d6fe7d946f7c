"""One contract for robot bodies: the simulated body (world/sim.py, with the world's real-time
rule: a command older than COMMAND_TIMEOUT means stop) and the firmware body (the gateway's
Relay -> radio model -> the real firmware in simavr). Same command sequence, same answers:
moves while commanded, runs Table 1 only with a fresh command, keeps going through a silence
shorter than COMMAND_TIMEOUT, and stops within 2 x COMMAND_TIMEOUT (plus a tick and the radio)
of its agent's last command: the simulated body after 200 ms, the radio path after up to 400 ms
(the gateway repeats a command while it is <= 200 ms old and the firmware holds the last one for
its own 200 ms; docs/hil.md). SIMULATED time throughout."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

import numpy as np
import pytest

from agents import const
from agents.messages import WheelCommand
from gateway import relay
from hil import robotsim as rs
from hil.bodies import FirmwareBodies
from hil.radio import Radio, RadioConfig
from hil.xbee import to_robot
from world.scenario import load_scenario
from world.sim import make_arena

H = const.SAMPLE_TIME
ONE = """name = "contract"
seed = 1
time_limit = 10.0
[robots]
count = 1
home = [90.0, 70.0, 110.0, 80.0]
[[targets]]
x = 190.0
y = 140.0
radius = 1.0
"""


class Body(Protocol):
    def tick(self, t: float, command: WheelCommand | None, bits: int) -> tuple[float, float]: ...


class SimulatedBody:
    """Arena.step as the world node drives it in real time: the latest command while fresh."""

    def __init__(self, tmp: Path) -> None:
        (tmp / "one.toml").write_text(ONE)
        self.arena = make_arena(load_scenario(tmp / "one.toml"))
        self.arena.state[0] = (100.0, 75.0, 0.0)
        self.latest: tuple[WheelCommand, float] | None = None

    def tick(self, t: float, command: WheelCommand | None, bits: int) -> tuple[float, float]:
        if command is not None:
            self.latest = (command, t)
        self.arena.sensors[:] = bits  # the world's geometry would give these
        fresh = self.latest is not None and t - self.latest[1] <= const.COMMAND_TIMEOUT + 1e-9
        cmds = {0: (self.latest[0].left, self.latest[0].right)} if fresh and self.latest else {}
        self.arena.step(cmds)
        return float(self.arena.state[0, 0]), float(self.arena.state[0, 1])


class FirmwareBody:
    """The gateway's relay (its clock = simulated time here), the radio, the firmware."""

    def __init__(self, build: Path) -> None:
        elf = rs.build_robot(build, 0)
        self.bodies = FirmwareBodies([rs.RobotSim(rs.build_harness(build), elf)], [0])
        self.relay = relay.Relay((0,), relay.UNICAST)
        self.radio = Radio(RadioConfig(), 1)
        self.state = np.array([[100.0, 75.0, 0.0]])

    def tick(self, t: float, command: WheelCommand | None, bits: int) -> tuple[float, float]:
        if command is not None:
            self.relay.offer(command, t)
        now = t
        while now < t + H - 1e-9:  # the gateway wakes when the relay asks, within this tick
            for s in self.relay.due(now):
                at = self.radio.unicast(now, len(s.data))
                assert at is not None
                self.bodies.deliver(0, at, to_robot(s.data))
            now += max(self.relay.next_due(now), 1e-3)
        self.state, _ = self.bodies.drive(self.state, np.array([bits]), H)
        return float(self.state[0, 0]), float(self.state[0, 1])

    def close(self) -> None:
        self.bodies.close()


@pytest.fixture(params=["simulated", "firmware"])
def body(request: pytest.FixtureRequest, tmp_path: Path, hil_build: Path) -> Iterator[Body]:
    if request.param == "simulated":
        yield SimulatedBody(tmp_path)
        return
    b = FirmwareBody(hil_build)
    try:
        yield b
    finally:
        b.close()


def test_body_contract(body: Body):
    xs: list[float] = []
    seq = 0
    boot = 3  # the firmware boots in the first ms; give both a few ticks of nothing
    for k in range(boot + 50):
        t = round(k * H, 9)
        commanded = boot <= k < boot + 30 or k >= boot + 45
        bits = const.SENSOR_FRONT if boot + 25 <= k < boot + 45 else 0
        cmd = None
        if commanded:
            seq += 1
            cmd = WheelCommand(0, seq, 5.0, 5.0)
        xs.append(body.tick(t, cmd, bits)[0])
    v = np.diff(xs) / H  # cm/s along x (heading 0)
    assert np.all(np.abs(v[: boot - 1]) < 1e-9)  # nothing since boot: still
    assert np.mean(v[boot + 2 : boot + 24]) == pytest.approx(5.0, abs=0.1)  # commanded forward
    # Front sensor with fresh commands: Table 1 slow backward.
    assert np.mean(v[boot + 27 : boot + 29]) == pytest.approx(-const.REFLEX_SLOW_SPEED, abs=0.15)
    # Silent from tick boot+30 (last command at boot+29): moving on, then stopped although the
    # sensor still fires (the reflex does not move a robot whose host is silent).
    last = (boot + 29) * H
    moving = [k for k in range(boot + 30, boot + 44) if abs(v[k]) > 0.05]
    stop = (max(moving) + 1) * H if moving else last
    assert const.COMMAND_TIMEOUT - H <= stop - last <= 2 * const.COMMAND_TIMEOUT + H + 0.015, stop - last
    assert np.all(np.abs(v[boot + 41 : boot + 44]) < 1e-9)
    # Commanded again: drives on.
    assert np.mean(v[boot + 47 : boot + 49]) == pytest.approx(5.0, abs=0.3)
    assert not math.isnan(xs[-1])
