"""The parts of hardware in the loop, in one process: radio model, config, firmware bodies.
Times are SIMULATED seconds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from agents import const
from agents.config import ConfigError
from gateway import budget
from gateway import payload as pl
from hil import robotsim as rs
from hil.bodies import PIN_SETTLE, FirmwareBodies
from hil.config import HilConfig, load_hil_config
from hil.radio import Radio, RadioConfig
from hil.xbee import from_robot, to_robot


def test_radio_without_loss_costs_latency_and_air_time():
    r = Radio(RadioConfig(latency=0.002), seed=1)
    assert r.unicast(1.0, pl.CMD_LEN) == pytest.approx(1.002 + budget.air_time(pl.CMD_LEN, unicast=True))
    got = r.broadcast(2.0, 17, [True, False, True])
    assert got[1] is None
    assert got[0] == got[2] == pytest.approx(2.002 + budget.air_time(17, unicast=False))
    c = r.counts
    assert (c.frames, c.delivered, c.lost, c.dropped_out, c.retried) == (2, 3, 0, 1, 0)
    assert c.air_s == pytest.approx(budget.air_time(pl.CMD_LEN, True) + budget.air_time(17, False))


def test_radio_loss_is_seeded_and_retries_cost_air_time():
    def draws(seed: int) -> list[float | None]:
        r = Radio(RadioConfig(loss=0.5, retries=3), seed)
        return [r.unicast(0.0, 7) for _ in range(200)]

    a = draws(7)
    assert a == draws(7) and a != draws(8)
    r = Radio(RadioConfig(loss=0.5, retries=3), 7)
    for _ in range(200):
        r.unicast(0.0, 7)
    c = r.counts
    assert c.delivered + c.lost == 200
    assert 0 < c.lost < 40  # 0.5^4 = 6 % lost after 3 retries
    assert c.retried > 100
    assert c.air_s == pytest.approx((200 + c.retried) * budget.air_time(7, True))
    one = budget.air_time(7, True)
    lat = RadioConfig().latency
    assert {round((t - lat) / one) for t in a if t is not None} >= {1, 2, 3}  # later by whole attempts


def test_radio_config_is_checked():
    with pytest.raises(ValueError, match="loss"):
        RadioConfig(loss=1.0)


def test_hil_config_parses_and_names_culprits(tmp_path: Path):
    f = tmp_path / "hil.toml"
    f.write_text('[radio]\nmode = "packed"\nloss = 0.1\nlatency_ms = 3\n[[dropout]]\nrobot = 1\nat_s = 2\nfor_s = 1\n'
                 "[[stall]]\nrobot = 0\nat_s = 3\n[[garbage]]\nat_s = 1\nbytes = 10\nframes = 2\n")
    c = load_hil_config(f, robots=2)
    assert c.mode == "packed" and c.radio.loss == 0.1 and c.radio.latency == pytest.approx(0.003)
    assert not c.link_up(1, 2.5) and c.link_up(1, 3.0) and c.link_up(0, 2.5)
    assert c.stalls[0].robot == 0 and c.garbage[0].serial_bytes == 10
    with pytest.raises(ConfigError, match=r"hil.toml: dropout\[0\].robot: the scenario has robots 0..0"):
        load_hil_config(f, robots=1)
    f.write_text("[radio]\nlos = 0.1\n")
    with pytest.raises(ConfigError, match=r"radio.los: unknown key"):
        load_hil_config(f, robots=1)


def test_duty_to_speed_is_the_firmware_calibration():
    assert rs.duty_to_speed(255, False) == pytest.approx(const.V_MAX)
    assert rs.duty_to_speed(pl.mm_s_to_duty(47), True) == pytest.approx(-pl.mm_s_to_duty(47) / 255 * 9.4)
    for mm in (0, 10, 47, 94):
        assert rs.duty_to_speed(pl.mm_s_to_duty(mm), False) == pytest.approx(mm / 10, abs=0.04)


@pytest.fixture
def body(hil_build: Path):
    elf = rs.build_robot(hil_build, 0)
    sim = rs.RobotSim(hil_build / "sim" / "robotsim", elf)
    b = FirmwareBodies([sim], [rs.symbol(elf, rs.HANG_SYMBOL)])
    try:
        yield b
    finally:
        b.close()


def test_firmware_body_drives_by_its_pwm_and_reports(body: FirmwareBodies):
    state = np.array([[50.0, 50.0, 0.0]])
    state, _ = body.drive(state, np.array([0]), 0.040)
    assert state[0, 0] == 50.0  # no command since boot: still
    boot = body.take_outbox()
    assert boot and pl.Status.decode(from_robot(boot[0][2])).timed_out
    body.deliver(0, 0.041, to_robot(pl.Command(5, 94, 94).encode()))
    state, reflexed = body.drive(state, np.array([0]), 0.040)
    # Full speed from when the frame was in (23 bytes at 38400 baud ~ 6 ms, then the next 4 ms read).
    moved = state[0, 0] - 50.0
    assert 0.6 * const.V_MAX * 0.040 < moved < const.V_MAX * 0.040
    assert state[0, 1] == pytest.approx(50.0) and reflexed[0] == 0
    # Front sensor with a fresh command: Table 1 slow backward, in the firmware's interrupt
    # (which simavr runs at the sleeping core's next 1 ms tick: up to 1 ms more forward).
    x = float(state[0, 0])
    state, reflexed = body.drive(state, np.array([const.SENSOR_FRONT]), 0.040)
    settle = PIN_SETTLE * const.V_MAX
    assert state[0, 0] == pytest.approx(x + settle - const.REFLEX_SLOW_SPEED * (0.040 - PIN_SETTLE), abs=0.002)
    assert reflexed[0] == 1 and body.log[0].pin_changes == 1
    # Silent host: stopped 200 ms after the command (sensors clear again).
    stills = []
    for _ in range(6):
        state, _ = body.drive(state, np.array([0]), 0.040)
        stills.append(body.motors[0].still if body.motors[0] else None)
    assert stills[-1] and not stills[0]
    stop = next(t for t, still in body.log[0].stills if still and t > 0.05)
    assert 0.041 + 0.200 <= stop <= 0.041 + 0.006 + 0.200 + 0.004 + 0.001


def test_hung_main_loop_is_reset_by_the_watchdog(body: FirmwareBodies):
    state = np.array([[50.0, 50.0, math.pi / 2]])
    for k in range(3):
        body.deliver(0, k * 0.040 + 0.001, to_robot(pl.Command(k + 1, 50, 50).encode()))
        state, _ = body.drive(state, np.array([0]), 0.040)
    assert body.motors[0] and not body.motors[0].still
    body.stall(0, 0.120)
    for k in range(3, 6):  # commands keep coming: only the watchdog can stop it
        body.deliver(0, k * 0.040 + 0.001, to_robot(pl.Command(k + 1, 50, 50).encode()))
        state, _ = body.drive(state, np.array([0]), 0.040)
    assert body.resets() == [1]
    stop = next(t for t, still in body.log[0].stills if still and t >= 0.120)
    assert stop - 0.120 <= 0.075  # WDTO_60MS (nominal 60 ms; 64 ms at the typical 128 kHz)
    statuses = [pl.Status.decode(from_robot(f)) for _, _, f in body.take_outbox()]
    assert statuses[-1].watchdog_reset


class _Air:
    """The firmware bodies and coordinator as RadioBodies sees them: who got what, when."""

    def __init__(self, n: int) -> None:
        self.n, self.t, self.got = n, 0.0, list[tuple[int, float, bytes]]()
        self.on_transmit = None
        self.statuses = list[tuple[int, bool]]()

    def deliver(self, robot: int, at: float, frame: bytes) -> None:
        self.got.append((robot, at, frame))

    def transmit_status(self, kind: int, frame_id: int, ok: bool) -> None:
        self.statuses.append((frame_id, ok))


def test_each_robot_gets_only_the_newest_command_the_gateway_wrote_for_it():
    """A loaded step: the gateway broadcast robot 1's command alone (robot 0's had aged out),
    then the whole step. Only the whole step goes on the air, as in a run where robot 1's came
    second; a frame with a robot no later one commands still goes."""
    from hil.link import RadioBodies
    from hil.xbee import BROADCAST, Transmission, address

    air = _Air(3)
    link = RadioBodies(HilConfig(), 1, air, air)  # type: ignore[arg-type]
    alone = pl.PackedCommand(7, 1, ((10, 10),)).encode()
    whole = pl.PackedCommand(7, 0, ((5, 5), (10, 10))).encode()
    unicast = pl.Command(7, 20, 20).encode()
    link.held = [(0.0, Transmission(0x10, BROADCAST, 0, alone)), (0.0, Transmission(0x10, address(2), 4, unicast)),
                 (0.0, Transmission(0x10, BROADCAST, 0, whole))]
    link._on_air(1.0)
    assert [(r, f) for r, _, f in air.got] == [(2, to_robot(unicast)), *((i, to_robot(whole)) for i in range(3))]
    assert link.count["superseded"] == 1 and air.statuses == [(4, True)]
    one = budget.air_time(len(whole), unicast=False)
    assert air.got[1][1] == air.got[3][1] == pytest.approx(1.0 + link.radio.cfg.latency + one)
