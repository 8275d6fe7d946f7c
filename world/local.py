"""The fast in-process mode: the same agents and world, one process, no network.

Messages still go through their wire encoding, and in the order a lockstep run
over Zenoh delivers them: at step k every agent sees the frame of step k, its
own sensor report, and every gBest claim made before step k (claims made at k
arrive after every agent answered k). So a seed gives the same trajectory here
as over Zenoh (tests/test_local.py checks it), many times faster.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from agents.agent import AgentCore
from agents.config import AgentConfig
from agents.messages import Frame, GBest, SensorReport, WheelCommand
from world.plot import write_run
from world.scenario import Scenario
from world.sim import Arena, make_arena


def run_local(sc: Scenario, out: Path | None = None) -> tuple[dict[str, Any], Arena]:
    arena = make_arena(sc)
    lim = sc.limits
    agents = [AgentCore(AgentConfig(i, sc.seed, lim, sc.controller)) for i in range(sc.robots)]
    wall0 = time.monotonic()
    while arena.t < sc.time_limit - 1e-9 and not all(t is not None for t in arena.reach_time):
        frame = Frame.decode(Frame(arena.k, arena.t, arena.poses(), arena.target_messages()).encode(), lim)
        commands: dict[int, tuple[float, float]] = {}
        claims: list[bytes] = []
        for a in agents:
            i = a.robot
            a.on_sensors(SensorReport.decode(SensorReport(
                i, int(arena.sensors[i]), bool(arena.sensors[i]), arena.k, arena.t).encode(), lim))
            o = a.on_frame(frame)
            if o.claim is not None:
                claims.append(o.claim.encode())
            cmd = WheelCommand.decode(o.command.encode(), lim)
            commands[i] = (cmd.left, cmd.right)
        for data in claims:
            claim = GBest.decode(data, lim)
            for a in agents:
                if a.robot != claim.robot:
                    a.on_gbest(claim)
        arena.step(commands)
    summary = arena.record(time.monotonic() - wall0, {}) | {"mode": "in-process"}
    if out is not None:
        write_run(out, arena, summary)
    return summary, arena
