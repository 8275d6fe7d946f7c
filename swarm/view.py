"""`swarm view`: a live view of the swarm in the browser, read-only on the bus.

Pieces, and why: aiohttp serves the page and one websocket from a single
small asyncio library (no ASGI server beside it); the page is our own canvas
drawing (swarm/static/view.html, no CDN, works offline), because the arena is
2-D and a few hundred lines of canvas are simpler to test and ship than a
3-D robotics viewer. Foxglove remains the tool for recordings
(`swarm run --record` writes its well-known schemas).

The process only subscribes and queries (stats); it never puts. Zenoh's
threads fold messages into a ViewState; a timer takes a snapshot at the
page's rate and every client is sent the latest one when it has acknowledged the one
before, so a slow browser skips snapshots instead of building up lag.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import zenoh
from aiohttp import WSMsgType, web

from agents import keys
from agents.bus import fetch, session_for
from agents.config import ConfigError, ZenohConfig
from agents.const import VIEW_STATS_PERIOD, VIEW_STATS_TIMEOUT
from swarm.viewstate import Static, ViewState

PAGE = Path(__file__).resolve().parent / "static" / "view.html"


@dataclass(frozen=True)
class ViewConfig:
    zenoh: ZenohConfig
    host: str = "127.0.0.1"
    port: int = 8080
    scenario: Path | None = None  # obstacles, home region and arena size: not on the wire
    rate: float = 20.0  # page updates per second


def host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ConfigError(f"--listen {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8080")
    return host, int(port)


class Hub:
    """The latest snapshot as JSON text, and a condition that wakes the clients."""

    def __init__(self) -> None:
        self.text = "{}"
        self.version = 0
        self.changed = asyncio.Condition()

    async def publish(self, text: str) -> None:
        async with self.changed:
            self.text, self.version = text, self.version + 1
            self.changed.notify_all()

    async def next_after(self, version: int) -> tuple[int, str]:
        async with self.changed:
            await self.changed.wait_for(lambda: self.version > version)
            return self.version, self.text


def subscribe(session: zenoh.Session, state: ViewState) -> list[object]:
    """Callback subscribers feeding the state; the list keeps them declared."""
    def cb(fn: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback:
        return zenoh.handlers.Callback(fn, indirect=False)

    return [
        session.declare_subscriber(keys.FRAME, cb(lambda s: state.on_frame(s.payload.to_bytes()))),
        session.declare_subscriber(keys.GBEST_ALL, cb(lambda s: state.on_gbest(str(s.key_expr),
                                                                                s.payload.to_bytes()))),
        session.declare_subscriber(keys.STATS_ALL, cb(lambda s: state.on_stats(str(s.key_expr),
                                                                                s.payload.to_bytes()))),
        session.liveliness().declare_subscriber(
            keys.ALIVE_ALL, cb(lambda s: state.on_alive(str(s.key_expr), s.kind == zenoh.SampleKind.PUT)),
            history=True),
    ]


def app_for(state: ViewState, hub: Hub) -> web.Application:
    page = PAGE.read_text()

    async def index(_: web.Request) -> web.Response:
        return web.Response(text=page, content_type="text/html")

    async def snapshot(_: web.Request) -> web.Response:
        return web.Response(text=hub.text, content_type="application/json")

    async def ws(request: web.Request) -> web.WebSocketResponse:
        # One snapshot in flight per browser: the page acknowledges each one once drawn, and
        # only then gets the latest. Socket buffers (MBs on loopback) never fill with old ones.
        sock = web.WebSocketResponse(heartbeat=10.0)
        await sock.prepare(request)
        version = 0
        acks: asyncio.Queue[None] = asyncio.Queue()

        async def reader() -> None:  # acknowledgements, and the browser closing
            async for msg in sock:
                if msg.type == WSMsgType.TEXT:
                    acks.put_nowait(None)
                elif msg.type == WSMsgType.ERROR:
                    break

        closed = asyncio.ensure_future(reader())
        try:
            while not closed.done():
                nxt = asyncio.ensure_future(hub.next_after(version))
                done, _ = await asyncio.wait({nxt, closed}, return_when=asyncio.FIRST_COMPLETED)
                if nxt not in done:
                    nxt.cancel()
                    break
                version, text = nxt.result()
                await sock.send_str(text)
                ack = asyncio.ensure_future(acks.get())
                done, _ = await asyncio.wait({ack, closed}, return_when=asyncio.FIRST_COMPLETED)
                if ack not in done:
                    ack.cancel()
                    break
        finally:
            closed.cancel()
        return sock

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/state.json", snapshot)
    app.router.add_get("/ws", ws)
    return app


async def pause(stop: asyncio.Event, seconds: float) -> None:
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(stop.wait(), seconds)


async def ask_stats(session: zenoh.Session, state: ViewState, stop: asyncio.Event) -> None:
    """Every process's counters, also for a view that joined late (stats are put rarely)."""
    while not stop.is_set():
        for key, payload in await asyncio.to_thread(fetch, session, keys.STATS_ALL, VIEW_STATS_TIMEOUT):
            state.on_stats(key, payload)
        await pause(stop, VIEW_STATS_PERIOD)


async def serve(cfg: ViewConfig, session: zenoh.Session, state: ViewState) -> None:
    hub = Hub()
    runner = web.AppRunner(app_for(state, hub), handle_signals=False)
    await runner.setup()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        loop.add_signal_handler(sig, stop.set)
    try:
        site = web.TCPSite(runner, cfg.host, cfg.port)
        try:
            await site.start()
        except OSError as exc:
            raise ConfigError(f"--listen {cfg.host}:{cfg.port}: {exc.strerror}") from None
        print(f"swarm view: http://{cfg.host}:{cfg.port}/ (Ctrl-C to stop)", file=sys.stderr, flush=True)
        stats = asyncio.ensure_future(ask_stats(session, state, stop))
        period = 1.0 / cfg.rate
        while not stop.is_set():
            t0 = time.monotonic()
            await hub.publish(json.dumps(state.snapshot(), separators=(",", ":")))
            # The rate is a ceiling: a snapshot that took long (1000 robots) is not queued behind.
            await pause(stop, max(0.0, period - (time.monotonic() - t0)))
        await stats
    finally:
        await runner.cleanup()


def main(cfg: ViewConfig) -> int:
    static = Static()
    if cfg.scenario is not None:
        from world.scenario import load_scenario

        static = Static.of(load_scenario(cfg.scenario))
    state = ViewState(static)
    with session_for(cfg.zenoh) as session:
        subs = subscribe(session, state)
        try:
            asyncio.run(serve(cfg, session, state))
        except KeyboardInterrupt:  # Ctrl-C before the server's own handlers were installed
            pass
        finally:
            for s in subs:
                s.undeclare()  # type: ignore[attr-defined]
    return 0
