"""Where a target is, from ranges taken at known spots: a weighted least-squares fit
of its centre and velocity (Gauss-Newton) over a robot's own recent ranges and the
claims it heard. Pure numpy, no I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

WINDOW = 8.0  # s of ranges kept per target
DECAY = 3.0  # s, older ranges weigh exp(-age/DECAY): a moving target's past is less sure
MIN_SPREAD = 2.0  # cm RMS across the weakest direction before a fit is trusted without more
MIN_SPREAD_MIRROR = 0.3  # cm RMS: below it the samples are a line, whatever they fit
MIRROR_RESIDUAL = 1.0  # cm RMS the mirror image of a still fit must miss by to rule it out
MIRROR_NEAR = 2.0  # cm: a mirror image this near the fit places the target as well
MAX_RESIDUAL = 1.5  # cm RMS of a trusted fit
STILL_RESIDUAL = 0.3  # cm RMS: ranges that fit a still target this well are one


@dataclass
class TargetFit:
    """Ranges to one target and the latest estimate of where it is and goes."""

    samples: list[tuple[float, float, float, float]] = field(default_factory=list)  # t, x, y, distance
    state: np.ndarray | None = None  # cx, cy, vx, vy at `at`
    at: float = 0.0

    def add(self, t: float, x: float, y: float, d: float) -> None:
        self.samples.append((t, x, y, d))

    def prune(self, now: float) -> None:
        self.samples = [s for s in self.samples if now - s[0] <= WINDOW]

    def solve(self, now: float) -> np.ndarray | None:
        """(cx, cy, vx, vy) at `now`, or None while the ranges cannot place the target."""
        s = np.array(self.samples)
        if len(s) < 3:
            return None
        tau, pts, d = s[:, 0] - now, s[:, 1:3], s[:, 3]
        w = np.exp(np.minimum(tau, 0.0) / DECAY)
        mean = np.average(pts, axis=0, weights=w)
        _, sv, axes = np.linalg.svd((pts - mean) * np.sqrt(w)[:, None], full_matrices=False)
        spread = sv[-1] / math.sqrt(w.sum())
        if self.state is None and spread < MIN_SPREAD_MIRROR:
            # All ranges along one line: the target could be on either side. Once it has
            # been placed, ranges along a line only refine the fit from the side it is on.
            return None
        start = self._start(now, pts, d, w)
        # A target that stands still is fitted as such: a free velocity would soak up
        # noise and, led by seconds, swing the aim about. Only when the ranges do not
        # fit a still target is its velocity estimated.
        x, rms = _gauss_newton(np.array([start[0], start[1], 0.0, 0.0]), tau, pts, d, w, moving=False)
        if self.state is None and spread < MIN_SPREAD and not _one_side(x, rms, mean, axes[0], pts, d, w):
            return None
        if rms > STILL_RESIDUAL:
            x, rms = _gauss_newton(start, tau, pts, d, w, moving=True)
        if rms > MAX_RESIDUAL:
            return None
        self.state, self.at = x, now
        return x

    def _start(self, now: float, pts: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The previous fit moved on to now, or a static linear fit of the ranges."""
        if self.state is not None:
            x = self.state.copy()
            x[:2] += (now - self.at) * x[2:]
            return x
        # |p - c|^2 = d^2, differenced against the weighted mean, is linear in c.
        q = (pts**2).sum(axis=1) - d**2
        mean_p, mean_q = np.average(pts, axis=0, weights=w), np.average(q, weights=w)
        a = 2 * (pts - mean_p)
        c = np.linalg.lstsq(a * np.sqrt(w)[:, None], (q - mean_q) * np.sqrt(w), rcond=None)[0]
        return np.array([c[0], c[1], 0.0, 0.0])


def _one_side(x: np.ndarray, rms: float, mean: np.ndarray, axis: np.ndarray, pts: np.ndarray,
              d: np.ndarray, w: np.ndarray) -> bool:
    """Whether ranges spread too little for MIN_SPREAD still rule out the fit's mirror
    image across their main line (a robot dithering at a door never spreads them 2 cm,
    though they place the target exactly): the fit fits and its mirror does not, or
    lies so near it (the target along that line) that which of the two is moot."""
    if rms > STILL_RESIDUAL:
        return False
    rel = x[:2] - mean
    mirror = mean + 2 * (rel @ axis) * axis - rel
    if math.dist(mirror, x[:2]) < MIRROR_NEAR:
        return True
    resid = np.hypot(*(pts - mirror).T) - d
    return math.sqrt(float(np.average(resid**2, weights=w))) > MIRROR_RESIDUAL


def _gauss_newton(x: np.ndarray, tau: np.ndarray, pts: np.ndarray, d: np.ndarray, w: np.ndarray,
                  moving: bool) -> tuple[np.ndarray, float]:
    """Weighted least squares of |p_i - (c + v tau_i)| - d_i over (c, v), or over c
    alone with v held at zero; returns the fit and its weighted RMS residual (cm)."""
    x = x.copy()
    if not moving:
        x[2:] = 0.0
    n = 4 if moving else 2
    for _ in range(8):
        diff = pts - (x[:2] + tau[:, None] * x[2:])
        rng = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-6)
        u = diff / rng[:, None]
        jac = np.hstack([-u, -u * tau[:, None]])[:, :n]
        a = jac.T @ (jac * w[:, None]) + np.eye(n) * 1e-6 * w.sum()
        step = np.linalg.solve(a, -(jac.T @ (w * (rng - d))))
        x[:n] += step
        if float(np.abs(step).max()) < 1e-4:
            break
    resid = np.hypot(*(pts - (x[:2] + tau[:, None] * x[2:])).T) - d
    return x, math.sqrt(float(np.average(resid**2, weights=w)))
