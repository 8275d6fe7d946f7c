"""A lone robot's first estimate of its target: the range fit's mirror check, against
the cases that failed without it and the one it must still refuse."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import msgspec
import numpy as np

from agents.rangefit import TargetFit
from world.local import run_local
from world.scenario import load_scenario


def test_ranges_from_a_robot_dithering_in_a_small_box_place_the_target():
    """A robot held at a door spreads its ranges ~1.2 cm RMS, under the 2 cm the fit
    asked for, and searched on though they placed the target exactly (ctrl4,
    three-targets-obstacles): the fit is taken when its mirror image across the
    samples' main line does not fit them."""
    rng = np.random.default_rng(3)
    target, fit = (160.0, 67.0), TargetFit()
    for k in range(200):
        p = (85 + float(rng.uniform(-3, 3)), 66 + float(rng.uniform(-2, 2)))
        fit.add(k * 0.04, p[0], p[1], math.dist(p, target))
    est = fit.solve(8.0)
    assert est is not None and math.dist((est[0], est[1]), target) < 0.5


def test_ranges_along_a_line_still_place_nothing():
    """Under 0.3 cm across the line, the mirror image fits as well as the target."""
    fit = TargetFit()
    for k in range(200):
        p = (80 + 0.05 * k, 66.0 + 0.01 * math.sin(k))
        fit.add(k * 0.04, p[0], p[1], math.dist(p, (160.0, 100.0)))
    assert fit.solve(8.0) is None


def test_a_thin_spread_whose_mirror_fits_too_places_nothing():
    """Ranges 0.7 cm either side of a line (0.4 cm RMS), the target 40 cm off it: its
    mirror image fits them to 0.74 cm RMS, under the 1 cm that rules it out, so the
    side is not known and the fit must wait."""
    rng = np.random.default_rng(5)
    target, fit = (100.0, 140.0), TargetFit()
    for k in range(200):
        p = (80 + 0.2 * k, 100 + float(rng.uniform(-0.7, 0.7)))
        fit.add(k * 0.04, p[0], p[1], math.dist(p, target))
    assert fit.solve(8.0) is None


def test_a_lone_robot_places_its_target_before_its_ranges_spread_two_centimetres():
    """lone-small seed 2, in-process lockstep: with the 2 cm rule alone the robot
    searched until 12.32 s; the mirror check places the target from thinner spreads
    (10.68 s). The straight-line bound is 8.1 s."""
    sc = load_scenario(Path(__file__).resolve().parent.parent / "scenarios" / "bench" / "lone-small.toml", seed=2)
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
    summary, _ = run_local(sc)
    assert summary["all_reached"] and summary["time_to_all_reached_s"] < 11.5
    assert summary["collisions"] == {"robot_robot": 0, "robot_wall": 0, "robot_obstacle": 0}
