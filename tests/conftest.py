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
from world.runout import PICTURES_ENV

# Runs draw no pictures here (children inherit it): matplotlib's import and two figures cost
# 2-4 CPU s a world process. The tests of the pictures ask for them with the `pictures` fixture.
os.environ[PICTURES_ENV] = "0"


@pytest.fixture
def pictures(monkeypatch: pytest.MonkeyPatch) -> None:
    """Runs started by this test (and their child processes) write their pictures."""
    monkeypatch.setenv(PICTURES_ENV, "1")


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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The heavy tests (marked `heavy(cpu_s)`) first, spread over the xdist workers.

    `--dist worksteal` hands each worker a contiguous slice of the collection and a worker that
    runs dry steals from the others' tails. A heavy test left at the end of a slice runs alone
    while the other core idles (measured: one worker ended 200 s after the other), so each slice
    starts with its share of the heavy tests (longest first, each to the lightest slice) and
    the rest keep their order (module fixtures stay shared). Every worker sorts alike, as xdist
    requires."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 1))
    heavy = sorted((i for i in items if i.get_closest_marker("heavy")),
                   key=lambda i: -float(i.get_closest_marker("heavy").args[0]))  # type: ignore[union-attr]
    if not heavy:
        return
    rest = [i for i in items if not i.get_closest_marker("heavy")]
    shares: list[list[pytest.Item]] = [[] for _ in range(workers)]
    loads = [0.0] * workers
    for item in heavy:
        j = loads.index(min(loads))
        shares[j].append(item)
        loads[j] += float(item.get_closest_marker("heavy").args[0])  # type: ignore[union-attr]
    ordered: list[pytest.Item] = []
    for j in range(workers):  # slice j is what worksteal gives worker j: len(pending) // workers left
        size = (len(items) - len(ordered)) // (workers - j)
        take = max(0, size - len(shares[j]))
        ordered += shares[j] + rest[:take]
        rest = rest[take:]
    items[:] = ordered + rest
