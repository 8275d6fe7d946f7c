"""Fixtures for multi-process tests: loopback Zenoh on each test's own port,
children in their own process groups, every one reaped."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from agents.bus import session_for
from agents.config import ZenohConfig
from swarm.launch import Fleet, free_port, swarm_cmd, wait_port


@pytest.fixture
def fleet(tmp_path: Path) -> Iterator[Fleet]:
    f = Fleet(log_dir=tmp_path / "logs")
    try:
        yield f
    finally:
        f.stop()
        left = [c.name for c in f.children.values() if c.proc.returncode is None]
        assert not left, f"children not reaped: {left}"


@pytest.fixture
def router(fleet: Fleet) -> str:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    fleet.start("router", swarm_cmd("router", "--listen", endpoint))
    wait_port(port)
    return endpoint


@pytest.fixture
def client(router: str):
    """The test's own Zenoh session, a client of the test's router."""
    with session_for(ZenohConfig(mode="client", connect=(router,))) as s:
        yield s


def _children() -> list[int]:
    me, kids = os.getpid(), []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                kids.append(int(d.name))
    return kids


@pytest.fixture(autouse=True)
def _no_leftover_children():
    yield
    left = _children()
    assert not left, f"test left child processes behind: {left}"


THREAD_GRACE = 2.0  # s wall a finishing thread gets to end after its test


@pytest.fixture(autouse=True)
def _no_leftover_threads():
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + THREAD_GRACE
    while True:
        left = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    assert not left, f"test left threads running: {[t.name for t in left]}"
