"""Fixtures for multi-process tests: loopback Zenoh on each test's own port,
children in their own process groups, every one reaped."""

from __future__ import annotations

import os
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
