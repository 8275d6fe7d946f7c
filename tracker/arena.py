"""The arena file: what the camera looks at, typed, from TOML.

The file is also a site file for the agents (`swarm agent --scenario`): it
keeps their `[arena]`, `[robots] count` and `[[targets]]` keys, so one file
describes the rig to every process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2

from agents import const
from agents.config import ConfigError, Table, load_targets, read_toml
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


def _id(t: Table, key: str, v: object, dict_size: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < dict_size:
        raise t.fail(key, f"marker id {v!r} is not in 0..{dict_size - 1}")
    return v


def load_arena(path: str | Path) -> ArenaConfig:
    t = read_toml(path)
    t.reject_unknown({"name", "seed", "arena", "markers", "corners", "robots", "targets", "target_markers",
                      "tracker", "controller"})
    arena = t.table("arena")
    arena.reject_unknown({"width", "height"})
    width = arena.num("width", const.ARENA_WIDTH, 10.0)
    height = arena.num("height", const.ARENA_HEIGHT, 10.0)

    markers = t.table("markers")
    markers.reject_unknown({"dictionary"})
    dictionary = markers.text("dictionary", "DICT_4X4_50", DICTIONARIES)
    dict_size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)).bytesList.shape[0]

    ct = t.table("corners")
    ct.reject_unknown({"size", "height", "markers"})
    corners = []
    for m in ct.tables("markers"):
        m.reject_unknown({"id", "x", "y", "heading"})
        corners.append(FixedMarker(_id(m, "id", m.data.get("id"), dict_size), m.num("x"), m.num("y"),
                                   math.radians(m.num("heading", 90.0))))
    if len(corners) < 3:
        raise ct.fail("markers", f"needs at least 3 fixed markers ([[corners.markers]]), got {len(corners)}")
    if len({c.id for c in corners}) != len(corners):
        raise ct.fail("markers", "two fixed markers share an id")
    xs, ys = [c.x for c in corners], [c.y for c in corners]
    area2 = abs((xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0]))
    if len(corners) == 3 and area2 < 1.0:
        raise ct.fail("markers", "the three fixed markers lie on a line")

    rt = t.table("robots")
    rt.reject_unknown({"count", "markers", "size", "height", "heading_offset", "home", "min_spacing"})
    ids = rt.data.get("markers")
    if not isinstance(ids, list) or not ids:
        raise rt.fail("markers", "is required: an array of marker ids, robot i wears the i-th")
    robot_markers = tuple(_id(rt, f"markers[{i}]", v, dict_size) for i, v in enumerate(ids))
    if len(set(robot_markers)) != len(robot_markers):
        raise rt.fail("markers", "two robots wear the same marker id")
    shared = set(robot_markers) & {c.id for c in corners}
    if shared:
        raise rt.fail("markers", f"marker ids {sorted(shared)} are also fixed corner markers")
    count = rt.whole("count", len(robot_markers), 1)
    if count != len(robot_markers):
        raise rt.fail("count", f"is {count} but markers lists {len(robot_markers)} ids")

    # The same loader as scenarios'; the camera publishes where a target starts.
    targets = [Target(i, spec.x, spec.y, spec.radius) for i, spec in enumerate(load_targets(t, width, height))]

    tm = t.table("target_markers")
    tm.reject_unknown({"ids", "size", "height"})
    tids = tm.data.get("ids", [])
    if not isinstance(tids, list) or len(tids) > len(targets):
        raise tm.fail("ids", f"must be an array of at most {len(targets)} marker ids (target j wears the j-th)")
    target_markers = tuple(_id(tm, f"ids[{j}]", v, dict_size) for j, v in enumerate(tids))
    taken = set(robot_markers) | {c.id for c in corners}
    if set(target_markers) & taken or len(set(target_markers)) != len(target_markers):
        raise tm.fail("ids", "a target marker id is used twice, or by a robot or a fixed marker")

    tr = t.table("tracker")
    tr.reject_unknown({"drop_after"})
    return ArenaConfig(
        source=str(path), width=width, height=height, dictionary=dictionary,
        corners=tuple(corners), corner_size=ct.num("size", 10.0, 0.5),
        corner_height=ct.num("height", 0.0, 0.0),
        robot_markers=robot_markers, robot_size=rt.num("size", 4.0, 0.5),
        robot_height=rt.num("height", 8.0, 0.0),
        heading_offset=math.radians(rt.num("heading_offset", 0.0, -360.0, 360.0)),
        targets=tuple(targets), drop_after=tr.num("drop_after", DROP_AFTER, 0.0),
        target_markers=target_markers, target_size=tm.num("size", 6.0, 0.5), target_height=tm.num("height", 0.0, 0.0),
    )


__all__ = ["ArenaConfig", "ConfigError", "FixedMarker", "load_arena"]
