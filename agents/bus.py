"""Zenoh plumbing shared by every process: sessions, an ordered inbox, drop counts.

All subscriptions of a process feed one queue from zenoh's receive thread
(`indirect=False`), so messages keep the order in which they arrived; the
process's own loop then decodes and acts. That order is what makes lockstep
runs reproducible: a gBest claim sent before a command reaches every agent
before the frame that command led to.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from agents.config import ZenohConfig
from agents.const import (
    AUTH_CONNECT_TIMEOUT_MS,
    JOIN_ATTEMPTS,
    JOIN_BACKOFF_FIRST,
    MAX_MESSAGE_SIZE,
    ROUTER_ACCEPT_PENDING,
    ROUTER_ACCEPT_TIMEOUT_MS,
)
from agents.runtime import Drops

__all__ = ["Drops", "Inbox", "Stop", "fetch", "open_session", "session_for", "size_filter",
           "zenoh_config"]  # Drops: its old home

log = logging.getLogger(__name__)


def zenoh_config(cfg: ZenohConfig) -> zenoh.Config:
    conf = zenoh.Config.from_file(cfg.config_file) if cfg.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false" if cfg.mode == "client" else "true")
    # A config file's endpoints stand unless the command line names others.
    if cfg.connect or not cfg.config_file:
        conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if cfg.listen or not cfg.config_file:
        conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    if cfg.user:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(cfg.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(cfg.password))
        # A peer refused by the router otherwise opens without error and sits with no
        # links (PLATFORM.md); with credentials we want a loud failure instead.
        conf.insert_json5("connect/exit_on_failure", "true")
        conf.insert_json5("connect/timeout_ms", json.dumps(AUTH_CONNECT_TIMEOUT_MS))
    # Every process drops oversized payloads, whatever its router allows.
    conf.insert_json5("low_pass_filter", json.dumps(size_filter()))
    conf.insert_json5("transport/link/rx/max_message_size", json.dumps(MAX_MESSAGE_SIZE))
    if cfg.mode == "router":  # as swarm.secure writes them, for routers run without its config too
        conf.insert_json5("transport/unicast/accept_timeout", json.dumps(ROUTER_ACCEPT_TIMEOUT_MS))
        conf.insert_json5("transport/unicast/accept_pending", json.dumps(ROUTER_ACCEPT_PENDING))
    if cfg.root_ca:
        conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(cfg.root_ca))
    return conf


def size_filter() -> list[dict[str, Any]]:
    """zenoh's low_pass_filter dropping every message above MAX_MESSAGE_SIZE, both ways.
    It, not transport.link.rx.max_message_size, is what drops them: with only the
    latter, 9 of 10 3 MB puts still got through (zenoh 1.10.2, measured)."""
    return [{"id": "max-message-size", "flows": ["ingress", "egress"],
             "messages": ["put", "delete", "query", "reply"], "key_exprs": ["**"], "size_limit": MAX_MESSAGE_SIZE}]


def open_session(cfg: ZenohConfig) -> zenoh.Session:
    """With credentials, a refused login is retried with backoff (JOIN_ATTEMPTS): zenoh
    gives the same timeout for a full pending-login queue as for a wrong password."""
    attempts = JOIN_ATTEMPTS if cfg.user else 1
    for attempt in range(attempts):
        try:
            return zenoh.open(zenoh_config(cfg))
        except zenoh.ZError as exc:
            if attempt + 1 == attempts:
                raise
            pause = JOIN_BACKOFF_FIRST * 2**attempt
            log.warning("login as %s failed (%s); retrying in %.2f s", cfg.user, exc, pause)
            time.sleep(pause)
    raise AssertionError("unreachable")


class Inbox:
    """One ordered queue of (key, payload, kind) for every subscription of a process."""

    def __init__(self, maxsize: int = 100_000) -> None:
        self.queue: queue.Queue[tuple[str, bytes, str]] = queue.Queue(maxsize)
        self._subs: list[Any] = []

    def subscribe(self, session: zenoh.Session, key: str, kind: str) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            # A full queue means the process loop is stuck; dropping keeps zenoh's thread alive.
            with contextlib.suppress(queue.Full):
                self.queue.put_nowait((str(sample.key_expr), sample.payload.to_bytes(), kind))

        self._subs.append(session.declare_subscriber(key, zenoh.handlers.Callback(on_sample, indirect=False)))

    def liveliness(self, session: zenoh.Session, key: str, kind: str) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            alive = b"1" if sample.kind == zenoh.SampleKind.PUT else b"0"
            self.queue.put_nowait((str(sample.key_expr), alive, kind))

        self._subs.append(session.liveliness().declare_subscriber(
            key, zenoh.handlers.Callback(on_sample, indirect=False), history=True))

    def get(self, timeout: float | None) -> tuple[str, bytes, str] | None:
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None


def fetch(session: zenoh.Session, selector: str, timeout: float) -> list[tuple[str, bytes]]:
    """Every reply to a get, as (key, payload); late joiners use it to catch up."""
    out = []
    # Every queryable, every reply: gBest and stats are answered by many processes on many keys.
    replies = session.get(selector, target=zenoh.QueryTarget.ALL,
                          consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout)
    for reply in replies:
        if reply.ok is not None:
            out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
    return out


class Stop:
    """Set by SIGTERM or SIGINT so a process's loop ends and its `with` closes zenoh."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def install(self) -> Stop:
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(sig, lambda *_: self.event.set())
        return self

    def __bool__(self) -> bool:
        return self.event.is_set()


@contextmanager
def session_for(cfg: ZenohConfig) -> Iterator[zenoh.Session]:
    """A session that is closed on every exit path; a process left holding
    callbacks at interpreter exit hangs (PLATFORM.md)."""
    session = open_session(cfg)
    try:
        yield session
    finally:
        session.close()
