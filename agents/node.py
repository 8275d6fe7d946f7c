"""One robot's agent as an I/O-free node: samples in, puts out (agents/runtime.py).

Reads the frame, its own sensor report and every gBest claim; answers each
frame with one wheel command; puts a gBest claim (before the command) when its
pBest beats the best it knows; answers gets on its own `known` key with the
gBest it holds, so a late joiner can catch up without anyone owning gBest.
The same object runs alone in a process, hosted by the hundred
(`swarm agent --ids`), and in the in-process mode.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeVar

from agents import keys
from agents.agent import AgentCore, Outbox
from agents.config import AgentConfig
from agents.const import GBEST_FETCH_TIMEOUT, STATS_PERIOD
from agents.inbox import ClaimBatch
from agents.messages import BadMessage, Frame, GBest, Limits, RunEnd, SensorReport, Stats
from agents.runtime import NEVER, Alive, Drops, Get, Handler, NodeBase, Output, Put, Token
from agents.sharing import Edge
from agents.sight import SharedSight

if TYPE_CHECKING:
    from agents.together import StepGroup

log = logging.getLogger(__name__)

# Every agent's stats figures, alone or hosted (the edge adds its gbest_* ones).
AGENT_FIGURES = ("steps", "stale_frames", "replayed_frames", "generation", "gbest_at_join", "peers_alive",
                 "peers_lost", "claims_rejected")
STATS_OWN = keys.stats_key(keys.ROLE_AGENT, "*")  # one get serves every agent of a process
# The last payload of each kind decoded in this process, so a host's hundred agents
# decode a frame or a claim once: every runner hands them the same bytes object.
_LAST: dict[type, tuple[bytes, Limits, object]] = {}
M = TypeVar("M", Frame, GBest)


def decode_shared(drops: Drops, key: str, payload: bytes, kind: type[M], limits: Limits) -> M | None:
    """`kind.decode(payload, limits)`, once per payload object however many agents ask;
    a bad one is counted in each asker's drops."""
    last = _LAST.get(kind)
    if last is None or last[0] is not payload or (last[1] is not limits and last[1] != limits):
        try:
            got: object = kind.decode(payload, limits)
        except BadMessage as exc:
            got = exc
        last = _LAST[kind] = (payload, limits, got)
    if isinstance(last[2], BadMessage):
        drops.add(key, str(last[2]))
        return None
    assert isinstance(last[2], kind)
    return last[2]


def decode_claim(drops: Drops, key: str, payload: bytes, limits: Limits) -> GBest | None:
    """A gBest claim from the bus, or None (counted) if bad or on another target's key."""
    msg = decode_shared(drops, key, payload, GBest, limits)
    if msg is not None and keys.gbest_key(msg.target) != key:
        drops.add(key, f"claim for target {msg.target} on the wrong key")
        return None
    return msg


@dataclass
class Peers:
    """The agents' liveliness tokens as one process hears them: one watcher per
    process instead of every hosted agent hearing every token."""

    alive: set[str] = field(default_factory=set)
    lost: dict[str, int] = field(default_factory=dict)  # token -> times lost while watched

    def count(self, own: str) -> tuple[int, int]:
        """(peers alive, peers lost) as the agent whose token is `own` sees them."""
        return len(self.alive) - (own in self.alive), sum(self.lost.values()) - self.lost.get(own, 0)


class AgentNode(NodeBase):
    def __init__(self, cfg: AgentConfig, stay: bool = False, shared: Drops | None = None,
                 sight: SharedSight | None = None, batch: ClaimBatch | None = None,
                 members: int = 0, peers: Peers | None = None, watch: bool = True) -> None:
        """`shared`: a host's one Drops, reported by its first agent (so sums stay true);
        `sight`: the frame view a host's agents share (agents/sight.py); `batch`: their one
        claim inbox, filled by the agent given `members` (how many agents share it), the
        only one of them that subscribes to claims; `peers`: their one view of who is
        alive, kept by the agent given `watch`."""
        self.cfg = cfg
        self.robot = cfg.robot
        self.core = AgentCore(cfg, sight=sight)
        self.edge = Edge(cfg.sharing, cfg.robot, cfg.limits.robots, cfg.seed, batch)  # topology and faults
        self.members = members
        self.drops = shared if shared is not None else Drops()
        self.report_drops = shared is None
        self.name = f"{keys.ROLE_AGENT}/{cfg.robot}"
        self.stay = stay  # keep running after the world announces the end of the run
        self.generation = 1  # how many agents for this robot have run, as the swarm remembers it
        self.gbest_at_join = 0
        self.peers = peers if peers is not None else Peers()
        self.watch = watch
        self.group: StepGroup | None = None  # the process's agents answering frames together (agents/host.py)
        self.replayed = 0
        self.last = (-1, -1, float("-inf"))  # (epoch, seq, stamp) of the newest frame taken
        self.votes: dict[tuple[int, int], GBest] = {}  # (answering robot, target) -> its claim
        self.joining = {keys.KNOWN_ALL, STATS_OWN}
        self.stats_at = NEVER
        self.ended = False

    # --- the node interface -------------------------------------------------------
    def routes(self) -> dict[str, Handler]:
        routes: dict[str, Handler] = {keys.FRAME: self._frame, keys.sensors_key(self.robot): self._sensors,
                                      keys.END: self._end}
        if self.edge.batch is None or self.members:
            routes[keys.GBEST_ALL] = self._gbest
        return routes

    def watches(self) -> list[str]:
        return [keys.ALIVE_AGENTS] if self.watch else []

    def answers(self) -> dict[str, Callable[[], list[Put]]]:
        # Replies on our own keys, not the query's (a wildcard the router's access
        # control would refuse a reply on), one per target: one vote per robot.
        return {keys.known_key(self.robot): self.known,
                keys.stats_key(keys.ROLE_AGENT, self.robot): lambda: [self._stats_put()]}

    def start(self, now: float) -> list[Output]:
        # Of the stats replies only our own robot's is ours (the generation before us).
        return [Get(keys.KNOWN_ALL, GBEST_FETCH_TIMEOUT),
                Get(STATS_OWN, GBEST_FETCH_TIMEOUT, keys.stats_key(keys.ROLE_AGENT, self.robot))]

    def on_reply(self, selector: str, key: str, payload: bytes, now: float) -> None:
        if selector == keys.KNOWN_ALL:
            try:
                voter = keys.last_int(key)
            except ValueError:
                self.drops.add(key, "not a robot's known key")
                return
            claim = decode_shared(self.drops, key, payload, GBest, self.cfg.limits)
            if claim is not None and voter != self.robot:
                self.votes.setdefault((voter, claim.target), claim)  # a second answer is no second vote
        elif selector == STATS_OWN and key == keys.stats_key(keys.ROLE_AGENT, self.robot):
            earlier = self.drops.decode(key, payload, Stats.decode, None)
            if earlier is not None:
                self.generation = max(self.generation, int(earlier.figures.get("generation", 0)) + 1)

    def on_reply_done(self, selector: str, now: float) -> list[Output]:
        self.joining.discard(selector)
        if selector == keys.KNOWN_ALL:
            self.core.adopt(list(self.votes.values()))
            self.gbest_at_join = len(self.core.gbest)
            if self.core.gbest:
                log.info("robot %d joined with gBest %s", self.robot, list(self.core.gbest.values()))
        if self.joining:
            return []
        self.stats_at = now + STATS_PERIOD
        return [Token(keys.alive_key(keys.ROLE_AGENT, self.robot), True)]

    def on_alive(self, event: Alive, now: float) -> list[Output]:
        if self.ended:
            return []  # once the run is over, peers leaving are no loss
        peers = self.peers
        if event.alive:
            peers.alive.add(event.key)
        elif event.key in peers.alive:
            peers.alive.discard(event.key)
            peers.lost[event.key] = peers.lost.get(event.key, 0) + 1
            if event.key != keys.alive_key(keys.ROLE_AGENT, self.robot):
                log.warning("peer %s lost", event.key)
        return []

    def wake_at(self) -> float:
        return self.stats_at

    def tick(self, now: float) -> list[Output]:
        self.stats_at = now + STATS_PERIOD
        return [self._stats_put()]

    @property
    def finished(self) -> bool:
        return self.ended and not self.stay

    def stop(self, now: float) -> list[Output]:
        return [self._stats_put(), Token(keys.alive_key(keys.ROLE_AGENT, self.robot), False)]

    # --- handlers -----------------------------------------------------------------
    def _frame(self, key: str, payload: bytes, now: float) -> list[Output]:
        if self.group is not None:
            return self.group.frame(self, key, payload)
        frame = self.accept(key, payload)
        return [] if frame is None else self.answer(self.core.on_frame(frame))

    def accept(self, key: str, payload: bytes) -> Frame | None:
        """The frame if it is one to answer, with the claims due by it taken."""
        frame = decode_shared(self.drops, key, payload, Frame, self.cfg.limits)
        if frame is None:
            return None
        if not frame.advances(*self.last):
            self.replayed += 1  # a replay (or a duplicate): answering it would act twice
            self.drops.add(key, "frame does not advance on the last one (a replay?)")
            return None
        if frame.epoch != self.last[0] and self.last[0] >= 0:
            self.edge.new_epoch(frame.epoch)  # the pose source restarted: its steps count afresh
        self.last = (frame.epoch, frame.seq, frame.stamp)
        ready = self.edge.deliver_batch(frame)
        if ready is None:
            for claim in self.edge.deliver(frame):
                self._take(claim)
        elif not self.core.on_batch(ready):
            for claim in ready.others(self.robot):
                self._take(claim)
        return frame

    def answer(self, out: Outbox) -> list[Output]:
        puts: list[Output] = []
        if out.claim is not None:
            # Before the command: the world's next frame then follows it on every link.
            puts.append(Put(keys.gbest_key(out.claim.target), out.claim.encode()))
        puts.append(Put(keys.cmd_key(self.robot), out.command.encode(), out.command))
        return puts

    def _sensors(self, key: str, payload: bytes, now: float) -> list[Output]:
        report = self.drops.decode(key, payload, SensorReport.decode, self.cfg.limits)
        if report is not None:
            if report.robot != self.robot:
                self.drops.add(key, f"report for robot {report.robot} on the wrong key")
            else:
                self.core.on_sensors(report)
        return []

    def _gbest(self, key: str, payload: bytes, now: float) -> list[Output]:
        msg = decode_claim(self.drops, key, payload, self.cfg.limits)
        if msg is None:
            for _ in range(self.members - 1):  # each sharing agent would have counted it
                decode_claim(self.drops, key, payload, self.cfg.limits)
        elif self.edge.batch is not None:
            self.edge.batch.hear(msg)
        else:
            self.edge.hear(msg)
        return []

    def _end(self, key: str, payload: bytes, now: float) -> list[Output]:
        end = self.drops.decode(key, payload, RunEnd.decode, None)
        if end is not None:
            self.ended = True
            log.info("robot %d: the run ended (%s)%s", self.robot, end.reason, "; staying" if self.stay else "")
        return []

    def _take(self, msg: GBest) -> None:
        rejected = self.core.claims_rejected
        self.core.on_gbest(msg)
        if self.core.claims_rejected > rejected and rejected in (0, 1000):
            log.warning("refused a gBest claim from robot %d: %s", msg.robot, self.core.last_rejection)

    # --- what others ask ----------------------------------------------------------
    def known(self) -> list[Put]:
        return [Put(keys.known_key(self.robot), g.encode()) for _, g in sorted(self.core.gbest.items())]

    def stats(self) -> Stats:
        core = self.core
        alive, lost = self.peers.count(keys.alive_key(keys.ROLE_AGENT, self.robot))
        figures = {"steps": core.steps, "stale_frames": core.stale_frames, "replayed_frames": self.replayed,
                   "generation": self.generation, "gbest_at_join": self.gbest_at_join,
                   "peers_alive": alive, "peers_lost": lost,
                   "claims_rejected": core.claims_rejected, **self.edge.figures()}
        return Stats(self.name, dict(self.drops.counts) if self.report_drops else {},
                     {k: float(v) for k, v in figures.items()})

    def _stats_put(self) -> Put:
        return Put(keys.stats_key(keys.ROLE_AGENT, self.robot), self.stats().encode())
