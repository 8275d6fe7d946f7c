"""Checking a gBest claim against what the pose source saw.

gBest is shared by every agent and owned by none, so any process on the bus
could claim a best position for a robot that never stood there. An agent
therefore accepts a claim only when the frames agree with it: the claiming
robot was seen within a tolerance of the claimed (x, y) at some frame no later
than the claim's stamp (a claim carries the robot's pBest, which may be a past
position), and the claimed fitness is the distance from (x, y) to the target's
centre in the frame at the claim's stamp.

Everything here is a function of frames and claims only, never of the wall
clock, so a lockstep run stays reproducible with the check switched on.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agents.messages import Frame, GBest

if TYPE_CHECKING:
    from agents.sight import FrameView

# Frames whose stamps differ by less than this are the same instant; stamps are
# sums of 40 ms steps, so they carry float noise but never come closer than a step.
SAME_STAMP = 1e-6  # s


@dataclass(frozen=True)
class ClaimRules:
    position_tol: float = 2.0  # cm, claimed (x, y) to the claimer's pose as seen
    fitness_tol: float = 1.0  # cm, claimed fitness to the distance measured in the frame
    window: float = 30.0  # s before the claim's stamp in which its pBest may have been set
    frame_step: float = 0.040  # s between frames, for sizing the history


class PoseHistory:
    """The last frames an agent saw: each robot's own track and every target centre.

    A ring of numpy rows per robot, so checking a claim reads the claimer's track
    only and costs microseconds. One history may serve every agent of a process
    (agents.sight), so it holds one row more than the window: a claim of the
    step before the newest frame still finds its whole window. Stamps that go
    backwards (a restarted pose source resuming from a checkpoint) drop the
    rows they contradict.
    """

    def __init__(self, robots: int, rules: ClaimRules) -> None:
        self.size = max(2, math.ceil(rules.window / rules.frame_step) + 2)
        self.robots = robots
        self.stamps = np.full(self.size, np.nan)
        self.xy = np.full((robots, self.size, 2), np.nan)  # nan: robot not in that frame
        self.centres: list[dict[int, tuple[float, float]]] = [{} for _ in range(self.size)]
        self.count = 0  # rows written, ever; row i lives at i % size
        self.newest = -math.inf
        # Verdicts on claims since the last frame: the agents sharing this history all
        # hear the same claims, and a verdict depends only on the claim and the rows.
        self.verdicts: dict[tuple[GBest, ClaimRules], str | None] = {}

    def add(self, frame: Frame) -> None:
        ids = np.fromiter((p.robot for p in frame.poses), np.int64, len(frame.poses))
        xy = np.array([(p.x, p.y) for p in frame.poses], dtype=float).reshape(len(ids), 2)
        self.add_rows(frame, ids, xy)

    def add_view(self, view: FrameView) -> None:
        self.add_rows(view.frame, view.ids, view.xy)

    def add_rows(self, frame: Frame, ids: np.ndarray, xy: np.ndarray) -> None:
        if frame.stamp < self.newest - SAME_STAMP:
            self.stamps[self.stamps >= frame.stamp - SAME_STAMP] = np.nan
        i = self.count % self.size
        self.stamps[i] = frame.stamp
        self.xy[:, i] = np.nan
        known = (ids >= 0) & (ids < self.robots)
        self.xy[ids[known], i] = xy[known]
        self.centres[i] = {t.target: (t.x, t.y) for t in frame.targets}
        self.count += 1
        self.newest = frame.stamp
        self.verdicts.clear()

    def row_at(self, stamp: float) -> int | None:
        hits = np.flatnonzero(np.abs(self.stamps - stamp) < SAME_STAMP)
        return int(hits[-1]) if hits.size else None


def check_claim(claim: GBest, history: PoseHistory, rules: ClaimRules) -> str | None:
    """None if the frames bear the claim out, else the reason it is refused."""
    key = (claim, rules)
    if key not in history.verdicts:
        history.verdicts[key] = _check(claim, history, rules)
    return history.verdicts[key]


def _check(claim: GBest, history: PoseHistory, rules: ClaimRules) -> str | None:
    row = history.row_at(claim.stamp)
    if row is None:
        return f"no frame at the claim's stamp {claim.stamp:.3f} s"
    centre = history.centres[row].get(claim.target)
    if centre is None:
        return f"target {claim.target} is not in the frame at {claim.stamp:.3f} s"
    measured = math.hypot(claim.x - centre[0], claim.y - centre[1])
    if abs(measured - claim.fitness) > rules.fitness_tol:
        return f"fitness {claim.fitness:.2f} cm, but ({claim.x:.1f}, {claim.y:.1f}) is {measured:.2f} cm away"
    if not 0 <= claim.robot < history.robots:
        return f"unknown robot {claim.robot}"
    when = history.stamps
    with np.errstate(invalid="ignore"):
        in_window = (when <= claim.stamp + SAME_STAMP) & (when >= claim.stamp - rules.window)
    track = history.xy[claim.robot, in_window]
    d = np.hypot(track[:, 0] - claim.x, track[:, 1] - claim.y)
    if not np.any(d <= rules.position_tol):
        return (f"robot {claim.robot} was not seen within {rules.position_tol:.1f} cm of "
                f"({claim.x:.1f}, {claim.y:.1f}) in the {rules.window:.0f} s before {claim.stamp:.3f} s")
    return None


def consensus(claims: Iterable[GBest]) -> dict[int, GBest]:
    """Per target, the claim most answerers hold (ties to the better claim).

    A late joiner has no frames to check old claims against; honest agents all
    hold the same checked gBest, so one forger answering a query is outvoted.
    """
    votes: dict[int, Counter[GBest]] = {}
    for c in claims:
        votes.setdefault(c.target, Counter())[c] += 1
    out = {}
    for target, counter in votes.items():
        out[target] = min(counter, key=lambda c: (-counter[c], c.fitness, c.robot))
    return out
