"""The swarm in Foxglove's well-known schemas, for recordings that Foxglove and Lichtblick draw.

Pure conversions from our wire types to protobuf messages of the
`foxglove_schemas_protobuf` package: a SceneUpdate (arena, home region,
obstacles, target areas, robots with heading and id, gBest claims) and a
PosesInFrame of the robots. Foxglove works in metres, so cm are divided by
100; everything is in one frame, "arena", origin at its lower-left corner.
"""

from __future__ import annotations

import math
from typing import Final

from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose as FgPose
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from agents.const import ROBOT_DIAMETER
from agents.messages import Frame, GBest
from swarm.viewstate import Static

FRAME_ID: Final = "arena"
SCENE_TOPIC: Final = "/scene"  # foxglove.SceneUpdate
POSES_TOPIC: Final = "/robots"  # foxglove.PosesInFrame
M: Final = 0.01  # m per cm
IDS_UP_TO: Final = 30  # robots labelled with their id; beyond, labels hide the swarm and cost the most
ROBOTS_PER_SCENE_STEP: Final = 50  # one scene per frame up to 50 robots, then every (n / 50)th frame


def scene_stride(robots: int) -> int:
    """Frames per SceneUpdate: building one costs ~0.1 ms per robot in Python, so large swarms
    get every k-th frame (deterministic, so a seed still gives the same file)."""
    return max(1, robots // ROBOTS_PER_SCENE_STEP)

GREY, DARK, RED, BLACK = Color(r=0.85, g=0.88, b=0.93, a=1), Color(r=0.3, g=0.3, b=0.3, a=1), \
    Color(r=0.84, g=0.15, b=0.16, a=0.35), Color(r=0, g=0, b=0, a=1)
PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
           (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81)]


def _stamp(t: float) -> Timestamp:
    return Timestamp(seconds=int(t), nanos=round((t - int(t)) * 1e9) % 1_000_000_000)


def _yaw(theta: float) -> Quaternion:
    return Quaternion(x=0, y=0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def _at(x: float, y: float, z: float = 0.0, theta: float = 0.0) -> FgPose:
    return FgPose(position=Vector3(x=x * M, y=y * M, z=z * M), orientation=_yaw(theta))


def _box(r: tuple[float, float, float, float], height: float, color: Color) -> CubePrimitive:
    x0, y0, x1, y1 = r
    return CubePrimitive(pose=_at((x0 + x1) / 2, (y0 + y1) / 2, height / 2),
                         size=Vector3(x=(x1 - x0) * M, y=(y1 - y0) * M, z=height * M), color=color)


def arena_entity(st: Static, t: float) -> SceneEntity:
    """Walls, home region and obstacles: drawn once, kept for the whole recording."""
    e = SceneEntity(timestamp=_stamp(t), frame_id=FRAME_ID, id="arena")
    if st.width and st.height:
        w, h = st.width, st.height
        e.lines.append(LinePrimitive(type=LinePrimitive.LINE_LOOP, pose=_at(0, 0), thickness=0.01,
                                     color=BLACK, points=[Point3(x=0, y=0), Point3(x=w * M, y=0),
                                                          Point3(x=w * M, y=h * M), Point3(x=0, y=h * M)]))
    if st.home:
        e.cubes.append(_box(st.home, 0.2, GREY))
    e.cubes.extend(_box(o, 10.0, DARK) for o in st.obstacles)
    for path in st.paths.values():
        e.lines.append(LinePrimitive(type=LinePrimitive.LINE_STRIP, pose=_at(0, 0), thickness=0.004,
                                     color=Color(r=0.5, g=0.5, b=0.5, a=1),
                                     points=[Point3(x=x * M, y=y * M, z=0.002) for x, y in path]))
    return e


def scene(f: Frame, gbest: dict[int, GBest], st: Static | None = None) -> SceneUpdate:
    """The swarm at one frame; with `st`, the arena's furniture too (the first frame)."""
    ts = _stamp(f.stamp)
    out = SceneUpdate()
    if st is not None:
        out.entities.append(arena_entity(st, f.stamp))
    targets = SceneEntity(timestamp=ts, frame_id=FRAME_ID, id="targets")
    for t in f.targets:
        targets.cylinders.append(CylinderPrimitive(pose=_at(t.x, t.y, 0.5), size=Vector3(
            x=2 * t.radius * M, y=2 * t.radius * M, z=0.01), color=RED))
        targets.texts.append(TextPrimitive(pose=_at(t.x, t.y, 2), billboard=True, font_size=14,
                                           scale_invariant=True, color=BLACK, text=f"T{t.target}"))
    out.entities.append(targets)
    robots = SceneEntity(timestamp=ts, frame_id=FRAME_ID, id="robots")
    for p in f.poses:
        red, green, blue = PALETTE[p.robot % len(PALETTE)]
        c = Color(r=red, g=green, b=blue, a=1)
        robots.cylinders.append(CylinderPrimitive(pose=_at(p.x, p.y, 2.5), size=Vector3(
            x=ROBOT_DIAMETER * M, y=ROBOT_DIAMETER * M, z=5 * M), color=c))
        robots.arrows.append(ArrowPrimitive(pose=_at(p.x, p.y, 5.5, p.theta), shaft_length=4 * M,
                                            shaft_diameter=0.8 * M, head_length=2 * M, head_diameter=2 * M,
                                            color=BLACK))
        if len(f.poses) <= IDS_UP_TO:
            robots.texts.append(TextPrimitive(pose=_at(p.x, p.y, 8), billboard=True, font_size=12,
                                              scale_invariant=True, color=BLACK, text=str(p.robot)))
    out.entities.append(robots)
    claims = SceneEntity(timestamp=ts, frame_id=FRAME_ID, id="gbest")
    for g in gbest.values():
        claims.cubes.append(CubePrimitive(pose=_at(g.x, g.y, 1), size=Vector3(x=0.03, y=0.03, z=0.02),
                                          color=BLACK))
        claims.texts.append(TextPrimitive(pose=_at(g.x, g.y, 4), billboard=True, font_size=12,
                                          scale_invariant=True, color=BLACK,
                                          text=f"gBest T{g.target}: R{g.robot} {g.fitness:.1f} cm"))
    out.entities.append(claims)
    return out


def poses(f: Frame) -> PosesInFrame:
    return PosesInFrame(timestamp=_stamp(f.stamp), frame_id=FRAME_ID,
                        poses=[_at(p.x, p.y, 0, p.theta) for p in sorted(f.poses, key=lambda p: p.robot)])
