"""The Zenoh runner: drives one node or many (`swarm agent --ids`) in one process.

It owns everything a node must not: the session, one subscription per key
expression (fanned out to every node that registered it), liveliness
subscribers, queryables, tokens, the router link, timers and signals. Samples
from zenoh's threads go into one ordered inbox; the loop feeds them to the
nodes in arrival order, and a node is only ever called with the runner's lock
held (queryables answer from zenoh's threads under the same lock).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from agents.bus import Stop, fetch, session_for
from agents.config import ZenohConfig
from agents.runtime import Alive, Get, Handler, Link, Node, Output, Put, Token, hand_replies

log = logging.getLogger(__name__)

IDLE_WAIT = 0.1  # s wall, longest the loop sleeps without a timer due
LINK_POLL = 0.02  # s wall between checks of the router link

Item = tuple[str, str, str, Any]  # (what, expression, key, payload or alive flag)


class ZenohRunner:
    def __init__(self, nodes: list[Node], zcfg: ZenohConfig, stop: Stop) -> None:
        if not nodes:
            raise ValueError("no nodes to run")
        self.nodes, self.zcfg, self.stop = nodes, zcfg, stop
        self.lock = threading.Lock()
        self.inbox: queue.Queue[Item] = queue.Queue(100_000)
        self.routes: dict[str, list[tuple[Node, Handler]]] = {}
        for n in nodes:
            for expr, handler in n.routes().items():
                self.routes.setdefault(expr, []).append((n, handler))
        self.watchers: dict[str, list[Node]] = {}
        for n in nodes:
            for expr in n.watches():
                self.watchers.setdefault(expr, []).append(n)
        self.tokens: dict[str, Any] = {}
        self.pubs: dict[str, zenoh.Publisher] = {}
        self.linked = True

    def run(self) -> None:
        with session_for(self.zcfg) as s:
            handles: list[Any] = []
            try:
                self._declare(s, handles)
                now = time.monotonic()
                with self.lock:
                    outs = [(n, n.start(now)) for n in self.nodes]
                self._apply_all(s, outs)
                self._loop(s)
            finally:
                with self.lock:
                    outs = [(n, n.stop(time.monotonic())) for n in self.nodes]
                self._apply_all(s, outs, gets=False)
                for t in self.tokens.values():
                    t.undeclare()
                for h in handles:
                    h.undeclare()

    def _declare(self, s: zenoh.Session, handles: list[Any]) -> None:
        for expr in self.routes:
            handles.append(s.declare_subscriber(expr, zenoh.handlers.Callback(self._sample(expr), indirect=False)))
        for expr in self.watchers:
            handles.append(s.liveliness().declare_subscriber(
                expr, zenoh.handlers.Callback(self._alive(expr), indirect=False), history=True))
        for n in self.nodes:
            for expr, answer in n.answers().items():
                handles.append(s.declare_queryable(expr, self._answer(answer)))

    def _sample(self, expr: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            # A full inbox means the loop is stuck; dropping keeps zenoh's thread alive.
            with contextlib.suppress(queue.Full):
                self.inbox.put_nowait(("sample", expr, str(sample.key_expr), sample.payload.to_bytes()))
        return on_sample

    def _alive(self, expr: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            with contextlib.suppress(queue.Full):
                self.inbox.put_nowait(("alive", expr, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))
        return on_sample

    def _answer(self, answer: Callable[[], list[Put]]) -> Callable[[zenoh.Query], None]:
        def on_query(query: zenoh.Query) -> None:
            with self.lock:
                replies = answer()
            for p in replies:
                query.reply(p.key, p.payload)
        return on_query

    def _loop(self, s: zenoh.Session) -> None:
        link_at = 0.0
        while not self.stop and not all(n.finished for n in self.nodes):
            wake = min(n.wake_at() for n in self.nodes)
            wait = min(max(wake - time.monotonic(), 0.0), IDLE_WAIT)
            try:
                item: Item | None = self.inbox.get(timeout=wait)
            except queue.Empty:
                item = None
            outs: list[tuple[Node, list[Output]]] = []
            now = time.monotonic()
            with self.lock:
                # Before a token change too: when the router dies every token vanishes,
                # and a node must know the link went first (PLATFORM.md).
                if now >= link_at or (item is not None and item[0] == "alive"):
                    link_at = now + LINK_POLL
                    outs += self._check_link(s, now)
                if item is not None:
                    outs += self._dispatch(item, now)
                outs += [(n, n.tick(now)) for n in self.nodes if now >= n.wake_at()]
            self._apply_all(s, outs)

    def _dispatch(self, item: Item, now: float) -> list[tuple[Node, list[Output]]]:
        what, expr, key, data = item
        if what == "sample":
            return [(n, h(key, data, now)) for n, h in self.routes[expr]]
        return [(n, n.on_alive(Alive(key, bool(data)), now)) for n in self.watchers[expr]]

    def _check_link(self, s: zenoh.Session, now: float) -> list[tuple[Node, list[Output]]]:
        up = self._link_up(s)
        if up == self.linked:
            return []
        self.linked = up
        log.info("router link %s", "up" if up else "down")
        return [(n, n.on_link(Link(up), now)) for n in self.nodes]

    def _link_up(self, s: zenoh.Session) -> bool:
        info = s.info
        return bool(list(info.routers_zid())) or (self.zcfg.mode == "peer" and bool(list(info.peers_zid())))

    def _apply_all(self, s: zenoh.Session, outs: list[tuple[Node, list[Output]]], gets: bool = True) -> None:
        """Carry out the outputs; gets asked by several nodes are made once, each reply
        handed to the nodes it is for (agents.runtime.hand_replies)."""
        while outs:
            asked: dict[str, list[tuple[Node, Get]]] = {}
            for node, out in outs:
                for o in out:
                    if isinstance(o, Put):
                        self._put(s, o)
                    elif isinstance(o, Token):
                        self._token(s, o)
                    elif isinstance(o, Get) and gets:
                        asked.setdefault(o.selector, []).append((node, o))
            outs = []
            for selector, askers in asked.items():
                replies = fetch(s, selector, max(g.timeout for _, g in askers))
                now = time.monotonic()
                with self.lock:
                    outs += hand_replies(selector, askers, replies, now)

    def _put(self, s: zenoh.Session, p: Put) -> None:
        pub = self.pubs.get(p.key)
        if pub is None:
            pub = self.pubs[p.key] = s.declare_publisher(p.key, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(p.payload)

    def _token(self, s: zenoh.Session, t: Token) -> None:
        if t.alive and t.key not in self.tokens:
            self.tokens[t.key] = s.liveliness().declare_token(t.key)
        elif not t.alive and t.key in self.tokens:
            self.tokens.pop(t.key).undeclare()
