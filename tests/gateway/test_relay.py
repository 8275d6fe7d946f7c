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


def test_packed_broadcasts_a_whole_step_at_once_seq_is_the_step():
    r = relay.Relay((0, 1), relay.PACKED, P, 0.2)
    assert r.due(0.0) == []  # the grid starts; nothing to send
    r.offer(cmd(0, 7, 1.0, 1.0), 0.001)
    assert r.due(0.001) == [] and r.next_due(0.001) > 0  # robot 1's command of step 7 is not in
    r.offer(cmd(1, 7, 2.0, 2.0), 0.002)
    assert r.next_due(0.002) == 0.0
    (whole,) = r.due(0.002)  # at once, not on the grid's next tick (0.040)
    b = pl.PackedCommand.decode(whole.data)
    assert (b.seq, b.slot(0), b.slot(1)) == (7, (10, 10), (20, 20))
    assert r.due(0.003) == []  # step 7 went whole: no second broadcast of it before the grid says
    r.offer(cmd(0, 8), 0.010)
    r.offer(cmd(1, 8), 0.011)
    assert [pl.PackedCommand.decode(s.data).seq for s in r.due(0.011)] == [8]  # 9 ms after the last
    assert r.due(0.050) == []  # the grid restarted at 0.011
    (rep,) = r.due(0.052)
    assert pl.PackedCommand.decode(rep.data).seq == 8  # the repeat keeps the step's seq
    # A step that comes in part goes on the grid, its seq the newest step carried; the rest at once.
    r.offer(cmd(0, 9, 3.0, 3.0), 0.060)
    assert r.due(0.060) == []
    (part,) = r.due(0.092)
    assert pl.PackedCommand.decode(part.data).seq == 9 and r.applied(0, 9) == 9 and r.applied(1, 9) == 8
    r.offer(cmd(1, 9), 0.095)
    (rest,) = r.due(0.095)
    assert pl.PackedCommand.decode(rest.data).seq == 9 and r.applied(1, 9) == 9


def test_packed_broadcast_bytes_do_not_depend_on_wall_time():
    """The same commands give the same broadcast whenever and however often the relay is woken."""
    sent = []
    for wakes in ((0.0, 0.013, 0.029), (0.0, 0.041, 0.083, 0.121)):
        r = relay.Relay((0, 1), relay.PACKED, P, 0.2)
        for w in wakes:
            r.due(w)
        t = wakes[-1] + 0.001
        r.offer(cmd(0, 40, 4.2, -1.0), t)
        r.offer(cmd(1, 40, 0.5, 0.5), t)
        sent.append([s.data for s in r.due(t)])
    assert sent[0] == sent[1] and len(sent[0]) == 1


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
