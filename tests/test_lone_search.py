"""A lone robot's first estimate of its target: the range fit's mirror check and the
search's second chord, each against the case that failed without it."""

from __future__ import annotations

import math

import numpy as np

from agents.rangefit import TargetFit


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


def _controller():
    from agents.config import ControllerConfig
    from agents.improved import ImprovedController

    return ImprovedController(ControllerConfig(name="improved"), np.random.default_rng(0))


def test_a_robot_that_turned_to_the_wrong_side_turns_to_the_target_not_further_away():
    """A straight run gives the target's bearing up to a side. Having turned to the
    wrong one, the next run says it is twice as far off: of the two bearings it gives,
    the one the first run also gave is the target's (the other turns further away)."""
    from agents import laws

    target = (200 * math.cos(-0.5), 200 * math.sin(-0.5))  # 0.5 rad right of the first course
    fit, t, p = TargetFit(), 0.0, (0.0, 0.0)
    for course in (0.0, 0.5):  # first along +x, then turned to the left: the wrong side
        for _ in range(10):
            fit.add(t, p[0], p[1], math.dist(p, target))
            p = (p[0] + 0.4 * math.cos(course), p[1] + 0.4 * math.sin(course))
            t += 0.04
    fit.add(t, p[0], p[1], math.dist(p, target))
    heading = _controller()._search(fit, p, 0.5)
    assert abs(laws.wrap(heading - math.atan2(target[1] - p[1], target[0] - p[0]))) < 0.1


def test_the_first_run_alone_still_picks_a_side():
    fit = TargetFit()
    for k in range(12):
        fit.add(k * 0.04, 0.4 * k, 0.0, math.dist((0.4 * k, 0.0), (0.0, 100.0)))
    h = _controller()._search(fit, (4.4, 0.0), 0.0)
    assert abs(abs(h) - math.pi / 2) < 0.15  # the target abeam: either side, a quarter turn
