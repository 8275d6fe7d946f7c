"""`swarm agent --id 3` / `--ids 0-99`: one process, one Zenoh runner, one node per robot.

Each hosted robot is still its own agent (agents/node.py): its own core,
gBest edge, command, known and stats keys and liveliness token, so the world
and the other agents cannot tell a hosted agent from one alone in a process.
A hosted agent's claim goes out on the bus and comes back through the same
subscription as everybody else's.
"""

from __future__ import annotations

from agents.agent import shared_sight
from agents.bus import Stop
from agents.config import AgentConfig
from agents.inbox import ClaimBatch
from agents.node import AgentNode
from agents.runtime import Drops, Node, calm_gc
from agents.together import StepGroup, can_step_together
from agents.zrunner import ZenohRunner


def parse_ids(text: str) -> list[int]:
    """'0-99', '3', '0-4,10,12-13' -> sorted ids; ValueError on anything else."""
    out: set[int] = set()
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()):
            raise ValueError(f"bad id range {part!r} (want e.g. 0-99 or 0-4,10)")
        a, b = int(lo), int(hi) if sep else int(lo)
        if b < a:
            raise ValueError(f"bad id range {part!r}: end before start")
        out.update(range(a, b + 1))
    return sorted(out)


def hosted(cfgs: list[AgentConfig], stay: bool = False, together: bool = True) -> list[AgentNode]:
    """One node per robot; the process's drop counts, frame view, claim inbox and view
    of its peers are shared (the drops reported by the first agent), and, `together`,
    paper controllers step all at once (agents/together.py)."""
    if not cfgs:
        raise ValueError("no robots to host")
    sight = shared_sight(cfgs[0])  # one frame view and pose history for every hosted agent
    batch = ClaimBatch(cfgs[0].limits.robots) if shares_claims(cfgs) else None
    first = AgentNode(cfgs[0], stay, sight=sight, batch=batch, members=len(cfgs) if batch else 0)
    shared: Drops = first.drops
    # One liveliness watcher, the first agent, counts peers for them all.
    nodes = [first, *(AgentNode(c, stay, shared, sight, batch, peers=first.peers, watch=False) for c in cfgs[1:])]
    if together and can_step_together(nodes):
        group = StepGroup(nodes)
        for n in nodes:
            n.group = group
    return nodes


def shares_claims(cfgs: list[AgentConfig]) -> bool:
    """Whether one claim inbox can serve them all: every edge would pass every claim
    (the global topology, no loss, delay or jitter) and they judge claims alike."""
    first = cfgs[0]
    s = first.sharing
    if s.topology != "global" or s.loss > 0 or s.delay > 0 or s.jitter > 0:
        return False
    return all(c.sharing == s and c.limits == first.limits and c.controller.sample_time
               == first.controller.sample_time for c in cfgs)


def main(cfgs: list[AgentConfig], stay: bool = False) -> int:
    nodes: list[Node] = list(hosted(cfgs, stay))
    # Session, limits and lockstep are the same for every hosted robot.
    with calm_gc(len(nodes)):
        ZenohRunner(nodes, cfgs[0].zenoh, Stop().install()).run()
    return 0
