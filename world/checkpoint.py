"""The world's checkpoint: an explicit, versioned log of the run, not a pickle.

One JSON line of header (format, version, scenario, seed, robots), then one
line per step: the commands the arena applied and the run's fault figures so
far. The arena is deterministic given its scenario and the commands, so a
restarted world replays the lines to where the last one died (swarm up
restarts a crashed world). A file of another version or scenario, or one cut
short mid-line by a crash, never breaks a start: the unusable part is dropped
with a warning and the run carries on from what is left (or afresh).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from world.scenario import Scenario
from world.sim import Arena, make_arena

log = logging.getLogger(__name__)

FORMAT = "pso-swarm-world-checkpoint"
VERSION = 1
FLUSH_STEPS = 25  # steps between flushes: at most 1 s simulated is redone after a crash

Commands = dict[int, tuple[float, float]]


@dataclass
class Resumed:
    arena: Arena
    missed: int = 0
    lost: list[int] = field(default_factory=list)
    outages: list[dict[str, float]] = field(default_factory=list)
    resumed_at: list[float] = field(default_factory=list)


class Checkpoint:
    def __init__(self, path: Path, sc: Scenario) -> None:
        self.path, self.sc = path, sc
        self.header = {"format": FORMAT, "version": VERSION, "scenario": sc.name, "seed": sc.seed,
                       "robots": sc.robots}
        self.file: IO[str] | None = None
        self.unflushed = 0

    def resume(self) -> Resumed:
        """The run as far as the file goes (a fresh arena if it is absent or unusable),
        and the file rewritten to exactly that, open for the steps to come."""
        arena = make_arena(self.sc)
        state = Resumed(arena)
        lines = self._read()
        for line in lines:
            cmds = {int(i): (float(left), float(right)) for i, left, right in line["cmds"]}
            arena.step(cmds)
            state.missed, state.lost, state.outages = line["missed"], line["lost"], line["outages"]
            state.resumed_at = line["resumed_at"]
        if lines:
            state.resumed_at = [*state.resumed_at, round(arena.t, 3)]
            log.warning("resumed from %s at t=%.2f s (step %d)", self.path, arena.t, arena.k)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = self.path.open("w", encoding="utf-8")
        self.file.write(json.dumps(self.header) + "\n")
        for line in lines:
            self.file.write(json.dumps(line) + "\n")
        self.file.flush()
        return state

    def _read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            log.warning("checkpoint %s unreadable (%s); starting afresh", self.path, exc)
            return []
        rows = text.split("\n")
        try:
            header = json.loads(rows[0])
        except json.JSONDecodeError:
            header = None
        if header != self.header:
            log.warning("checkpoint %s is for another scenario or version (%s); starting afresh", self.path,
                        rows[0][:120])
            return []
        out: list[dict[str, Any]] = []
        for k, row in enumerate(rows[1:]):
            try:
                line = json.loads(row)
                ok = line["k"] == k and isinstance(line["cmds"], list)
            except (json.JSONDecodeError, KeyError, TypeError):
                ok = False
            if not ok:
                break  # cut short by a crash: what came before still stands
            out.append(line)
        return out

    def log(self, k: int, cmds: Commands, missed: int, lost: list[int], outages: list[dict[str, float]],
            resumed_at: list[float]) -> None:
        """Step k applied `cmds`; the figures are the run's after it."""
        assert self.file is not None, "resume() opens the file"
        self.file.write(json.dumps({"k": k, "cmds": [[i, lr[0], lr[1]] for i, lr in sorted(cmds.items())],
                                    "missed": missed, "lost": lost, "outages": outages,
                                    "resumed_at": resumed_at}) + "\n")
        self.unflushed += 1
        if self.unflushed >= FLUSH_STEPS:
            self.file.flush()
            self.unflushed = 0

    def close(self, finished: bool) -> None:
        """Close; a finished run's file goes, so the next world starts afresh."""
        if self.file is not None:
            self.file.close()
            self.file = None
        if finished:
            self.path.unlink(missing_ok=True)
