"""The controller protocol: what a controller is given and what it answers.

A controller is a class built as `Class(cfg, rng)` (its `ControllerConfig` and a
numpy generator seeded by the scenario seed and the robot id) with one method,
`step(Observation) -> Decision`, called once per sampling interval H by the
agent (agents/agent.py). It keeps only its own robot's memory; everything it
may know arrives in the observation. No I/O, no clock, no global state: the
same observations must give the same decisions (the contract suite,
agents/contract.py, checks this and the rest).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from agents.config import ControllerConfig
from agents.laws import Vec
from agents.messages import GBest, Pose, Target


@dataclass(frozen=True)
class Range:
    """What the paper says a robot knows of a target: how far its centre is (cm),
    and how big the area is (cm)."""

    target: int
    distance: float
    radius: float


@dataclass(frozen=True)
class Observation:
    """What one robot knows at one sampling instant. `targets` carries the target
    positions Eq. (4) needs; a controller that keeps to the paper's stricter word
    (distances only) reads `ranges` and never `targets`."""

    robot: int
    stamp: float  # s, the frame's time
    pose: Pose  # x, y cm, theta rad (0 along +x, counter-clockwise)
    others: tuple[Pose, ...]  # other robots whose poses are fresh
    targets: tuple[Target, ...]
    sensors: int  # bits as the robot reported them: 0b100 left, 0b010 front, 0b001 right
    gbest: Mapping[int, GBest]  # best claim known per target
    ranges: tuple[Range, ...] = ()
    heard: tuple[GBest, ...] = ()  # claims taken since the last sampling: others' ranges at known spots
    # Whether the robot's reflex (Table 1) drove the wheels instead of our last command:
    # a controller that sees it can choose differently instead of asking again.
    reflex: bool = False
    arena: tuple[float, float] | None = None  # width, height (cm) of the arena, when the robot is told


@dataclass(frozen=True)
class Decision:
    left: float  # cm/s, clamped by the agent to +-v_max
    right: float  # cm/s
    target: int | None = None  # the target this robot is heading for, if any
    claim: GBest | None = None  # publish: our pBest beats the gBest we know
    reference: Vec | None = None  # P(t+H) or the aim point, for plots and tests


class Controller(Protocol):
    # Whether `Observation.heard` should carry every checked claim; when False the agent
    # checks only claims that beat its gBest, which keeps a flood of claims cheap.
    HEARS_ALL_CLAIMS: ClassVar[bool]
    # Optional, cm: other robots further away than this cannot change a decision, so the
    # agent hands over only those (from a neighbour grid); without it, every robot.
    SIGHT: ClassVar[float]

    def step(self, obs: Observation) -> Decision: ...


class ControllerClass(Protocol):
    """What the registry builds: `Class(cfg, rng)` gives a Controller."""

    HEARS_ALL_CLAIMS: ClassVar[bool]

    def __call__(self, cfg: ControllerConfig, rng: np.random.Generator) -> Controller: ...


STOP = Decision(0.0, 0.0)
