"""Fault cases that used to need a whole swarm of processes, on the in-memory bus
(agents/membus.py): the same world and agent nodes the Zenoh runner drives, so what
they do with garbage or a frozen agent is exactly what a process does, in seconds."""

from __future__ import annotations

import dataclasses
import itertools
import math

import msgpack
from swarmkit import SCENARIOS

from agents import keys
from agents.config import AgentConfig
from agents.membus import MemoryBus
from agents.messages import Frame, GBest
from agents.node import AgentNode
from world.core import WorldNode, WorldOptions
from world.local import run_local, swarm_bus, swarm_nodes
from world.scenario import load_scenario

PAPER1 = SCENARIOS / "paper-1-one-target.toml"
WALL = ("wall_time_s", "speedup", "mode")

# Every kind of bad payload: not msgpack, the wrong shape, the wrong version, a robot
# out of range, a NaN wheel speed, a pose a kilometre outside the arena.
JUNK = [b"", b"\xc1\xc1", b"\x00" * 300, msgpack.packb([1, 2]), msgpack.packb({"v": 1}),
        msgpack.packb({"v": 7, "robot": 1}),
        msgpack.packb({"v": 1, "robot": 99, "seq": 1, "left": 1.0, "right": 1.0}),
        msgpack.packb({"v": 1, "robot": 1, "seq": 1, "left": math.nan, "right": 0.0}),
        msgpack.packb({"v": 1, "seq": 0, "stamp": 0.0, "poses": [[0, 1e9, 0, 0, 0]], "targets": []})]
JUNK_KEYS = [keys.FRAME, keys.gbest_key(0), keys.gbest_key(9), keys.stats_key(keys.ROLE_AGENT, 0), "swarm/cmd/x",
             *(f"swarm/{k}/{i}" for k in ("cmd", "sensors") for i in range(7))]


def test_garbage_on_every_key_every_step_changes_nothing_and_is_counted_where_it_lands():
    # One process per robot as `swarm run` starts them (single agents, their own drop counts).
    sc = load_scenario(PAPER1, 5)
    world = WorldNode(sc, WorldOptions())
    agents = [AgentNode(AgentConfig(i, sc.seed, sc.limits, sc.controller, sharing=sc.sharing)) for i in range(6)]
    bus: MemoryBus

    def after_each_frame(key: str, payload: bytes, _now: float) -> None:
        if key == keys.FRAME and payload not in JUNK:
            for k in JUNK_KEYS:
                for j in JUNK:
                    bus.inject(k, j)

    bus = swarm_bus(world, agents, after_each_frame)
    bus.run()
    s = world.summary
    assert s is not None
    clean, _ = run_local(sc)
    assert {k: v for k, v in s.items() if k not in WALL and not k.startswith("dropped")} == \
        {k: v for k, v in clean.items() if k not in WALL and not k.startswith("dropped")}
    assert s["all_reached"] and s["collisions"] == {"robot_robot": 0, "robot_wall": 0, "robot_obstacle": 0}
    n = s["steps"] * len(JUNK)  # every bad payload on a key a node hears, dropped and counted once
    for i in range(6):
        assert s["dropped_messages"][f"agent/{i}"] == {keys.FRAME: n, keys.gbest_key(0): n, keys.gbest_key(9): n,
                                                       keys.sensors_key(i): n}
    assert s["dropped_messages"]["world/0"] == {"swarm/cmd/x": n} | {keys.cmd_key(i): n for i in range(7)}


def test_real_time_world_ticks_once_a_step():
    sc = dataclasses.replace(load_scenario(PAPER1, 5), clock="realtime", time_limit=2.0)
    world, agents = swarm_nodes(sc)
    at: list[float] = []
    MemoryBus([*agents, world], tap=lambda k, _p, now: at.append(now) if k == keys.FRAME else None).run()
    gaps = {round(b - a, 6) for a, b in itertools.pairwise(at)}
    assert gaps == {sc.step}, gaps
    assert world.summary is not None and world.summary["missed_ticks"] == 0


def test_a_frozen_agent_in_real_time_stops_its_robot_within_the_command_timeout_and_the_rest_finish():
    sc = dataclasses.replace(load_scenario(PAPER1, 5), clock="realtime")
    world, agents = swarm_nodes(sc)
    track: list[tuple[float, float, float]] = []  # bus time, x, y of robot 2 in each frame

    def watch(key: str, payload: bytes, now: float) -> None:
        if key == keys.FRAME:
            p = Frame.decode(payload).pose(2)
            assert p is not None
            track.append((now, p.x, p.y))

    bus = MemoryBus([*agents, world], tap=watch)
    bus.run(until=lambda: world.arena.t >= 3.0)
    frozen_at = bus.now
    bus.freeze(agents[2])  # SIGSTOP: its token stays, it answers nothing
    bus.pump(until=lambda: bus.now >= frozen_at + 1.0)
    moves = [b[0] for a, b in itertools.pairwise(track) if abs(a[1] - b[1]) + abs(a[2] - b[2]) > 1e-9]
    assert moves and moves[0] < frozen_at, "robot 2 was not moving before the freeze"
    # The world drops a command older than its timeout: the robot halts by the tick after.
    assert frozen_at < moves[-1] <= frozen_at + sc.command_timeout + sc.step, (frozen_at, moves[-1])
    bus.thaw(agents[2])  # SIGCONT
    bus.pump()
    s = world.summary
    assert s is not None and s["all_reached"] and s["lost_agents"] == [], s
    assert s["missed_ticks"] >= 1.0 / sc.step - 1  # robot 2's second of silence


def test_a_flood_of_forged_claims_is_refused_by_every_agent_and_changes_no_trajectory():
    # As tests/test_deploy.py's flood over Zenoh: consistent fitness at the target's centre,
    # for robots that were never there, at steps now and ahead, 50 a frame.
    sc = dataclasses.replace(load_scenario(PAPER1, 5), time_limit=10.0)
    world, agents = swarm_nodes(sc)
    bus: MemoryBus
    sent = [0]

    def flood(key: str, payload: bytes, _now: float) -> None:
        if key == keys.FRAME:
            k = Frame.decode(payload).seq
            for i in range(50):
                n = sent[0] + i
                bus.inject(keys.gbest_key(0), GBest(0, n % 6, 0.0, 160.0, 110.0, (k + n % 3) * sc.step,
                                                    k + n % 3).encode())
            sent[0] += 50

    bus = MemoryBus([*agents, world], tap=flood)
    bus.run()
    s, (clean, _) = world.summary, run_local(sc)
    assert s is not None and sent[0] > 10_000
    same = ("reach_time_s", "path_length_cm", "collisions", "steps", "reflex_steps")
    assert {k: s[k] for k in same} == {k: clean[k] for k in same}
    assert all(a.core.claims_rejected > 0 for a in agents), [a.core.claims_rejected for a in agents]
