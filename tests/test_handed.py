"""The in-memory bus hands a put's typed message to the receiver's decode (runtime.Put.msg,
codec.HANDED): that decode gives what parsing the bytes gives, the same message (with
the same field types) or the same reason, on seeded messages with a value out of bounds
or of the wrong type; and a run hands every sensor report and command it can."""

import dataclasses
import math
import random

import pytest

from agents import keys
from agents.membus import MemoryBus
from agents.messages import BadMessage, Limits, SensorReport, WheelCommand, codec
from agents.runtime import NodeBase, Output, Put
from world.local import swarm_bus, swarm_nodes
from world.scenario import load_scenario

LIMITS = Limits(320.0, 240.0, 8, targets=3, v_max=12.0)
ODD = [math.nan, math.inf, -1, -1.0, 1e9, 2**63 - 1, True, False, 7, 8, 12.0, 12.5, 0, 3, 2.0, -0.0]


def _sensors(rng: random.Random) -> SensorReport:
    return SensorReport(rng.randrange(9), rng.randrange(9), rng.random() < 0.5, rng.randrange(100),
                        rng.uniform(0, 50))


def _cmd(rng: random.Random) -> WheelCommand:
    return WheelCommand(rng.randrange(9), rng.randrange(100), rng.uniform(-13, 13), rng.uniform(-13, 13))


def _outcome(decode, data, limits):
    try:
        m = decode(data, limits)
    except BadMessage as exc:
        return str(exc)
    return m, tuple(type(v) for v in dataclasses.astuple(m))


@pytest.mark.parametrize("limits", [LIMITS, None])
@pytest.mark.parametrize(("kind", "make"), [(SensorReport, _sensors), (WheelCommand, _cmd)])
def test_a_handed_message_decodes_as_its_bytes_do(kind, make, limits):
    rng = random.Random(5)
    outcomes = {"message": 0, "reason": 0}
    for _ in range(1500):
        m = make(rng)
        if rng.random() < 0.6:  # a value the wire would refuse or convert (an int for a float)
            name = rng.choice([f.name for f in dataclasses.fields(kind)])
            m = dataclasses.replace(m, **{name: rng.choice(ODD)})
        data = m.encode()
        codec.HANDED.payload, codec.HANDED.msg = None, None
        parsed = _outcome(kind.decode, data, limits)
        codec.HANDED.payload, codec.HANDED.msg = data, m
        handed = _outcome(kind.decode, data, limits)
        assert handed == parsed, m
        outcomes["reason" if isinstance(parsed, str) else "message"] += 1
        # Not the payload being handed: parsed, whatever the slot holds
        assert _outcome(kind.decode, bytes(data), limits) == parsed
    codec.HANDED.payload, codec.HANDED.msg = None, None
    assert min(outcomes.values()) > 300, outcomes


def test_a_run_hands_its_reports_and_commands_and_the_tap_sees_the_bytes():
    sc = load_scenario("scenarios/paper-1-one-target.toml")
    sc = dataclasses.replace(sc, time_limit=1.0)
    seen: list[tuple[str, bytes]] = []
    world, agents = swarm_nodes(sc)
    handed = {"sensors": 0, "cmd": 0}
    real = {SensorReport: SensorReport.decode, WheelCommand: WheelCommand.decode}

    def counting(kind, name):
        def decode(data, limits=None):
            handed[name] += data is codec.HANDED.payload and type(codec.HANDED.msg) is kind
            return real[kind](data, limits)
        return decode

    bus = swarm_bus(world, agents, lambda key, data, now: seen.append((key, data)))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SensorReport, "decode", counting(SensorReport, "sensors"))
        mp.setattr(WheelCommand, "decode", counting(WheelCommand, "cmd"))
        bus.run()
    steps = world.arena.k
    assert steps == 25 and handed == {"sensors": 6 * steps, "cmd": 6 * steps}, handed
    cmds = [WheelCommand.decode(d) for k, d in seen if k in {keys.cmd_key(i) for i in range(6)}]
    assert len(cmds) == 6 * steps and all(type(c.left) is float for c in cmds)


class _Echo(NodeBase):
    """Puts one command with its typed message and decodes what it hears."""

    def __init__(self) -> None:
        self.got: list[WheelCommand] = []
        self.sent = WheelCommand(1, 2, 3.0, 4.0)

    def start(self, now: float) -> list[Output]:
        return [Put("x/cmd", self.sent.encode(), self.sent)]

    def routes(self):
        return {"x/cmd": self._take}

    def _take(self, key: str, payload: bytes, now: float) -> list[Output]:
        self.got.append(WheelCommand.decode(payload))
        return []

    @property
    def finished(self) -> bool:
        return bool(self.got)


def test_put_equality_ignores_the_typed_message_and_the_bus_hands_it_over():
    m = WheelCommand(1, 2, 3.0, 4.0)
    assert Put("k", m.encode(), m) == Put("k", m.encode())
    node = _Echo()
    MemoryBus([node]).run()
    assert node.got == [m] and node.got[0] is node.sent  # the sender's object, not a parse of the bytes
