"""Is gap-narrow's 9 cm gap passable under Table 1 at all? docs/results.md, round 7.

One robot of scenarios/bench/gap-narrow.toml is put 13 cm before the gap's mouth, at the
gap's height plus `dy` cm and heading +x plus `dth` deg; the other two are parked far away.
It is driven by an ideal controller (`laws.steer` to heading +x at v_max, every sampling),
on the world's own bodies and sensors (world.sim.Arena), so Table 1 has the wheels whenever
a sensor fires. Prints, per start, when the centre passed x = 112 cm (7 cm past the wall),
or where it was after 60 s, its sensor bits there, and how many samplings the reflex drove.

    python bench/gap_reflex.py            # gap-narrow's 9 cm gap
    python bench/gap_reflex.py 10 12 16   # the same wall with gaps of 10, 12, 16 cm
"""
from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from agents import laws
from agents.const import V_MAX
from world.scenario import load_scenario
from world.sim import Arena

GAP_Y = 75.0  # cm, the gap's middle (obstacles end at 70.5 and start at 79.5)
START_X = 82.0  # cm; the wall's face is at x = 95, its far end at 105
PAST = 112.0  # cm: through
LIMIT = 60.0  # s


def trial(dy: float, dth: float, width: float) -> str:
    sc = load_scenario("scenarios/bench/gap-narrow.toml", seed=1)
    if width != 9.0:
        lo, hi = sc.obstacles
        sc = dataclasses.replace(sc, obstacles=(dataclasses.replace(lo, y1=GAP_Y - width / 2),
                                                dataclasses.replace(hi, y0=GAP_Y + width / 2)))
    arena = Arena(sc, np.random.default_rng(0))
    arena.state[1] = [10.0, 120.0, 0.0]
    arena.state[2] = [30.0, 120.0, 0.0]
    arena.state[0] = [START_X, GAP_Y + dy, math.radians(dth)]
    arena.sense()
    reflex = 0
    for k in range(round(LIMIT / sc.step)):
        reflex += bool(arena.sensors[0])
        arena.step({0: laws.steer(float(arena.state[0, 2]), 0.0, V_MAX, sc.controller.steer_gain)})
        arena.sense()
        if arena.state[0, 0] > PAST:
            return f"through at {(k + 1) * sc.step:.2f} s, reflex {reflex} samplings"
    x, y, th = arena.state[0].tolist()
    return (f"stuck: x {x:.2f} y {y:.2f} heading {math.degrees(th):+.1f} deg, bits {int(arena.sensors[0]):03b}, "
            f"reflex {reflex}/{round(LIMIT / sc.step)} samplings, contacts {arena.collisions.as_dict()}")


def main() -> None:
    for width in [float(w) for w in sys.argv[1:]] or [9.0]:
        through = 0
        for dy in (0.0, 0.1, 0.3, -0.3, 0.6, 1.0):
            for dth in (0.0, 2.0, -5.0):
                out = trial(dy, dth, width)
                through += out.startswith("through")
                print(f"gap {width:g} cm, dy {dy:+.1f} cm, heading {dth:+.1f} deg: {out}")
        print(f"gap {width:g} cm: {through}/18 starts through")


if __name__ == "__main__":
    main()
