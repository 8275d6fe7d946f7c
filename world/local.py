"""The fast in-process mode: the same world and agent nodes, one process, no network.

`run_local` drives the world node (world/core.py) and one agent node per robot
(agents/node.py, sharing one frame view as a host's agents do) on the in-memory bus (agents/membus.py), in the order a
lockstep run over Zenoh delivers: at step k every agent sees its sensor
report, the frame of step k and every claim made before k. Frames and claims still
go through their wire encoding; a step's sensor reports and commands go between the
world and the agents' group as columns, one item each way (agents/membus.py). So a
seed gives the same trajectory here as over Zenoh (tests/test_experiment.py checks
it), many times faster.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents.config import AgentConfig
from agents.host import hosted
from agents.membus import MemoryBus
from agents.membus import Tap as BusTap
from agents.node import AgentNode
from agents.runtime import calm_gc
from world.core import WorldNode, WorldOptions
from world.scenario import Scenario
from world.sim import Arena

# key, payload, time (ns): where the in-memory bus lets a recorder listen
Tap = Callable[[str, bytes, int], None]


def swarm_nodes(sc: Scenario, together: bool = True) -> tuple[WorldNode, list[AgentNode]]:
    """The world and every robot's agent of a scenario, ready for a bus (`together`:
    their controllers stepped at once, agents/together.py)."""
    world = WorldNode(sc, WorldOptions())
    cfgs = [AgentConfig(i, sc.seed, sc.limits, sc.controller, sharing=sc.sharing) for i in range(sc.robots)]
    return world, hosted(cfgs, together=together) if cfgs else []


def swarm_bus(world: WorldNode, agents: list[AgentNode], tap: BusTap | None = None,
              batched: bool = True) -> MemoryBus:
    """The bus a world and its agents run on: in lockstep its clock moves on with the
    world's simulated time (a step costs its 40 ms), so a timer such as a vanished
    token's loss confirmation falls due during the run, as wall time passes over Zenoh.
    The step's time passes between the world's put and its delivery, so the summary's
    frame -> command latency reads one step here. `batched`, when the agents step as one
    group of every robot in order: the world hands the group a step's sensor reports as
    one item and takes its commands back as one (agents/membus.py), not a put per robot."""
    group = agents[0].group if agents else None
    if batched and group is not None and group.members == agents and group.robots == list(range(world.arena.n)):
        world.reports_to, group.commands_to = group.sensed, world
    clock = (lambda: world.arena.t) if world.sc.clock == "lockstep" else None
    return MemoryBus([*agents, world], tap, clock)


def run_local(sc: Scenario, out: Path | None = None, tap: Tap | None = None) -> tuple[dict[str, Any], Arena]:
    world, agents = swarm_nodes(sc)
    ns = None if tap is None else (lambda key, data, _now: tap(key, data, round(world.arena.t * 1e9)))
    wall0 = time.monotonic()
    with calm_gc(sc.robots):
        swarm_bus(world, agents, ns).run()
    wall = time.monotonic() - wall0
    assert world.summary is not None
    summary = world.summary | {"mode": "in-process", "wall_time_s": round(wall, 3),
                               "speedup": round(world.arena.t / wall, 2) if wall > 0 else None}
    if out is not None:
        from world.runout import write_run

        write_run(out, world.arena, summary)
    return summary, world.arena
