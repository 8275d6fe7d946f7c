"""The arena file: what the camera looks at, typed, from TOML.

The file is also a site file for the agents (`swarm agent --scenario`): it
keeps their `[arena]`, `[robots] count` and `[[targets]]` keys, so one file
describes the rig to every process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import cv2
import msgspec
from msgspec import Meta

from agents.config import ArenaTable, ConfigError, ControllerConfig, TargetSpec, check_targets
from agents.configfile import Strict, fail, load
from agents.messages import Limits, Target

# A pose not seen for this long leaves the frames; until then it ages with its
# old stamp and the agents treat it as unknown after POSE_STALE_AFTER.
DROP_AFTER = 2.0  # s
DICTIONARIES = tuple(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


@dataclass(frozen=True)
class FixedMarker:
    """A marker glued to the floor (or a known height) at a known arena position."""

    id: int
    x: float  # cm, centre
    y: float  # cm
    heading: float  # rad, the direction its top edge faces


@dataclass(frozen=True)
class ArenaConfig:
    source: str
    width: float  # cm
    height: float  # cm
    dictionary: str
    corners: tuple[FixedMarker, ...]
    corner_size: float  # cm, side of the black square
    corner_height: float  # cm above the floor
    robot_markers: tuple[int, ...]  # robot i wears marker robot_markers[i]
    robot_size: float  # cm
    robot_height: float  # cm, the robot-top marker plane above the floor
    heading_offset: float  # rad, robot heading minus marker heading
    targets: tuple[Target, ...]
    drop_after: float = DROP_AFTER  # s
    # A target may wear a floor marker (a moving one must, to be tracked): target j wears
    # target_markers[j]; without one the camera publishes the target where the file puts it.
    target_markers: tuple[int, ...] = ()
    target_size: float = 6.0  # cm
    target_height: float = 0.0  # cm, its marker plane above the floor

    @property
    def robots(self) -> int:
        return len(self.robot_markers)

    @property
    def limits(self) -> Limits:
        return Limits(self.width, self.height, self.robots, max(1, len(self.targets)))

    def robot_of(self) -> dict[int, int]:
        """marker id -> robot id."""
        return {m: i for i, m in enumerate(self.robot_markers)}


class _Marker(Strict, frozen=True):
    id: int
    x: float  # cm
    y: float  # cm
    heading: float = 90.0  # deg


class _Corners(Strict, frozen=True):
    size: Annotated[float, Meta(ge=0.5)] = 10.0  # cm
    height: Annotated[float, Meta(ge=0.0)] = 0.0  # cm
    markers: tuple[_Marker, ...] = ()


class _Robots(Strict, frozen=True):
    markers: tuple[int, ...] = ()  # robot i wears the i-th
    count: Annotated[int, Meta(ge=1)] | None = None  # default: len(markers)
    size: Annotated[float, Meta(ge=0.5)] = 4.0  # cm
    height: Annotated[float, Meta(ge=0.0)] = 8.0  # cm
    heading_offset: Annotated[float, Meta(ge=-360.0, le=360.0)] = 0.0  # deg
    home: tuple[float, float, float, float] | None = None  # the agents' keys, when the file is also a site file
    min_spacing: float | None = None


class _Markers(Strict, frozen=True):
    dictionary: Literal[DICTIONARIES] = "DICT_4X4_50"  # type: ignore[valid-type]


class _TargetMarkers(Strict, frozen=True):
    ids: tuple[int, ...] = ()  # target j wears the j-th
    size: Annotated[float, Meta(ge=0.5)] = 6.0  # cm
    height: Annotated[float, Meta(ge=0.0)] = 0.0  # cm


class _Tracker(Strict, frozen=True):
    drop_after: Annotated[float, Meta(ge=0.0)] = DROP_AFTER  # s


class ArenaFile(Strict, kw_only=True, frozen=True):
    name: str = ""
    seed: int = 0
    arena: ArenaTable = msgspec.field(default_factory=ArenaTable)
    markers: _Markers = msgspec.field(default_factory=_Markers)
    corners: _Corners = msgspec.field(default_factory=_Corners)
    robots: _Robots = msgspec.field(default_factory=_Robots)
    targets: tuple[TargetSpec, ...] = ()
    target_markers: _TargetMarkers = msgspec.field(default_factory=_TargetMarkers)
    tracker: _Tracker = msgspec.field(default_factory=_Tracker)
    controller: ControllerConfig = msgspec.field(default_factory=ControllerConfig)


def _check_id(src: str, key: str, v: int, dict_size: int) -> None:
    if not 0 <= v < dict_size:
        raise fail(src, key, f"marker id {v!r} is not in 0..{dict_size - 1}")


def load_arena(path: str | Path) -> ArenaConfig:
    src, f = str(path), load(path, ArenaFile)
    width, height = f.arena.width, f.arena.height
    dict_size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f.markers.dictionary)).bytesList.shape[0]

    corners = [FixedMarker(m.id, m.x, m.y, math.radians(m.heading)) for m in f.corners.markers]
    for i, c in enumerate(corners):
        _check_id(src, f"corners.markers[{i}].id", c.id, dict_size)
    if len(corners) < 3:
        raise fail(src, "corners.markers", f"needs at least 3 fixed markers ([[corners.markers]]), got {len(corners)}")
    if len({c.id for c in corners}) != len(corners):
        raise fail(src, "corners.markers", "two fixed markers share an id")
    xs, ys = [c.x for c in corners], [c.y for c in corners]
    area2 = abs((xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0]))
    if len(corners) == 3 and area2 < 1.0:
        raise fail(src, "corners.markers", "the three fixed markers lie on a line")

    rt = f.robots
    if not rt.markers:
        raise fail(src, "robots.markers", "is required: an array of marker ids, robot i wears the i-th")
    for i, v in enumerate(rt.markers):
        _check_id(src, f"robots.markers[{i}]", v, dict_size)
    if len(set(rt.markers)) != len(rt.markers):
        raise fail(src, "robots.markers", "two robots wear the same marker id")
    shared = set(rt.markers) & {c.id for c in corners}
    if shared:
        raise fail(src, "robots.markers", f"marker ids {sorted(shared)} are also fixed corner markers")
    if rt.count is not None and rt.count != len(rt.markers):
        raise fail(src, "robots.count", f"is {rt.count} but markers lists {len(rt.markers)} ids")

    # The same [[targets]] as scenarios'; the camera publishes where a target starts.
    check_targets(src, f.targets, width, height)
    tm = f.target_markers
    if len(tm.ids) > len(f.targets):
        raise fail(src, "target_markers.ids", f"must be an array of at most {len(f.targets)} marker ids "
                   "(target j wears the j-th)")
    for j, v in enumerate(tm.ids):
        _check_id(src, f"target_markers.ids[{j}]", v, dict_size)
    taken = set(rt.markers) | {c.id for c in corners}
    if set(tm.ids) & taken or len(set(tm.ids)) != len(tm.ids):
        raise fail(src, "target_markers.ids", "a target marker id is used twice, or by a robot or a fixed marker")
    return ArenaConfig(
        source=src, width=width, height=height, dictionary=f.markers.dictionary,
        corners=tuple(corners), corner_size=f.corners.size, corner_height=f.corners.height,
        robot_markers=rt.markers, robot_size=rt.size, robot_height=rt.height,
        heading_offset=math.radians(rt.heading_offset),
        targets=tuple(Target(i, t.x, t.y, t.radius) for i, t in enumerate(f.targets)),
        drop_after=f.tracker.drop_after, target_markers=tm.ids, target_size=tm.size, target_height=tm.height,
    )


__all__ = ["ArenaConfig", "ConfigError", "FixedMarker", "load_arena"]
