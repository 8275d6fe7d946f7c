"""Wire types, defined once: frozen dataclasses with msgpack encode/decode.

Every message is a msgpack map carrying the schema version under "v".
`decode` checks structure, types and finiteness, and bounds every number by
what any run allows (stamps and sequence numbers, `STAMP_MAX`, `SEQ_MAX`);
given `Limits`, also that robot ids are known, positions lie in the arena,
fitness within its diagonal and wheel speeds within v_max. Anything else
raises `BadMessage` with a reason; callers count and drop it (see `agents.bus`).

The envelope and field readers are in `codec`; frames (what pose sources
publish) in `frame`; robots' and agents' messages in `robot`; stats, the end of
a run and camera images in `status`. Import the types from here.
"""

from agents.messages.codec import (
    FIGURE_MAX,
    SCHEMA_VERSION,
    SENSOR_BITS_MAX,
    SEQ_MAX,
    STAMP_MAX,
    STATS_ENTRIES_MAX,
    THETA_MAX,
    BadMessage,
    Limits,
)
from agents.messages.frame import Frame, Pose, Target
from agents.messages.robot import GBest, SensorReport, WheelCommand, wheel_top
from agents.messages.status import CameraImage, RunEnd, Stats

__all__ = [
    "FIGURE_MAX",
    "SCHEMA_VERSION",
    "SENSOR_BITS_MAX",
    "SEQ_MAX",
    "STAMP_MAX",
    "STATS_ENTRIES_MAX",
    "THETA_MAX",
    "BadMessage",
    "CameraImage",
    "Frame",
    "GBest",
    "Limits",
    "Pose",
    "RunEnd",
    "SensorReport",
    "Stats",
    "Target",
    "WheelCommand",
    "wheel_top",
]
