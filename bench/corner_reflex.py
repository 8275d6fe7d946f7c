"""Does Table 1 let a robot out of a concave corner it drives into? docs/results.md, round 8.

maze-rooms seed 5 and deadend-pocket seed 8 each lose a robot held for the rest of the run
8.3-8.4 cm from both walls of a 90 deg inner corner, the reflex driving every sampling. Here one
robot of scenarios/bench/maze-rooms.toml starts 30 cm before the inner corner (145, 145) of the
home room, on the corner's bisector shifted `side` cm across it, heading at the corner plus
`dth` deg; the other three stay parked at home. It is driven on the world's own bodies and
sensors (world.sim.Arena), so Table 1 has the wheels whenever a sensor fires, by one of two
controllers at v_max, every sampling:

- *pursue*: steer to its start heading (what a planner that knows no wall there asks);
- *escape*: the same until a sensor first fires, then steer straight back out (heading
  + 180 deg) -- the best a controller can ask once it knows it met a corner.

A start counts as *held* when the reflex drove every sampling of the last 10 of 30 s.

    python bench/corner_reflex.py
"""
from __future__ import annotations

import math

import numpy as np

from agents import laws
from agents.const import V_MAX
from world.scenario import load_scenario
from world.sim import Arena

CORNER = (145.0, 145.0)  # cm, the home room's inner corner (walls x = 145 and y = 145)
BACK = 30.0  # cm before the corner on the bisector
LIMIT = 30.0  # s
TAIL = 10.0  # s at the end that must all be reflex for a start to count as held


def trial(side: float, dth: float, escape: bool) -> tuple[bool, str]:
    sc = load_scenario("scenarios/bench/maze-rooms.toml", seed=1)
    arena = Arena(sc, np.random.default_rng(0))
    for i, (x, y) in enumerate(((10.0, 10.0), (10.0, 30.0), (30.0, 10.0)), start=1):
        arena.state[i] = [x, y, 0.0]
    a = math.radians(45.0)
    x0 = CORNER[0] - BACK * math.cos(a) + side * math.cos(a + math.pi / 2)
    y0 = CORNER[1] - BACK * math.sin(a) + side * math.sin(a + math.pi / 2)
    heading = a + math.radians(dth)
    arena.state[0] = [x0, y0, heading]
    arena.sense()
    steps, tail = round(LIMIT / sc.step), round(TAIL / sc.step)
    reflex_tail, met = 0, False
    for k in range(steps):
        fired = bool(arena.sensors[0])
        met = met or fired
        if k >= steps - tail:
            reflex_tail += fired
        want = laws.wrap(heading + math.pi) if escape and met else heading
        arena.step({0: laws.steer(float(arena.state[0, 2]), want, V_MAX, sc.controller.steer_gain)})
        arena.sense()
    x, y, th = arena.state[0].tolist()
    held = reflex_tail == tail
    return held, (f"{'held' if held else 'free'}: x {x:.2f} y {y:.2f} heading {math.degrees(th):+.1f} deg, "
                  f"bits {int(arena.sensors[0]):03b}, reflex {reflex_tail}/{tail} of the last samplings, "
                  f"contacts {arena.collisions.as_dict()}")


def main() -> None:
    for escape in (False, True):
        name = "escape" if escape else "pursue"
        held = total = 0
        for side in (0.0, 0.5, 1.0, 2.0, 4.0, -1.0, -3.0):
            for dth in (0.0, 3.0, -3.0, 8.0, -8.0, 15.0, -15.0):
                h, out = trial(side, dth, escape)
                held += h
                total += 1
                print(f"{name}: side {side:+.1f} cm, heading {dth:+.1f} deg off the bisector: {out}")
        print(f"{name}: {held}/{total} starts held")


if __name__ == "__main__":
    main()
