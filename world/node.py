"""`swarm world`: the world node (world/core.py) on the Zenoh runner.

All this adds is what a node must not do itself: the wall clock, the
checkpoint file (world/checkpoint.py), the progress line and the run's files.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from agents.bus import Stop
from agents.config import ZenohConfig
from agents.const import READY_TIMEOUT
from agents.zrunner import ZenohRunner
from swarm.progress import Progress
from world.checkpoint import Checkpoint
from world.core import WorldNode, WorldOptions
from world.scenario import Scenario

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorldConfig:
    scenario: Scenario
    zenoh: ZenohConfig
    out: Path | None = None
    wait_agents: int | None = None  # agents that must be alive before the first step; default all
    ready_timeout: float = READY_TIMEOUT  # s wall
    progress: bool = True
    # Logged every step and resumed from on start, so a restarted world
    # (swarm up restarts a crashed one) carries on with the same run.
    checkpoint: Path | None = None
    allow_missing: bool = False  # run on when expected agents never appeared


class RunProgress:
    """A bar on a terminal, whole lines in a log file (swarm/progress.py)."""

    def __init__(self) -> None:
        self.bar: Progress | None = None

    def __call__(self, w: WorldNode, final: bool) -> None:
        a = w.arena
        if self.bar is None:
            self.bar = Progress(a.sc.time_limit, "s simulated")
        note = f"reached {sum(t is not None for t in a.reach_time)}/{a.n}  alive {len(w.alive)}"
        if final:
            self.bar.close(note, round(a.t, 2))
        else:
            self.bar.update(round(a.t, 2), note)


def build(cfg: WorldConfig) -> tuple[WorldNode, Checkpoint | None]:
    sc = cfg.scenario
    opts = WorldOptions(cfg.wait_agents, cfg.ready_timeout, cfg.allow_missing, epoch=time.time_ns())
    if cfg.checkpoint is None:
        return WorldNode(sc, opts, progress=RunProgress() if cfg.progress else None), None
    ck = Checkpoint(cfg.checkpoint, sc)
    state = ck.resume()

    def on_step(w: WorldNode, cmds: dict[int, tuple[float, float]]) -> None:
        ck.log(w.arena.k - 1, cmds, w.missed, w.lost, w.outages, w.resumed_at)

    node = WorldNode(sc, opts, on_step, RunProgress() if cfg.progress else None, state.arena)
    node.missed, node.lost, node.outages, node.resumed_at = state.missed, state.lost, state.outages, state.resumed_at
    return node, ck


def main(cfg: WorldConfig) -> int:
    node, ck = build(cfg)
    stop = Stop().install()
    try:
        ZenohRunner([node], cfg.zenoh, stop).run()
    finally:
        if ck is not None:
            ck.close(finished=node.finished)
    summary = node.summary
    assert summary is not None
    if cfg.out is not None:
        from world.runout import write_run

        write_run(cfg.out, node.arena, summary)
    missing = summary["agents"]["never_appeared"]
    if node.end_reason == "expected agents never appeared":
        print(f"swarm world: agents {', '.join(map(str, missing)) or '(some)'} never appeared within "
              f"{cfg.ready_timeout:.0f} s; nothing was run (--allow-missing runs without them)", file=sys.stderr)
        return 1
    return 0 if summary["steps"] > 0 else 1
