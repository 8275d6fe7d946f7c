"""The gateway process against a simulated XBee on a pty: handshake, both directions, stats."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from gwkit import Publisher, Seen, address, robots_toml, start_gateway
from swarmkit import dump_logs, wait_for

from agents import keys
from gateway import payload as pl
from hil.xbee import SimXBee
from swarm.launch import Fleet

T = 15.0  # s wall, generous: the gateway child starts python, zenoh and the handshake


def decoded(robot_rx: list[bytes]) -> list[pl.Payload]:
    return [pl.decode(d) for d in robot_rx]


@pytest.mark.parametrize("mode", ["unicast", "packed"])
def test_commands_out_reports_in(mode: str, tmp_path: Path, fleet: Fleet, router: str, client: zenoh.Session,
                                 sim_xbee: SimXBee, seen: Seen):
    robots = [sim_xbee.add_robot(address(i)) for i in range(3)]
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "robots.toml", [0, 1, 2], mode))
    try:
        wait_for(lambda: seen.figure("link_up") == 1.0, T, "the gateway's link up after the handshake")
        assert sim_xbee.at_queries[:1] == ["AP"] and {"SH", "SL"} <= set(sim_xbee.at_queries)
        # agent seqs beyond 16 bits: the radio carries the low 16, the report must give back the full one
        with Publisher(client, {1: (4.7, -9.4), 2: (1.0, 1.0)}, seq0=70_000) as pub:
            def got_robot1() -> pl.Command | tuple[int, int] | None:
                for p in decoded(robots[1].received):
                    if isinstance(p, pl.Command):
                        return p
                    if isinstance(p, pl.PackedCommand) and p.slot(1) is not None:
                        return p.slot(1)
                return None

            got = wait_for(got_robot1, T, "robot 1's command over the radio")
            if mode == "unicast":
                assert isinstance(got, pl.Command) and (got.left, got.right) == (47, -94)
                assert not any(isinstance(p, pl.Command) for p in decoded(robots[0].received))
            else:
                assert got == (47, -94)
                packed = [p for p in decoded(robots[0].received) if isinstance(p, pl.PackedCommand)]
                assert packed and all(p.first_id == 1 and len(p.speeds) == 2 for p in packed)  # no slot for 0
            # the robot applied the command it got and reports it
            with pub.lock:
                last = pub.seq
            applied = pl.decode(robots[1].received[-1])
            assert isinstance(applied, (pl.Command, pl.PackedCommand))
            low = applied.seq
            sim_xbee.robot_says(address(1), pl.Status(1, 0b010, True, False, False, low, 0, 0, 0).encode())
            report = wait_for(lambda: seen.reports_of(1), T, "robot 1's sensor report on zenoh")[-1]
            assert report.bits == 0b010 and report.reflex
            assert 70_000 < report.seq <= last + 1  # the agent's seq, whatever the radio carried
            if mode == "unicast":
                assert report.seq & 0xFFFF == low
        wait_for(lambda: (seen.figure("frames_sent") or 0) > 3 and (seen.figure("reports") or 0) >= 1,
                 T, "stats counting frames and reports")
        st = seen.last_stats()
        assert st is not None and st.process == "gateway/0"
        assert 0 <= st.figures["report_age_s/1"] < 5 and st.figures["report_age_s/0"] == -1.0
        if mode == "unicast":
            assert st.figures["tx_ok"] > 0 and st.figures["tx_failed"] == 0
        else:
            assert sim_xbee.statuses_sent == 0  # broadcasts ask for no transmit status
    except AssertionError:
        print(dump_logs(fleet))
        raise


def test_stale_commands_are_not_forwarded(tmp_path: Path, fleet: Fleet, router: str, client: zenoh.Session,
                                          sim_xbee: SimXBee, seen: Seen):
    robot = sim_xbee.add_robot(address(0))
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "unicast"))
    wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
    times: list[float] = []
    import time

    from agents.messages import WheelCommand

    client.put(keys.cmd_key(0), WheelCommand(0, 5, 3.0, 3.0).encode())
    wait_for(lambda: robot.received, T, "the one command forwarded")
    t0 = time.monotonic()
    wait_for(lambda: (seen.figure("commands_expired") or 0) >= 1, T, "the command to expire")
    n = len(robot.received)
    times.append(time.monotonic() - t0)
    # repeated every 40 ms while fresh (<= 200 ms): at most 6 copies, and none after it expired
    assert 2 <= n <= 7, n
    wait_for(lambda: (seen.figure("frames_sent") or 0) >= n and len(seen.stats) >= 2, T, "one more stats period")
    assert len(robot.received) == n


def test_bad_input_on_command_keys_is_dropped_and_counted(tmp_path: Path, fleet: Fleet, router: str,
                                                          client: zenoh.Session, sim_xbee: SimXBee, seen: Seen):
    from agents.messages import WheelCommand

    robot = sim_xbee.add_robot(address(0))
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "unicast"))
    wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
    client.put(keys.cmd_key(0), b"\x93garbage")
    client.put(keys.cmd_key(0), WheelCommand(1, 1, 1.0, 1.0).encode())  # robot 1 on robot 0's key
    client.put(keys.cmd_key(7), WheelCommand(7, 1, 1.0, 1.0).encode())  # no such robot in the file
    client.put(keys.cmd_key(0), WheelCommand(0, 1, 500.0, 1.0).encode())  # beyond any motor

    def dropped() -> dict[str, int]:
        st = seen.last_stats()
        return st.dropped if st else {}

    wait_for(lambda: dropped().get(keys.cmd_key(0), 0) >= 3 and dropped().get(keys.cmd_key(7), 0) >= 1, T,
             "drops counted per key")
    assert robot.received == []


def test_unreachable_robot_counts_transmit_failures(tmp_path: Path, fleet: Fleet, router: str,
                                                    client: zenoh.Session, sim_xbee: SimXBee, seen: Seen):
    robot = sim_xbee.add_robot(address(0))
    robot.reachable = False
    start_gateway(fleet, router, str(sim_xbee.path), robots_toml(tmp_path / "r.toml", [0], "unicast"))
    wait_for(lambda: seen.figure("link_up") == 1.0, T, "link up")
    with Publisher(client, {0: (2.0, 2.0)}):
        wait_for(lambda: (seen.figure("tx_failed/0") or 0) >= 3, T, "transmit-status failures for robot 0")
    assert seen.figure("tx_ok") == 0


def test_module_not_in_escaped_api_mode_is_refused(tmp_path: Path, fleet: Fleet, router: str,
                                                   client: zenoh.Session, seen: Seen):
    sim = SimXBee(tmp_path / "ttyAPI1", api_mode=1)
    try:
        start_gateway(fleet, router, str(sim.path), robots_toml(tmp_path / "r.toml", [0], "packed"))
        wait_for(lambda: sim.at_queries.count("AP") >= 2, T, "the handshake tried, then retried")
        assert seen.figure("link_up") in (None, 0.0) and seen.figure("connects") in (None, 0.0)
    finally:
        fleet.stop()
        sim.close()
    log = (tmp_path / "logs" / "gateway.log").read_text()
    assert "AP=2" in log
