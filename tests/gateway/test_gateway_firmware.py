"""End to end with the real firmware ELF in simavr (pty mode, real time), both directions:
Zenoh command -> gateway -> simulated XBee -> firmware -> PWM duty, and
sensor pin -> firmware -> frame -> gateway -> sensor key on Zenoh."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from gwkit import Publisher, Seen, address, fw, robots_toml, start_gateway
from swarmkit import dump_logs, wait_for

from agents import const
from gateway import payload as pl
from hil.xbee import SimXBee
from swarm.launch import Fleet

T = 15.0  # s wall


@pytest.fixture(scope="session")
def fw_build(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    fw._check_toolchain()
    out = tmp_path_factory.mktemp("gwfw")
    fw._make("-C", str(fw.FIRMWARE), f"BUILD={out / 'id0'}")
    fw._make("-C", str(fw.FIRMWARE / "sim"), f"BUILD={out / 'sim'}")
    return out / "sim" / "robotsim", out / "id0" / "robot.elf"


@pytest.fixture
def robot0(fw_build: tuple[Path, Path], sim_xbee: SimXBee) -> Iterator[fw.Sim]:
    robotsim, elf = fw_build
    s = fw.Sim(robotsim, elf, "--pty")
    fd = -1
    try:
        fd = s.open_pty()
        sim_xbee.add_robot(address(0), fd)
        yield s
    finally:
        sim_xbee.robots.pop(address(0).upper(), None)
        if fd >= 0:
            os.close(fd)
        s.close()


def duty(cm_s: float) -> int:
    return pl.mm_s_to_duty(pl.speed_to_mm_s(cm_s))


@pytest.mark.parametrize("mode", ["unicast", "packed"])
def test_firmware_behind_the_gateway(mode: str, tmp_path: Path, fleet: Fleet, router: str,
                                     client: zenoh.Session, sim_xbee: SimXBee, seen: Seen, robot0: fw.Sim):
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], mode))
    try:
        wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
        want = (duty(4.7), False, duty(9.4), True)
        with Publisher(client, {0: (4.7, -9.4)}, seq0=100_000) as pub:
            def motors_match() -> bool:
                m = robot0.motors()
                return (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == want

            wait_for(motors_match, T, f"PWM duty {want} from the Zenoh command", step=0.04)
            # periodic reports carry the applied command, mapped back to the agent's seq
            wait_for(lambda: any(r.seq > 100_000 for r in seen.reports_of(0)), T, "a report of the applied command")
            # the firmware's 200 ms timeout never fires while the gateway forwards fresh commands
            robot0.cmd("pin C1 0")  # front sensor: active low
            rep = wait_for(lambda: [r for r in seen.reports_of(0) if r.bits == const.SENSOR_FRONT],
                           T, "the front sensor on the sensor key")[-1]
            assert rep.reflex and rep.seq > 100_000
            slow = duty(const.REFLEX_SLOW_SPEED)
            m = robot0.motors()
            assert (m.left_duty, m.left_reverse, m.right_duty, m.right_reverse) == (slow, True, slow, True)
            robot0.cmd("pin C1 1")
            wait_for(lambda: seen.reports_of(0)[-1].bits == 0, T, "the sensor clear again")
            wait_for(motors_match, T, "the host's command back after the reflex", step=0.04)
            pub.set(0, 0.0, 0.0)
            wait_for(lambda: robot0.motors().still, T, "stop commanded", step=0.04)
        st = seen.last_stats()
        assert st is not None and st.figures["bad_frames"] == 0
        assert st.figures.get("robot_bad_checksum/0", 0) == 0
    except AssertionError:
        print(dump_logs(fleet))
        raise


def test_firmware_stops_when_commands_stop(tmp_path: Path, fleet: Fleet, router: str, client: zenoh.Session,
                                           sim_xbee: SimXBee, seen: Seen, robot0: fw.Sim):
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "packed"))
    wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
    with Publisher(client, {0: (9.4, 9.4)}):
        wait_for(lambda: robot0.motors().left_duty == pl.PWM_MAX, T, "full duty", step=0.04)
    # no fresh command: the gateway stops forwarding, the firmware times out and reports it
    wait_for(lambda: robot0.motors().still, T, "the robot stopped by its timeout", step=0.04)
    wait_for(lambda: seen.figure("robot_timed_out/0") == 1.0, T, "the timeout in the robot's own report")
