"""Every constant of the system, with its unit, in one place.

Lengths are centimetres, angles radians, times seconds, speeds cm/s unless a
name says otherwise. Tests shrink the timeouts through the configs that copy
these defaults; nothing else spells a number twice.
"""

from __future__ import annotations

import math
from typing import Final

# --- The P-2 robot (paper Table 2) -------------------------------------------
ROBOT_DIAMETER: Final = 7.0  # cm
ROBOT_RADIUS: Final = ROBOT_DIAMETER / 2  # cm
WHEEL_BASE: Final = 6.0  # cm, 2L in Eq. (1); the paper gives no figure, 6 cm fits a 7 cm body
V_MAX: Final = 9.4  # cm/s, GWS PICO/STD/F geared motor at full duty
SENSOR_RANGE: Final = 5.0  # cm, Sharp GP2Y0D805Z0F fixed 50 mm
# Sensor axes relative to the heading: left, front, right (paper Sect. 4.2 names
# only "front, right side and left side"; 45 deg covers the corners a 90 deg
# side sensor leaves blind).
SENSOR_ANGLES: Final = (math.radians(45.0), 0.0, math.radians(-45.0))  # rad
# Each sensor's field is modelled as five rays spread this far either side of its
# axis, so the three fields meet and no corner slips between them to the body.
SENSOR_HALF_BEAM: Final = math.radians(22.5)  # rad

# --- The reflex (paper Table 1) ----------------------------------------------
# Sensor bits as the robot reports them: bit 2 left, bit 1 front, bit 0 right.
SENSOR_LEFT: Final = 0b100
SENSOR_FRONT: Final = 0b010
SENSOR_RIGHT: Final = 0b001
SENSOR_BITS: Final = (SENSOR_LEFT, SENSOR_FRONT, SENSOR_RIGHT)  # in SENSOR_ANGLES order

REFLEX_PIVOT_SPEED: Final = 0.5 * V_MAX  # cm/s, each wheel, opposite senses
REFLEX_SLOW_SPEED: Final = 0.3 * V_MAX  # cm/s, both wheels

# Moving actions as (left wheel, right wheel) in units of the speeds above.
RIGHT_PIVOT: Final = "right_pivot"
LEFT_PIVOT: Final = "left_pivot"
SLOW_BACKWARD: Final = "slow_backward"
SLOW_FORWARD: Final = "slow_forward"
REFLEX_ACTIONS: Final[dict[str, tuple[float, float]]] = {
    RIGHT_PIVOT: (REFLEX_PIVOT_SPEED, -REFLEX_PIVOT_SPEED),
    LEFT_PIVOT: (-REFLEX_PIVOT_SPEED, REFLEX_PIVOT_SPEED),
    SLOW_BACKWARD: (-REFLEX_SLOW_SPEED, -REFLEX_SLOW_SPEED),
    SLOW_FORWARD: (REFLEX_SLOW_SPEED, REFLEX_SLOW_SPEED),
}
# Table 1 verbatim: (left, front, right) -> action. All-clear is absent: the
# host's command applies.
REFLEX_TABLE: Final[dict[int, str]] = {
    0b100: RIGHT_PIVOT,
    0b010: SLOW_BACKWARD,
    0b001: LEFT_PIVOT,
    0b110: RIGHT_PIVOT,
    0b101: SLOW_FORWARD,
    0b011: LEFT_PIVOT,
    0b111: SLOW_BACKWARD,
}

# --- PSO, paper Sect. 5.2 ----------------------------------------------------
C1: Final = 1.5
C2: Final = 1.5
INERTIA: Final = 0.5  # w
SAMPLE_TIME: Final = 0.040  # s, H

# --- The arena, paper Sect. 5.1 ----------------------------------------------
ARENA_WIDTH: Final = 200.0  # cm
ARENA_HEIGHT: Final = 150.0  # cm

# --- Target areas (scenario and arena files) ---------------------------------
TARGET_RADIUS: Final = 15.0  # cm, a target area's default radius
TARGET_TRIGGER: Final = 15.0  # cm centre to centre, a robot this close starts a moving target
POSE_MARGIN: Final = 10.0  # cm a pose may lie outside the walls (tracker noise) before it is wrong

# --- Timing ------------------------------------------------------------------
COMMAND_TIMEOUT: Final = 0.200  # s, a command older than this means stop (firmware watchdog too)
STATUS_PERIOD: Final = 0.200  # s, robot status report period when its sensors do not change
POSE_STALE_AFTER: Final = 0.200  # s, a pose older than this is unknown
LOCKSTEP_TIMEOUT: Final = 2.0  # s wall, a missing command in lockstep counts as stop
STATS_PERIOD: Final = 1.0  # s wall, how often processes publish their counters
GBEST_FETCH_TIMEOUT: Final = 0.5  # s wall, late joiner's get for the current gBest
PROCESS_STOP_GRACE: Final = 3.0  # s wall, SIGTERM to SIGKILL when stopping children
READY_TIMEOUT: Final = 20.0  # s wall, children must announce themselves by then
RECORD_DRAIN: Final = 30.0  # s wall, a recording may take this long after the world exits to hear its end

# --- Zenoh -------------------------------------------------------------------
DEFAULT_ROUTER_PORT: Final = 7447
# A process with credentials tries its router this long per attempt, JOIN_ATTEMPTS times
# with a doubling pause from JOIN_BACKOFF_FIRST: a login shut out by a router's full
# pending-login queue gets in once a slot frees, and a wrong password still fails
# within ~7 s. A handshake on a LAN takes milliseconds.
AUTH_CONNECT_TIMEOUT_MS: Final = 2000  # ms
JOIN_ATTEMPTS: Final = 3
JOIN_BACKOFF_FIRST: Final = 0.25  # s wall
# Routers: a connection must finish its handshake within this (zenoh's default: 10 s),
# and this many may be pending at once (default 100: ~100 idle TCP connections locked
# every login out). A staller now needs ROUTER_ACCEPT_PENDING / ROUTER_ACCEPT_TIMEOUT
# connections a second to keep honest processes out.
ROUTER_ACCEPT_TIMEOUT_MS: Final = 2000  # ms
ROUTER_ACCEPT_PENDING: Final = 2000
# The largest message any process takes or a router relays (zenoh's default: 1 GiB).
# A frame of 1000 robots is ~45 KB; larger payloads are dropped at the receiving link.
MAX_MESSAGE_SIZE: Final = 1 << 20  # bytes

# Agents a process must host before their paper controllers step together as arrays
# (agents/together.py): below it numpy's cost per call outweighs the batch (bench/scale.py).
STEP_TOGETHER_MIN: Final = 64  # agents

# --- Deployment (swarm up) ---------------------------------------------------
RESTART_BACKOFF_FIRST: Final = 0.2  # s wall, delay before restarting a process that died
RESTART_BACKOFF_MAX: Final = 10.0  # s wall, the delay doubles per quick death up to this
RESTART_STEADY_AFTER: Final = 10.0  # s wall, a process that lived this long restarts quickly again
ROUTER_OUTAGE_WAIT: Final = 30.0  # s wall, how long the world holds the run for a lost router
LOSS_CONFIRM: Final = 0.1  # s wall a vanished token waits to tell an agent's death from a router's
REJOIN_WAIT: Final = 5.0  # s wall, after the router returns, for the agents it had to come back

# --- Tools (swarm view) ------------------------------------------------------
VIEW_STATS_PERIOD: Final = 2.0  # s wall, how often the live view asks every process for its counters
VIEW_STATS_TIMEOUT: Final = 0.5  # s wall, how long it waits for their replies
PROGRESS_LINE_PERIOD: Final = 5.0  # s wall, between plain progress lines when stderr is not a terminal
