"""The fast in-process mode: the same agents and world, one process, no network.

Messages still go through their wire encoding, and in the order a lockstep run
over Zenoh delivers them: at step k every agent sees the frame of step k, its
own sensor report, and every gBest claim made before step k (claims made at k
arrive after every agent answered k). Claims pass each receiver's gBest edge
(agents/sharing.py) exactly as in the agent node. So a seed gives the same
trajectory here as over Zenoh (tests/test_experiment.py checks it), many
times faster.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents import keys
from agents.agent import AgentCore, shared_sight
from agents.config import AgentConfig
from agents.messages import Frame, GBest, SensorReport, WheelCommand
from agents.sharing import Edge
from world.plot import write_run
from world.scenario import Scenario
from world.sim import Arena, make_arena

# key, payload, time (ns): where the in-memory bus lets a recorder listen
Tap = Callable[[str, bytes, int], None]


def edge_totals(edges: list[Edge]) -> dict[str, float]:
    """The swarm's gBest edge counters summed over agents, as the world reports them."""
    out: dict[str, float] = {}
    for e in edges:
        for k, v in e.counts.figures().items():
            out[k] = out.get(k, 0) + v
    return out


def run_local(sc: Scenario, out: Path | None = None, tap: Tap | None = None) -> tuple[dict[str, Any], Arena]:
    arena = make_arena(sc)
    lim = sc.limits
    cfgs = [AgentConfig(i, sc.seed, lim, sc.controller, sharing=sc.sharing) for i in range(sc.robots)]
    sight = shared_sight(cfgs[0]) if cfgs else None  # one frame view and pose history for all agents
    agents = [AgentCore(c, sight=sight) for c in cfgs]
    edges = [Edge(sc.sharing, i, sc.robots, sc.seed) for i in range(sc.robots)]

    def bus(key: str, data: bytes) -> bytes:
        if tap is not None:
            tap(key, data, round(arena.t * 1e9))
        return data

    wall0 = time.monotonic()
    while arena.t < sc.time_limit - 1e-9 and not all(t is not None for t in arena.reach_time):
        reports = [bus(keys.sensors_key(i), SensorReport(i, int(arena.sensors[i]), bool(arena.sensors[i]),
                                                         arena.k, arena.t).encode()) for i in range(sc.robots)]
        frame = Frame.decode(bus(keys.FRAME, Frame(arena.k, arena.t, arena.poses(),
                                                   arena.target_messages()).encode()), lim)
        commands: dict[int, tuple[float, float]] = {}
        claims: list[bytes] = []
        for a, edge in zip(agents, edges, strict=True):
            i = a.robot
            a.on_sensors(SensorReport.decode(reports[i], lim))
            for c in edge.deliver(frame):
                a.on_gbest(c)
            o = a.on_frame(frame)
            if o.claim is not None:
                claims.append(bus(keys.gbest_key(o.claim.target), o.claim.encode()))
            cmd = WheelCommand.decode(bus(keys.cmd_key(i), o.command.encode()), lim)
            commands[i] = (cmd.left, cmd.right)
        for data in claims:
            claim = GBest.decode(data, lim)
            for e in edges:
                e.hear(claim)
        arena.step(commands)
    summary = arena.record(time.monotonic() - wall0, {}) | {"mode": "in-process", "gbest": edge_totals(edges)}
    if out is not None:
        write_run(out, arena, summary)
    return summary, arena
