"""Helpers shared by the multi-process tests (a plain module, so any test can import it)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from swarm.launch import Fleet

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def wait_for(cond: Callable[[], object], timeout: float, what: str, step: float = 0.02) -> object:
    """Poll until cond() is truthy; fail naming what we waited for."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def client_args(endpoint: str) -> list[str]:
    return ["--mode", "client", "--connect", endpoint]


def dump_logs(fleet: Fleet) -> str:
    out = []
    if fleet.log_dir:
        for p in sorted(fleet.log_dir.glob("*.log")):
            out.append(f"--- {p.name}\n{p.read_text(errors='replace')[-2000:]}")
    return "\n".join(out)
