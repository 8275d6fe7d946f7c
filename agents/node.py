"""The agent process: subscribe, step, publish. One per robot.

Reads the frame, its own sensor report and every gBest claim; answers each
frame with one wheel command; publishes a gBest claim when its pBest beats the
best it knows; answers gets for the gBest it knows, so a late joiner can catch
up without anyone owning gBest.
"""

from __future__ import annotations

import logging
import time

import zenoh

from agents import keys
from agents.agent import AgentCore
from agents.bus import Drops, Inbox, Stop, fetch, session_for
from agents.config import AgentConfig
from agents.const import GBEST_FETCH_TIMEOUT, STATS_PERIOD
from agents.messages import Frame, GBest, Limits, SensorReport, Stats
from agents.sharing import Edge

log = logging.getLogger(__name__)


def decode_claim(drops: Drops, key: str, payload: bytes, limits: Limits) -> GBest | None:
    """A gBest claim from the bus, or None (counted) if bad or on another target's key."""
    msg = drops.decode(key, payload, GBest.decode, limits)
    if msg is not None and keys.gbest_key(msg.target) != key:
        drops.add(key, f"claim for target {msg.target} on the wrong key")
        return None
    return msg


class AgentNode:
    def __init__(self, cfg: AgentConfig) -> None:
        self.cfg = cfg
        self.core = AgentCore(cfg)
        self.edge = Edge(cfg.sharing, cfg.robot, cfg.limits.robots, cfg.seed)  # topology and faults
        self.drops = Drops()
        self.name = f"{keys.ROLE_AGENT}/{cfg.robot}"
        # Replaced whole, never mutated, so zenoh's query threads read it without a lock.
        self._gbest_replies: dict[str, bytes] = {}
        self.gbest_at_join = 0
        self.generation = 1  # how many agents for this robot have run, as the swarm remembers it
        self.peers: set[str] = set()
        self.peers_lost = 0

    def stats(self) -> Stats:
        return Stats(self.name, dict(self.drops.counts),
                     {"steps": self.core.steps, "stale_frames": self.core.stale_frames,
                      "generation": self.generation, "gbest_at_join": self.gbest_at_join,
                      "peers_alive": len(self.peers), "peers_lost": self.peers_lost,
                      "claims_rejected": self.core.claims_rejected, **self.edge.counts.figures()})

    def run(self, stop: Stop) -> None:
        cfg, core = self.cfg, self.core
        with session_for(cfg.zenoh) as s:
            inbox = Inbox()
            inbox.subscribe(s, keys.GBEST_ALL, GBest.KIND)
            inbox.subscribe(s, keys.FRAME, Frame.KIND)
            inbox.subscribe(s, keys.sensors_key(cfg.robot), SensorReport.KIND)
            queryables = [
                s.declare_queryable(keys.GBEST_ALL, self._answer_gbest),
                s.declare_queryable(keys.stats_key(keys.ROLE_AGENT, cfg.robot),
                                    # On our own key, not the query's (it may be a wildcard the
                                    # router's access control would refuse a reply on).
                                    lambda q: q.reply(keys.stats_key(keys.ROLE_AGENT, cfg.robot),
                                                      self.stats().encode())),
            ]
            joined = [self._decode_gbest(key, payload)
                      for key, payload in fetch(s, keys.GBEST_ALL, GBEST_FETCH_TIMEOUT)]
            core.adopt([g for g in joined if g is not None])
            self._publish_known()
            self.gbest_at_join = len(core.gbest)
            if core.gbest:
                log.info("robot %d joined with gBest %s", cfg.robot, list(core.gbest.values()))
            for key, payload in fetch(s, keys.stats_key(keys.ROLE_AGENT, cfg.robot), GBEST_FETCH_TIMEOUT):
                earlier = self.drops.decode(key, payload, Stats.decode, None)
                if earlier is not None:
                    self.generation = max(self.generation, int(earlier.figures.get("generation", 0)) + 1)
            inbox.liveliness(s, keys.ALIVE_AGENTS, "alive")
            cmd_pub = s.declare_publisher(keys.cmd_key(cfg.robot), congestion_control=zenoh.CongestionControl.BLOCK)
            token = s.liveliness().declare_token(keys.alive_key(keys.ROLE_AGENT, cfg.robot))
            stats_at = time.monotonic() + STATS_PERIOD
            while not stop:
                item = inbox.get(timeout=0.1)
                if item is not None:
                    key, payload, kind = item
                    if kind == Frame.KIND:
                        frame = self.drops.decode(key, payload, Frame.decode, cfg.limits)
                        if frame is not None:
                            for claim in self.edge.deliver(frame):
                                self._take_gbest(claim)
                            out = core.on_frame(frame)
                            if out.claim is not None:
                                # Sent before the command: the world's next frame then follows
                                # it on every link, which keeps lockstep runs reproducible.
                                s.put(keys.gbest_key(out.claim.target), out.claim.encode())
                                self._publish_known()
                            cmd_pub.put(out.command.encode())
                    elif kind == GBest.KIND:
                        self._on_gbest(key, payload)
                    elif kind == "alive":
                        self._on_peer(key, payload == b"1")
                    else:
                        report = self.drops.decode(key, payload, SensorReport.decode, cfg.limits)
                        if report is not None:
                            core.on_sensors(report)
                if time.monotonic() >= stats_at:
                    s.put(keys.stats_key(keys.ROLE_AGENT, cfg.robot), self.stats().encode())
                    stats_at = time.monotonic() + STATS_PERIOD
            s.put(keys.stats_key(keys.ROLE_AGENT, cfg.robot), self.stats().encode())
            token.undeclare()
            for q in queryables:
                q.undeclare()

    def _decode_gbest(self, key: str, payload: bytes) -> GBest | None:
        return decode_claim(self.drops, key, payload, self.cfg.limits)

    def _on_gbest(self, key: str, payload: bytes) -> None:
        msg = self._decode_gbest(key, payload)
        if msg is not None:
            self.edge.hear(msg)

    def _take_gbest(self, msg: GBest) -> None:
        rejected = self.core.claims_rejected
        self.core.on_gbest(msg)
        if self.core.claims_rejected > rejected and rejected in (0, 1000):
            log.warning("refused a gBest claim from robot %d: %s", msg.robot, self.core.last_rejection)
        self._publish_known()

    def _on_peer(self, key: str, alive: bool) -> None:
        if key == keys.alive_key(keys.ROLE_AGENT, self.cfg.robot):
            return
        if alive:
            self.peers.add(key)
        elif key in self.peers:
            self.peers.discard(key)
            self.peers_lost += 1
            log.warning("peer %s lost", key)

    def _publish_known(self) -> None:
        self._gbest_replies = {keys.gbest_key(t): g.encode() for t, g in self.core.gbest.items()}

    def _answer_gbest(self, query: zenoh.Query) -> None:
        for key, payload in self._gbest_replies.items():
            query.reply(key, payload)


def main(cfg: AgentConfig) -> int:
    AgentNode(cfg).run(Stop().install())
    return 0
