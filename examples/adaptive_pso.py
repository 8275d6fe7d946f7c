"""A user controller: the paper's PSO with adaptive inertia, in one short file.

Inertia w shrinks as the robot nears its target (explore far away, settle
close in): w = w_min + (w_max - w_min) * min(1, d / D), with the scenario's
`[controller] w` as w_max. Everything else is the public protocol
(agents/protocol.py) and the shipped pure laws (agents/laws.py).

Run it:      swarm run examples/adaptive.toml --out out/adaptive
Check it:    swarm check-controller examples.adaptive_pso:AdaptivePSO
Compare it:  swarm compare --controllers paper,examples.adaptive_pso:AdaptivePSO --scenarios examples/adaptive.toml
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from agents import laws
from agents.config import ControllerConfig
from agents.const import ROBOT_RADIUS
from agents.messages import GBest
from agents.protocol import STOP, Decision, Observation
from agents.steering import free_heading, settle

W_MIN = 0.1
FAR = 100.0  # cm: beyond this the full inertia applies


class AdaptivePSO:
    HEARS_ALL_CLAIMS: ClassVar[bool] = False  # only claims that beat our gBest matter here
    SIGHT: ClassVar[float] = 30.0  # cm: robots further away do not change a decision (optional)

    def __init__(self, cfg: ControllerConfig, rng: np.random.Generator) -> None:
        self.cfg, self.rng = cfg, rng
        self.velocity: laws.Vec = (0.0, 0.0)
        self.pbest: dict[int, laws.Vec] = {}

    def step(self, obs: Observation) -> Decision:
        cfg, pose = self.cfg, obs.pose
        p = (pose.x, pose.y)
        nearest = laws.nearest(p, ((t.target, (t.x, t.y)) for t in obs.targets))
        if nearest is None:
            return STOP
        tid, d = nearest
        tgt = next(t for t in obs.targets if t.target == tid)
        centre = (tgt.x, tgt.y)
        pb = self.pbest.get(tid)
        if pb is None or d < laws.distance(pb, centre):
            pb = self.pbest[tid] = p
        known = obs.gbest.get(tid)
        claim = None
        if known is None or laws.distance(pb, centre) < laws.distance((known.x, known.y), centre):
            claim = GBest(tid, obs.robot, laws.distance(pb, centre), pb[0], pb[1], obs.stamp)
        gb = pb if known is None or claim is not None else (known.x, known.y)
        if d <= tgt.radius - ROBOT_RADIUS - cfg.park_margin:
            self.velocity = (0.0, 0.0)
            left, right = settle(obs, centre, cfg)  # on inwards, leaving the rim free
            return Decision(left, right, tid, claim, p)
        w = W_MIN + (cfg.w - W_MIN) * min(1.0, d / FAR)
        r = self.rng.random(4).tolist()
        v = laws.pso_velocity(self.velocity, p, pb, gb, r, w, cfg.c1, cfg.c2)
        # The PSO pull plus the target's bearing (Eq. (4)): without the latter a lone
        # robot, whose pBest and gBest are where it stands, would never start.
        toward = laws.bearing(p, centre)
        heading = toward if laws.norm(v) < 1e-9 else laws.wrap(
            toward + 0.5 * laws.wrap(math.atan2(v[1], v[0]) - toward))
        robots = [(o.x, o.y) for o in obs.others]

        def blocked(h: float) -> bool:
            return laws.corridor_blocked(p, h, robots, 2 * ROBOT_RADIUS + 1.0, 20.0)

        if blocked(heading):
            heading = free_heading(heading, blocked) or heading
        self.velocity = laws.clamp_norm(v, cfg.v_max)
        left, right = laws.steer(pose.theta, heading, cfg.v_max, cfg.steer_gain)
        return Decision(left, right, tid, claim, laws.pso_position(p, self.velocity, cfg.sample_time))
