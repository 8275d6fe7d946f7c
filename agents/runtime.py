"""What a node is, without any transport: typed inputs in, typed outputs out.

A node (agent, world, ...) never touches Zenoh, a serial port or a clock. A
runner feeds it `(key, payload, now)` samples through the handlers it
registered per key expression, liveliness changes as `Alive` events, replies
to the gets it asked for, and `tick(now)` at the time it asked to be woken;
it carries out the `Put`s, `Token`s and `Get`s the node returns. Two runners
exist: agents/zrunner.py (Zenoh, one or many nodes per process) and
agents/membus.py (in memory, deterministic). The pattern is h11's and
aioquic's (STYLE.md lesson 13).
"""

from __future__ import annotations

import gc
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from agents.const import STEP_TOGETHER_MIN
from agents.messages import BadMessage, Limits, SensorReport, WheelCommand

log = logging.getLogger(__name__)
M = TypeVar("M")


@dataclass(frozen=True)
class Put:
    key: str
    payload: bytes
    # The typed message `payload` encodes, for a receiver in the same process: the
    # in-memory bus hands it over (agents/membus.py) so the receiver's decode need not
    # parse the bytes. Transports send `payload` only; equality ignores it.
    msg: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Token:
    """Declare (alive=True) or undeclare a liveliness token."""

    key: str
    alive: bool


@dataclass(frozen=True)
class Get:
    """Ask every queryable on `selector`; replies come back through `Node.on_reply`,
    then `Node.on_reply_done` once the get is over (after `timeout` s at most).
    `mine`: only the reply on this key is the node's; a runner making one get for
    the nodes of a process hands each only its own instead of every reply."""

    selector: str
    timeout: float
    mine: str = ""


@dataclass(frozen=True)
class Alive:
    """A liveliness token on `key` appeared (alive) or vanished."""

    key: str
    alive: bool


@dataclass(frozen=True)
class Link:
    """Whether the runner still reaches a router (or, as a peer, anybody)."""

    up: bool


class Node(Protocol):
    """What every runner drives. `now` is seconds on the runner's clock."""

    def routes(self) -> dict[str, Handler]:
        """Key expression -> handler for the samples a node subscribes to."""
        ...

    def watches(self) -> list[str]:
        """Liveliness key expressions whose changes the node is told of (`on_alive`)."""
        ...

    def answers(self) -> dict[str, Callable[[], list[Put]]]:
        """Queryable key expression -> the replies a get on it receives now."""
        ...

    def start(self, now: float) -> list[Output]: ...

    def on_alive(self, event: Alive, now: float) -> list[Output]: ...

    def on_link(self, event: Link, now: float) -> list[Output]: ...

    def on_reply(self, selector: str, key: str, payload: bytes, now: float) -> None: ...

    def on_reply_done(self, selector: str, now: float) -> list[Output]: ...

    def wake_at(self) -> float:
        """When the node wants `tick` next (NEVER for no timer)."""
        ...

    def tick(self, now: float) -> list[Output]: ...

    @property
    def finished(self) -> bool: ...

    def stop(self, now: float) -> list[Output]:
        """The last outputs on the way out (final stats, tokens undeclared)."""
        ...


class Reports:
    """Step k's sensor reports of every robot as columns, put by a world whose agents are
    hosted together in its process (world/local.py wires `to`, the group's intake): the
    in-memory bus hands them to `to` whole, or, when it cannot (a node frozen or killed),
    puts them one by one (`puts`), report i `SensorReport(i, bits[i], reflex[i], seq[i],
    stamp)` on keys[i]. Never made over Zenoh."""

    __slots__ = ("bits", "keys", "reflex", "seq", "stamp", "to")

    def __init__(self, keys: list[str], bits: list[int], reflex: list[bool], seq: list[int], stamp: float,
                 to: Callable[[Reports], None]) -> None:
        self.keys, self.bits, self.reflex, self.seq, self.stamp, self.to = keys, bits, reflex, seq, stamp, to

    def puts(self) -> list[Put]:
        reports = map(SensorReport, range(len(self.keys)), self.bits, self.reflex, self.seq,
                      [self.stamp] * len(self.keys))
        return [Put(k, r.encode(), r) for k, r in zip(self.keys, reports, strict=True)]


class Taker(Node, Protocol):
    """Who takes a group's `Commands` whole (world/core.py)."""

    def takes_whole(self, c: Commands) -> bool:
        """Whether taking them at once does what taking them one by one would."""
        ...

    def take_commands(self, c: Commands, now: float) -> list[Output]: ...


class Commands:
    """A hosted group's answers to frame `seq` as columns (agents/together.py), for a world
    in its process (`to`, wired by world/local.py): member i's claim if it made one
    (`claims[i]`, a put), then its command `WheelCommand(robots[i], seq, left[i],
    right[i])` on keys[i], sent by senders[i]. The in-memory bus delivers the claims and
    hands the commands whole when `to.takes_whole`, else puts each in turn (`puts`).
    Never made over Zenoh."""

    __slots__ = ("claims", "keys", "left", "right", "robots", "senders", "seq", "to")

    def __init__(self, senders: Sequence[Node], keys: list[str], robots: list[int], seq: int, left: list[float],
                 right: list[float], claims: dict[int, Put], to: Taker) -> None:
        self.senders, self.keys, self.robots, self.seq = senders, keys, robots, seq
        self.left, self.right, self.claims, self.to = left, right, claims, to

    def puts(self) -> list[tuple[Node, Put]]:
        out: list[tuple[Node, Put]] = []
        claims, seq = self.claims, self.seq
        for i, (node, key, robot, left, right) in enumerate(zip(self.senders, self.keys, self.robots, self.left,
                                                                self.right, strict=True)):
            if i in claims:
                out.append((node, claims[i]))
            cmd = WheelCommand(robot, seq, left, right)
            out.append((node, Put(key, cmd.encode(), cmd)))
        return out


Output = Put | Token | Get | Reports | Commands
Handler = Callable[[str, bytes, float], list[Output]]
NEVER = math.inf


def matches(expr: str, key: str) -> bool:
    """Whether a concrete key falls under a key expression with `*` (one chunk)
    and a trailing `**` (any chunks), the only wildcards the key space uses."""
    e, k = expr.split("/"), key.split("/")
    if e and e[-1] == "**":
        return len(k) >= len(e) - 1 and all(a in ("*", b) for a, b in zip(e[:-1], k, strict=False))
    return len(e) == len(k) and all(a in ("*", b) for a, b in zip(e, k, strict=True))


class NodeBase:
    """Defaults for the parts of `Node` a node does not use."""

    def routes(self) -> dict[str, Handler]:
        return {}

    def watches(self) -> list[str]:
        return []

    def answers(self) -> dict[str, Callable[[], list[Put]]]:
        return {}

    def start(self, now: float) -> list[Output]:
        return []

    def on_alive(self, event: Alive, now: float) -> list[Output]:
        return []

    def on_link(self, event: Link, now: float) -> list[Output]:
        return []

    def on_reply(self, selector: str, key: str, payload: bytes, now: float) -> None:
        return None

    def on_reply_done(self, selector: str, now: float) -> list[Output]:
        return []

    def wake_at(self) -> float:
        return NEVER

    def tick(self, now: float) -> list[Output]:
        return []

    @property
    def finished(self) -> bool:
        return False

    def stop(self, now: float) -> list[Output]:
        return []


GC_YOUNG = 100_000  # allocations between young-generation collections (Python's default: 700)


@contextmanager
def calm_gc(robots: int) -> Iterator[None]:
    """While a process steps many agents: the nodes, arenas and histories built so
    far are set aside from the cyclic collector (collected once, then gc.freeze) and
    young objects are collected less often. A step makes and drops a few objects per
    robot, nearly all freed by reference counting, and each collection also walked
    the long-lived heap: a third of a 5000-robot in-process step (docs/benchmarks.md
    "Scale"). Below STEP_TOGETHER_MIN robots it is not worth the first collection."""
    if robots < STEP_TOGETHER_MIN:
        yield
        return
    old = gc.get_threshold()
    gc.collect()
    gc.freeze()
    gc.set_threshold(GC_YOUNG, *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)
        gc.unfreeze()


@dataclass
class Drops:
    """Messages dropped per key, each key's first reason logged once."""

    counts: dict[str, int] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)

    def add(self, key: str, reason: str) -> None:
        if key not in self.counts:
            self.reasons[key] = reason
            log.warning("dropping message on %s: %s (logged once per key)", key, reason)
        self.counts[key] = self.counts.get(key, 0) + 1

    def decode(self, key: str, payload: bytes, decoder: Callable[[bytes, Limits | None], M],
               limits: Limits | None) -> M | None:
        try:
            return decoder(payload, limits)
        except BadMessage as exc:
            self.add(key, str(exc))
            return None


def hand_replies(selector: str, askers: list[tuple[Node, Get]], replies: list[tuple[str, bytes]],
                 now: float) -> list[tuple[Node, list[Output]]]:
    """One get's replies to every node that asked it (one get serves a process's
    nodes): each reply to the nodes that want every reply and to those whose `mine`
    it is, in reply order; then each asker's `on_reply_done`, in asking order."""
    everyone = [n for n, g in askers if not g.mine]
    own: dict[str, list[Node]] = {}
    for n, g in askers:
        if g.mine:
            own.setdefault(g.mine, []).append(n)
    for key, payload in replies:
        for n in own.get(key, ()):
            n.on_reply(selector, key, payload, now)
        for n in everyone:
            n.on_reply(selector, key, payload, now)
    return [(n, n.on_reply_done(selector, now)) for n, _ in askers]
