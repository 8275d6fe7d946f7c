"""Pure relay rules: staleness, unicast repeat, packed runs, seq mapping; and the robots file."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.config import ConfigError, ZenohConfig
from agents.messages import WheelCommand
from gateway import payload as pl
from gateway import relay
from gateway.config import load_gateway_config

P = 0.040


def cmd(robot: int, seq: int, left: float = 1.0, right: float = -1.0) -> WheelCommand:
    return WheelCommand(robot, seq, left, right)


def test_staleness_rule():
    assert relay.fresh(1.0, 1.2) and not relay.fresh(1.0, 1.2001)


def test_unicast_sends_at_once_repeats_each_period_and_expires():
    r = relay.Relay((0, 1), relay.UNICAST, P, 0.2)
    r.offer(cmd(0, 7, 4.7, -9.4), 0.0)
    out = r.due(0.0)
    assert out == [relay.Send(0, pl.Command(7, 47, -94).encode())]
    assert r.due(0.01) == [] and r.next_due(0.01) == pytest.approx(P - 0.01)
    sent = [t for t in (0.04, 0.08, 0.12, 0.16, 0.20, 0.24, 0.28) if r.due(t)]
    assert sent == [0.04, 0.08, 0.12, 0.16, 0.20]  # never older than 200 ms
    assert r.expired == 1 and r.due(1.0) == []


def test_unicast_new_command_goes_out_at_once():
    r = relay.Relay((0,), relay.UNICAST, P)
    r.offer(cmd(0, 1), 0.0)
    r.due(0.0)
    r.offer(cmd(0, 2), 0.01)
    assert [pl.Command.decode(s.data).seq for s in r.due(0.01)] == [2]


def test_packed_one_broadcast_per_period_runs_only_fresh_robots():
    r = relay.Relay(tuple(range(6)), relay.PACKED, P, 0.2)
    for rid in (0, 1, 2, 4, 5):
        r.offer(cmd(rid, 10 + rid, rid, -rid), 0.0)
    out = r.due(0.0)
    assert [s.robot for s in out] == [None, None]
    a, b = (pl.PackedCommand.decode(s.data) for s in out)
    assert (a.first_id, len(a.speeds), b.first_id, len(b.speeds)) == (0, 3, 4, 2)
    assert a.slot(2) == (20, -20) and b.slot(3) is None and a.seq == b.seq
    assert r.due(0.02) == []
    assert len(r.due(0.04)) == 2
    assert r.applied(4, a.seq) == 14 and r.applied(3, a.seq) == 0
    assert r.due(0.3) == [] and r.expired == 5


def test_packed_cadence_keeps_its_grid():
    r = relay.Relay((0,), relay.PACKED, P)
    r.offer(cmd(0, 1), 0.0)
    ticks = []
    t = 0.0
    while t < 0.19:
        if r.due(t):
            ticks.append(round(t, 3))
        r.offer(cmd(0, 1), t)
        t = round(t + 0.007, 3)  # woken late and irregularly
    assert len(ticks) == 5  # 0, 40, 80, 120, 160 ms grid, each served on the first wake-up after it


def test_pack_runs_caps_slots():
    speeds = {i: (1, 1) for i in range(60)}
    runs = relay.pack_runs(speeds)
    assert [(f, len(s)) for f, s in runs] == [(0, pl.PACKED_MAX_ROBOTS), (47, 13)]
    for first, slots in runs:
        assert len(pl.PackedCommand(1, first, slots).encode()) <= pl.MAX_RF_PAYLOAD


def test_seq_unwrap_and_applied():
    assert relay.unwrap_seq(0x1234, 0x51234) == 0x51234
    assert relay.unwrap_seq(0xFFFF, 0x50001) == 0x4FFFF
    assert relay.unwrap_seq(5, 3) == 5
    r = relay.Relay((0,), relay.UNICAST, P)
    r.offer(cmd(0, 70_000), 0.0)
    r.due(0.0)
    assert r.applied(0, 70_000 & 0xFFFF) == 70_000
    assert r.applied(0, 0) == 0  # boot: nothing applied
    assert r.applied(0, (70_000 - 3) & 0xFFFF) == 69_997  # from before a gateway restart


def test_bad_mode():
    with pytest.raises(ValueError):
        relay.Relay((0,), "multicast")


def test_robots_file(tmp_path: Path):
    z = ZenohConfig()
    cfg = load_gateway_config(Path(__file__).parents[2] / "deploy" / "robots.toml", "loop://", z)
    assert cfg.ids == tuple(range(6)) and cfg.mode == relay.PACKED and cfg.baud == 38400 and cfg.handshake
    assert str(cfg.robots[2].address64) == "0013A20040A1B202"
    cases = {
        "[radio]\nbaud = 1234\n[[robots]]\nid = 0\naddress = '0013A20040A1B200'": "radio.baud",
        "[[robots]]\nid = 0\naddress = 'xyz'": "robots[0].address",
        "[[robots]]\nid = 0\naddress = '0013A20040A1B200'\n[[robots]]\nid = 0\naddress = '0013A20040A1B201'":
            "robots[1].id",
        "[[robots]]\nid = 1\naddress = '000000000000FFFF'": "broadcast",
        "[radio]\nmode = 'mesh'\n[[robots]]\nid = 0\naddress = '0013A20040A1B200'": "radio.mode",
        "[radio]\nspeed = 1": "radio.speed",
        "": "robots",
        "[[robots]]\nid = 300\naddress = '0013A20040A1B200'": "robots[0].id",
    }
    for text, where in cases.items():
        p = tmp_path / "bad.toml"
        p.write_text(text)
        with pytest.raises(ConfigError, match=where.replace("[", r"\[").replace("]", r"\]")):
            load_gateway_config(p, "loop://", z)
