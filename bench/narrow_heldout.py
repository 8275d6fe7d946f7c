"""Judge the narrow-way rule on held-out seeds without running a trial twice where it
cannot differ: docs/results.md, round 8.

Each trial runs on this tree (the rule on). At every planner call the planner is also
asked, from a copy of its state, what it would answer with the rule off (narrow_way 0,
which is main's planner); a trial in which every answer and the path kept agree is
main's to the bit (the controller is deterministic per seed), so it is not run again.
Where they first differ, the trial is marked and must be run on main too
(`swarm compare` in a main tree).

    python bench/narrow_heldout.py OUT.jsonl SCENARIO.toml[:SEEDS] ...   # SEEDS e.g. 41-45
"""
from __future__ import annotations

import copy
import dataclasses
import json
import sys
from typing import Any

import msgspec

from agents import mapping
from world.local import run_local
from world.scenario import load_scenario

STATE: dict[str, Any] = {"first": None, "t": 0.0}
_heading = mapping.Planner.heading


def shadowed(self: mapping.Planner, p: Any, goal: Any) -> float | None:
    if self.narrow_way <= 0 or STATE["first"] is not None:
        return _heading(self, p, goal)
    old = copy.copy(self)
    old.path = list(self.path)
    old.narrow_way = 0.0
    old._hard = None
    old._blocked = None  # rebuilt without the rule
    old._version = -1
    h_old = _heading(old, p, goal)
    h_new = _heading(self, p, goal)
    if h_old != h_new or old.path != self.path or old._goal != self._goal:
        STATE["first"] = STATE["t"]
    return h_new


def main() -> None:
    with open(sys.argv[1], "a") as out:
        run(out)


def run(out: Any) -> None:
    mapping.Planner.heading = shadowed  # type: ignore[method-assign]
    import agents.improved as imp
    step = imp.ImprovedController.step

    def timed(self: Any, obs: Any) -> Any:
        STATE["t"] = obs.stamp
        return step(self, obs)
    imp.ImprovedController.step = timed  # type: ignore[method-assign]
    for arg in sys.argv[2:]:
        path, _, seeds = arg.partition(":")
        lo, _, hi = (seeds or "41-45").partition("-")
        for seed in range(int(lo), int(hi or lo) + 1):
            STATE["first"] = None
            sc = load_scenario(path, seed=seed)
            sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
            summary, _ = run_local(sc)
            rec = summary | {"controller": "improved", "differs_from_main_at_s": STATE["first"]}
            out.write(json.dumps(rec) + "\n")
            out.flush()
            print(sc.name, seed, "differs at", STATE["first"], "all reached", summary["all_reached"],
                  summary["time_to_all_reached_s"], flush=True)


if __name__ == "__main__":
    main()
