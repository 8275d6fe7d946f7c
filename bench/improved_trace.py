"""Trace the improved controller in one in-process trial: docs/results.md, round 7.

Wraps agents.improved.ImprovedController.step/_route to print, once a second per robot:
t, x, y, heading (deg), sensor bits, whether the reflex drove, the aim, the planner's
heading (None: no way known on its map), drift active, path cells, the routed heading,
the wheels. With --grid, each robot's map round gap-narrow's gap at the end ('o'
occupied, '#' blocked by the inflation, '.' free; 3 cm cells x 93-123 cm, y 60-90 cm).

    python bench/improved_trace.py scenarios/bench/gap-narrow.toml 1 [TIME_LIMIT_S] [--grid]
"""
from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import msgspec

import agents.improved as imp
from world.local import run_local
from world.scenario import load_scenario

CTRL: dict[int, Any] = {}
_step, _route = imp.ImprovedController.step, imp.ImprovedController._route


def route(self: Any, p: Any, aim: Any, planner: Any, movers: Any, now: float) -> float:
    planned = planner.heading(p, aim)
    h = _route(self, p, aim, planner, movers, now)
    self.dbg = (None if planned is None else round(math.degrees(planned)), self.drift.active,
                len(planner.path), round(math.degrees(h)))
    return h


def step(self: Any, obs: Any) -> Any:
    self.dbg = ()
    CTRL[obs.robot] = self
    d = _step(self, obs)
    if round(obs.stamp / 0.04) % 25 == 0:
        aim = None if d.reference is None else (round(d.reference[0], 1), round(d.reference[1], 1))
        print(obs.robot, round(obs.stamp, 2), round(obs.pose.x, 1), round(obs.pose.y, 1),
              round(math.degrees(obs.pose.theta)), f"{obs.sensors:03b}", obs.reflex, aim, self.dbg,
              round(d.left, 2), round(d.right, 2))
    return d


def main() -> None:
    args = [a for a in sys.argv[1:] if a != "--grid"]
    sc = load_scenario(args[0], seed=int(args[1]))
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
    if len(args) > 2:
        sc = dataclasses.replace(sc, time_limit=float(args[2]))
    imp.ImprovedController.step = step  # type: ignore[method-assign]
    imp.ImprovedController._route = route  # type: ignore[method-assign]
    summary, _ = run_local(sc)
    print({k: summary[k] for k in ("all_reached", "time_to_all_reached_s", "reach_time_s", "collisions")})
    if "--grid" in sys.argv:
        for r, c in sorted(CTRL.items()):
            blocked, occ = c.planner.blocked(), c.planner.grid.occupied()
            print("robot", r, "grow", c.planner.grow, "cells")
            for j in range(29, 19, -1):
                print(f"y {j * 3:3d}-{j * 3 + 3:3d}", "".join(
                    "o" if occ[i, j] else "#" if blocked[i, j] else "." for i in range(31, 41)))


if __name__ == "__main__":
    main()
