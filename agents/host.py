"""Several agents in one process (`swarm agent --ids 0-99`), for swarms of hundreds.

Each hosted robot is still its own agent: its own `AgentCore` (pBest,
controller, generator), its own gBest edge, command key, stats key and
liveliness token, so the world and the other agents cannot tell a hosted
agent from one in its own process. What is shared is only the plumbing: one
session, one decode of each frame and claim. A hosted agent's claim goes out on
the bus and comes back through the same subscription as everybody else's,
so it reaches its neighbours in this process the same way as in any other.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import zenoh

from agents import keys
from agents.agent import AgentCore, shared_sight
from agents.bus import Drops, Inbox, Stop, fetch, session_for
from agents.config import AgentConfig
from agents.const import GBEST_FETCH_TIMEOUT, STATS_PERIOD
from agents.messages import Frame, GBest, SensorReport, Stats
from agents.node import decode_claim
from agents.sharing import Edge
from agents.sight import SharedSight

log = logging.getLogger(__name__)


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


class Hosted:
    """One robot's agent inside a host."""

    def __init__(self, cfg: AgentConfig, sight: SharedSight | None = None) -> None:
        self.cfg = cfg
        self.core = AgentCore(cfg, sight=sight)
        self.edge = Edge(cfg.sharing, cfg.robot, cfg.limits.robots, cfg.seed)
        self.name = f"{keys.ROLE_AGENT}/{cfg.robot}"
        self.generation = 1

    def stats(self, drops: Drops) -> Stats:
        return Stats(self.name, dict(drops.counts),
                     {"steps": self.core.steps, "stale_frames": self.core.stale_frames,
                      "generation": self.generation, **self.edge.counts.figures()})


class AgentHost:
    def __init__(self, cfgs: list[AgentConfig]) -> None:
        if not cfgs:
            raise ValueError("no robots to host")
        sight = shared_sight(cfgs[0])  # one frame view and pose history for every hosted agent
        self.agents = {c.robot: Hosted(c, sight) for c in cfgs}
        self.cfg = cfgs[0]  # session, limits and lockstep are the same for every hosted robot
        self.drops = Drops()  # the process's; each hosted agent reports it
        self._gbest_replies: dict[str, bytes] = {}

    def run(self, stop: Stop) -> None:
        cfg = self.cfg
        with session_for(cfg.zenoh) as s:
            inbox = Inbox()
            inbox.subscribe(s, keys.GBEST_ALL, GBest.KIND)
            inbox.subscribe(s, keys.FRAME, Frame.KIND)
            for robot in self.agents:
                inbox.subscribe(s, keys.sensors_key(robot), SensorReport.KIND)
            queryables = [s.declare_queryable(keys.GBEST_ALL, self._answer_gbest)]
            for robot, a in self.agents.items():
                queryables.append(s.declare_queryable(keys.stats_key(keys.ROLE_AGENT, robot), self._answer_stats(a)))
            joined = [g for k, p in fetch(s, keys.GBEST_ALL, GBEST_FETCH_TIMEOUT)
                      if (g := self._decode_gbest(k, p)) is not None]
            for key, payload in fetch(s, keys.stats_key(keys.ROLE_AGENT, "*"), GBEST_FETCH_TIMEOUT):
                earlier = self.drops.decode(key, payload, Stats.decode, None)
                robot = int(earlier.process.rsplit("/", 1)[-1]) if earlier else -1
                if earlier is not None and robot in self.agents:
                    a = self.agents[robot]
                    a.generation = max(a.generation, int(earlier.figures.get("generation", 0)) + 1)
            for a in self.agents.values():
                a.core.adopt(joined)
            self._publish_known()
            cmd_pubs = {r: s.declare_publisher(keys.cmd_key(r), congestion_control=zenoh.CongestionControl.BLOCK)
                        for r in self.agents}
            tokens = [s.liveliness().declare_token(keys.alive_key(keys.ROLE_AGENT, r)) for r in self.agents]
            stats_at = time.monotonic() + STATS_PERIOD
            while not stop:
                item = inbox.get(timeout=0.1)
                if item is not None:
                    self._handle(s, cmd_pubs, *item)
                if time.monotonic() >= stats_at:
                    self._put_stats(s)
                    stats_at = time.monotonic() + STATS_PERIOD
            self._put_stats(s)
            for t in tokens:
                t.undeclare()
            for q in queryables:
                q.undeclare()

    def _handle(self, s: zenoh.Session, cmd_pubs: dict[int, zenoh.Publisher], key: str, payload: bytes,
                kind: str) -> None:
        lim = self.cfg.limits
        if kind == Frame.KIND:
            frame = self.drops.decode(key, payload, Frame.decode, lim)
            if frame is None:
                return
            claimed = False
            for robot, a in self.agents.items():
                for c in a.edge.deliver(frame):
                    a.core.on_gbest(c)
                out = a.core.on_frame(frame)
                if out.claim is not None:
                    # Before the command, as in agents.node: lockstep order depends on it.
                    s.put(keys.gbest_key(out.claim.target), out.claim.encode())
                    claimed = True
                cmd_pubs[robot].put(out.command.encode())
            if claimed:
                self._publish_known()
        elif kind == GBest.KIND:
            msg = self._decode_gbest(key, payload)
            if msg is not None:
                for a in self.agents.values():
                    a.edge.hear(msg)
        else:
            try:
                robot = keys.last_int(key)
            except ValueError:
                self.drops.add(key, "not a robot's sensor key")
                return
            if robot in self.agents:
                report = self.drops.decode(key, payload, SensorReport.decode, lim)
                if report is not None:
                    self.agents[robot].core.on_sensors(report)

    def _decode_gbest(self, key: str, payload: bytes) -> GBest | None:
        return decode_claim(self.drops, key, payload, self.cfg.limits)

    def _put_stats(self, s: zenoh.Session) -> None:
        for robot, a in self.agents.items():
            s.put(keys.stats_key(keys.ROLE_AGENT, robot), self._stats(a).encode())

    def _stats(self, a: Hosted) -> Stats:
        # The process's drops are reported once, by its first robot, so sums over agents stay true.
        return a.stats(self.drops if a.cfg.robot == self.cfg.robot else Drops())

    def _publish_known(self) -> None:
        best: dict[int, GBest] = {}
        for a in self.agents.values():
            for t, g in a.core.gbest.items():
                if g.beats(best.get(t)):
                    best[t] = g
        self._gbest_replies = {keys.gbest_key(t): g.encode() for t, g in best.items()}

    def _answer_stats(self, a: Hosted) -> Callable[[zenoh.Query], None]:
        # On its own key: access control refuses replies on the query's wildcard.
        return lambda q: q.reply(keys.stats_key(keys.ROLE_AGENT, a.cfg.robot), self._stats(a).encode())

    def _answer_gbest(self, query: zenoh.Query) -> None:
        for key, payload in self._gbest_replies.items():
            query.reply(key, payload)


def main(cfgs: list[AgentConfig]) -> int:
    AgentHost(cfgs).run(Stop().install())
    return 0
