"""The in-memory bus: the same nodes as over Zenoh, in one process, deterministic.

Puts go into one FIFO and reach every node whose route matches, in the order
the nodes were given; so a claim put before a command reaches every agent
before the frame that command led to, as through the router. Tokens become
`Alive` events in the same FIFO; gets are answered at once by every node's
queryables, once per selector for nodes that ask together. Time is virtual: it
jumps to the next timer when the bus is quiet, so a silent node (a frozen agent)
times out as it would, in no wall time at all; and it moves on with a `clock` (a
lockstep world's simulated time) while messages flow, as wall time passes over
Zenoh, so timers fall due mid-run (a vanished token is judged LOSS_CONFIRM after
it went, not at the run's end). Loss and delay of gBest claims are the agents'
own edges' (agents/sharing.py), seeded, as in every mode.

A world and the group of agents hosted with it (world/local.py) put a step's sensor
reports and answer a frame with commands as one item each (`Reports`, `Commands`),
not a put per robot: in the FIFO where those puts would be, delivered as they would
be (a tap hears each one, claims reach their hearers), handed to the receiver whole;
or, when that could differ (a node frozen or killed, a command the world would treat
apart), put one by one at the head of the FIFO.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import cast

from agents.messages import WheelCommand
from agents.messages.codec import HANDED
from agents.runtime import (
    NEVER,
    Alive,
    Commands,
    Get,
    Handler,
    Link,
    Node,
    Output,
    Put,
    Reports,
    Token,
    hand_replies,
    matches,
)

# key, payload, now: where a recorder or a test listens to every put
Tap = Callable[[str, bytes, float], None]


class MemoryBus:
    def __init__(self, nodes: list[Node], tap: Tap | None = None, clock: Callable[[], float] | None = None) -> None:
        self.nodes = list(nodes)
        self.tap = tap
        self.now = 0.0
        # What `clock` gains is added to the bus's time (a difference, so timeouts the
        # bus jumped over are not taken back).
        self.clock = clock
        self._clock_at = clock() if clock is not None else 0.0
        self.queue: deque[tuple[Node | None, Put | Alive | Reports | Commands]] = deque()
        self.tokens: set[str] = set()
        self.puts = 0
        self.batches = {"whole": 0, "one_by_one": 0}  # Reports and Commands, by how they went
        self.dead: set[int] = set()  # ids of nodes that no longer run (killed or frozen)
        self._owned: dict[int, set[str]] = {}  # node id -> the tokens it declared
        self._handlers: dict[str, list[tuple[Node, Handler]]] = {}  # concrete key -> who hears it
        # Routes indexed once: concrete expressions by key, the few wildcard ones (a
        # process's claim subscriber, the world's commands) scanned, so finding who
        # hears a new key costs no scan of every node.
        self._exact: dict[str, list[tuple[int, Node, Handler]]] = {}
        self._wild: list[tuple[int, str, Node, Handler]] = []
        for rank, (n, expr, h) in enumerate((m, e, h) for m in self.nodes for e, h in m.routes().items()):
            if "*" in expr:
                self._wild.append((rank, expr, n, h))
            else:
                self._exact.setdefault(expr, []).append((rank, n, h))
        self._watch = [(n, ws) for n in self.nodes if (ws := n.watches())]
        self._answers = [(n, list(n.answers().items())) for n in self.nodes]

    # --- driving ------------------------------------------------------------------
    def run(self, until: Callable[[], bool] | None = None) -> None:
        """Start every node, then deliver until every node is finished (or `until`)."""
        # Started together, so their gets are made once per selector (as one process's
        # nodes share one get over Zenoh) and not answered by every node for every node.
        self._apply_many([(n, n.start(self.now)) for n in self.nodes])
        self.pump(until)

    def pump(self, until: Callable[[], bool] | None = None) -> None:
        """Deliver and fire timers until `until()` holds; without one, until every node
        is finished (or nothing will ever happen again), then stop them all."""
        while not (until() if until else (not self.queue and all(n.finished for n in self._live()))):
            if self.queue:
                if self._deliver(*self.queue.popleft()) is not False and self.clock is not None \
                        and (gain := self.clock() - self._clock_at) > 0:
                    self.now += gain
                    self._clock_at += gain
                    self._fire()
                continue
            wake = min((n.wake_at() for n in self._live()), default=NEVER)
            if wake == NEVER:
                break  # nothing will ever happen again
            self.now = max(self.now, wake)
            self._fire()
        if until is not None:
            return
        for n in self._live():
            self._apply(n, n.stop(self.now))
        while self.queue:
            self._deliver(*self.queue.popleft())

    def _fire(self) -> None:
        for n in self._live():
            if n.wake_at() <= self.now:
                self._apply(n, n.tick(self.now))

    # --- faults a test can cause --------------------------------------------------
    def kill(self, node: Node) -> None:
        """The node's process dies: it stops hearing, and its tokens vanish."""
        self.dead.add(id(node))
        for key in sorted(self.tokens_of(node)):
            self._apply(node, [Token(key, False)], force=True)

    def freeze(self, node: Node) -> None:
        """The node stops answering, its tokens stay (SIGSTOP)."""
        self.dead.add(id(node))

    def thaw(self, node: Node) -> None:
        """A frozen node runs again (SIGCONT), from where it stopped."""
        self.dead.discard(id(node))

    def link(self, up: bool) -> None:
        """The router goes (every token looks deleted to everybody) or comes back."""
        for n in self._live():
            self._apply(n, n.on_link(Link(up), self.now))
        if not up:
            for key in sorted(self.tokens):
                self.queue.append((None, Alive(key, False)))
        else:
            for key in sorted(self.tokens):
                self.queue.append((None, Alive(key, True)))

    def inject(self, key: str, payload: bytes) -> None:
        """A put from outside the nodes (a test, a forger)."""
        self.queue.append((None, Put(key, payload)))

    def tokens_of(self, node: Node) -> set[str]:
        return set(self._owned.get(id(node), set()))

    # --- internals ----------------------------------------------------------------
    def _live(self) -> list[Node]:
        return [n for n in self.nodes if id(n) not in self.dead]

    def _apply(self, node: Node, outs: list[Output], force: bool = False) -> None:
        self._apply_many([(node, outs)], force)

    def _apply_many(self, batch: list[tuple[Node, list[Output]]], force: bool = False) -> None:
        """Carry out nodes' outputs in order; their gets are answered after the round's
        puts and tokens, once per selector for every node that asked it."""
        if len(batch) == 1 and all(type(o) in _QUEUED for o in batch[0][1]):  # the common case: puts only
            node, outs = batch[0]
            if force or id(node) not in self.dead:
                self.queue.extend((node, cast(Put, o)) for o in outs)
            return
        while batch:
            asked: dict[str, list[tuple[Node, Get]]] = {}
            for node, outs in batch:
                if id(node) in self.dead and not force:
                    continue
                for o in outs:
                    if isinstance(o, Put | Reports | Commands):
                        self.queue.append((node, o))
                    elif isinstance(o, Token):
                        self._token(node, o)
                    elif isinstance(o, Get):
                        asked.setdefault(o.selector, []).append((node, o))
            batch, force = [], False
            for selector, askers in asked.items():
                batch += hand_replies(selector, askers, self._answer(selector), self.now)

    def _token(self, node: Node, o: Token) -> None:
        owned = self._owned.setdefault(id(node), set())
        if o.alive and o.key not in self.tokens:
            self.tokens.add(o.key)
            owned.add(o.key)
            self.queue.append((node, Alive(o.key, True)))
        elif not o.alive and o.key in self.tokens:
            self.tokens.discard(o.key)
            owned.discard(o.key)
            self.queue.append((node, Alive(o.key, False)))

    def _answer(self, selector: str) -> list[tuple[str, bytes]]:
        return [(p.key, p.payload) for n, answers in self._answers if id(n) not in self.dead
                for expr, answer in answers if matches(selector, expr) for p in answer()]

    def _hearers(self, key: str) -> list[tuple[Node, Handler]]:
        hs = self._handlers.get(key)
        if hs is None:
            found = self._exact.get(key, []) + [(r, n, h) for r, e, n, h in self._wild if matches(e, key)]
            found.sort(key=lambda t: t[0])  # in the order the nodes were given
            hs = self._handlers[key] = [(n, h) for _, n, h in found]
        return hs

    def _deliver(self, sender: Node | None, item: Put | Alive | Reports | Commands) -> bool | None:
        """False when nothing was delivered (a batch whose puts all came from dead nodes)."""
        if type(item) is not Put:  # the common case first: a put, never subclassed
            if isinstance(item, Alive):
                for n, watches in self._watch:
                    if id(n) not in self.dead and any(matches(expr, item.key) for expr in watches):
                        self._apply(n, n.on_alive(item, self.now))
                return None
            return self._deliver_batch(sender, cast(Reports | Commands, item))
        self.puts += 1
        if self.tap is not None:
            self.tap(item.key, item.payload, self.now)
        if item.msg is not None:  # the receivers' decode takes the message, not the bytes
            HANDED.payload, HANDED.msg = item.payload, item.msg
        dead, key, payload, now, queue = self.dead, item.key, item.payload, self.now, self.queue
        for n, h in self._hearers(key):
            if id(n) not in dead and (outs := h(key, payload, now)):
                # Most handlers put nothing (a report, a command taken) or one command
                if len(outs) == 1 and type(outs[0]) in _QUEUED:
                    queue.append((n, cast(Put, outs[0])))
                else:
                    self._apply(n, outs)
        return None

    def _deliver_batch(self, sender: Node | None, item: Reports | Commands) -> bool | None:
        """A step's reports or a frame's commands handed whole, each put tapped (and a
        claim delivered) in its place; else put one by one, first in the FIFO."""
        # A frozen agent must not take its report nor send its command; and time the
        # clock gained unseen (a step after a lockstep timeout) passes after the first put.
        apart = bool(self.dead) or (self.clock is not None and self.clock() > self._clock_at)
        if isinstance(item, Reports):
            if apart:
                return self._one_by_one([(sender, p) for p in item.puts()])
            self.batches["whole"] += 1
            self.puts += len(item.keys)
            if self.tap is not None:
                for p in item.puts():
                    self.tap(p.key, p.payload, self.now)
            item.to(item)
            return None
        if apart or not item.to.takes_whole(item):  # a dead sender's put is dropped here
            return self._one_by_one([(n, p) for n, p in item.puts() if id(n) not in self.dead])
        self.batches["whole"] += 1
        if self.tap is None:
            self.puts += len(item.keys)
            for i, p in item.claims.items():
                self._deliver(item.senders[i], p)
        else:
            for n, p in item.puts():
                if type(p.msg) is WheelCommand:  # the world's, taken below
                    self.puts += 1
                    self.tap(p.key, p.payload, self.now)
                else:
                    self._deliver(n, p)
        self._apply(item.to, item.to.take_commands(item, self.now))
        return None

    def _one_by_one(self, puts: list[tuple[Node | None, Put]]) -> bool | None:
        """The puts a batch stands for, the first delivered now (as it would have been)."""
        self.batches["one_by_one"] += 1
        if not puts:
            return False
        self.queue.extendleft(reversed(puts))
        return self._deliver(*self.queue.popleft())


_QUEUED = (Put, Reports, Commands)  # what a node's outputs put in the FIFO
