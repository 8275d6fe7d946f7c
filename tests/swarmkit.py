"""Helpers shared by the multi-process tests (a plain module, so any test can import it)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from swarm.launch import Fleet

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER1 = SCENARIOS / "paper-1-one-target.toml"
NEAR_TARGET = (100.0, 80.0)  # cm: paper-1's target moved nearer home (arena, robots, radius unchanged)


def near_paper_1(tmp: Path) -> Path:
    """paper-1 with its target at NEAR_TARGET, for runs whose checks hold however far the
    robots drive: all reached in 16-25 s simulated instead of 24-48 s (seeds 1-12, in-process)."""
    from world.scenario import load_scenario

    near = tmp / "paper-1-near.toml"
    near.write_text(PAPER1.read_text().replace("x = 160.0", f"x = {NEAR_TARGET[0]}", 1)
                    .replace("y = 110.0", f"y = {NEAR_TARGET[1]}", 1))
    assert (load_scenario(near).targets[0].x, load_scenario(near).targets[0].y) == NEAR_TARGET
    return near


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
