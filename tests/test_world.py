"""The simulated arena without a network: sensors from geometry, the reflex in the
body, collisions, the moving target, reach times and scenario files.

Each test builds its own Scenario, puts the robots where it wants them by hand
(`arena.state`) and checks against figures worked out from the geometry.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from agents import const, laws
from agents.config import ControllerConfig
from agents.messages import Limits
from world.scenario import ConfigError, Rect, Scenario, TargetSpec, load_scenario
from world.sim import Arena, make_arena

ROOT = Path(__file__).resolve().parents[1]
W, H_ARENA = 200.0, 150.0
R = const.ROBOT_RADIUS
H = const.SAMPLE_TIME
STEP_FULL = const.V_MAX * H  # cm a robot covers in one step at full speed
FAR_TARGET = TargetSpec(190.0, 140.0, 5.0)  # out of everyone's way
WHOLE = Rect(0.0, 0.0, W, H_ARENA)


def scenario(robots: int, obstacles: tuple[Rect, ...] = (), targets: tuple[TargetSpec, ...] = (FAR_TARGET,),
             home: Rect = WHOLE, min_spacing: float = 7.0) -> Scenario:
    return Scenario(name="test", source="test.toml", seed=0, limits=Limits(W, H_ARENA, robots), home=home,
                    min_spacing=min_spacing, targets=targets, obstacles=obstacles,
                    controller=ControllerConfig(), time_limit=60.0)


def arena(poses: list[tuple[float, float, float]], obstacles: tuple[Rect, ...] = (),
          targets: tuple[TargetSpec, ...] = (FAR_TARGET,)) -> Arena:
    """An arena with its robots at `poses` (x, y, theta), sensed there, as if they had started there."""
    a = Arena(scenario(len(poses), obstacles, targets), np.random.default_rng(0))
    a.state = np.array(poses, dtype=float)
    a.trail = [a.state[:, :2].copy()]
    a.sense()
    return a


# --- 1. sensors from geometry ---------------------------------------------------------

@pytest.mark.parametrize(("heading", "place"), [
    (0.0, lambda d: (W - R - d, 75.0)),            # facing the right wall
    (math.pi / 2, lambda d: (100.0, H_ARENA - R - d)),  # the top wall
    (math.pi, lambda d: (R + d, 75.0)),            # the left wall
    (-math.pi / 2, lambda d: (100.0, R + d)),      # the bottom wall
])
def test_wall_ahead_fires_by_distance_beyond_the_front_rim(heading, place):
    # Front axis: the wall is `d` beyond the rim, seen when d < SENSOR_RANGE (5 cm).
    # The side sensors' inner edge rays (45 - 22.5 = 22.5 deg off the heading) reach
    # (R + 5) cos 22.5 = 7.853 cm ahead of the centre, i.e. 4.353 cm beyond the rim:
    # a wall nearer than that is in all three fields.
    edge = (R + const.SENSOR_RANGE) * math.cos(const.SENSOR_HALF_BEAM) - R
    assert edge == pytest.approx(4.353, abs=1e-3)
    expected = {4.0: 0b111, 4.5: const.SENSOR_FRONT, 4.9: const.SENSOR_FRONT, 5.1: 0, 6.0: 0}
    for d, bits in expected.items():
        a = arena([(*place(d), heading)])
        assert int(a.sense()[0]) == bits, f"wall {d} cm beyond the rim"


def test_wall_behind_or_beside_beyond_the_beams_fires_nothing():
    # Back against the left wall (1 cm gap): no rear sensor.
    assert int(arena([(R + 1.0, 75.0, 0.0)]).sense()[0]) == 0
    # The left wall 1 cm off the body at 90 deg: the left field ends at 67.5 deg, whose
    # ray ends (R + 5) sin 67.5 = 7.85 cm across, beyond the 4.5 cm to the wall -> fires left.
    assert int(arena([(R + 1.0, 75.0, math.pi / 2)]).sense()[0]) == const.SENSOR_LEFT
    # Same, heading down: the wall is on the right.
    assert int(arena([(R + 1.0, 75.0, -math.pi / 2)]).sense()[0]) == const.SENSOR_RIGHT


def _square_at(cx: float, cy: float, half: float = 0.5) -> Rect:
    return Rect(cx - half, cy - half, cx + half, cy + half)


def test_obstacle_at_45_deg_left_within_range_fires_left_only():
    x, y = 100.0, 75.0
    axis = const.SENSOR_ANGLES[0]
    assert axis == pytest.approx(math.radians(45))
    # A 1 cm square centred 2.5 cm beyond the rim on the left sensor's axis.
    near = _square_at(x + (R + 2.5) * math.cos(axis), y + (R + 2.5) * math.sin(axis))
    assert int(arena([(x, y, 0.0)], obstacles=(near,)).sense()[0]) == const.SENSOR_LEFT
    # Mirrored to the right.
    right = _square_at(x + (R + 2.5) * math.cos(axis), y - (R + 2.5) * math.sin(axis))
    assert int(arena([(x, y, 0.0)], obstacles=(right,)).sense()[0]) == const.SENSOR_RIGHT
    # The same square 6.5 cm beyond the rim (its near corner 6 cm): out of range.
    far = _square_at(x + (R + 6.5) * math.cos(axis), y + (R + 6.5) * math.sin(axis))
    assert int(arena([(x, y, 0.0)], obstacles=(far,)).sense()[0]) == 0


def test_obstacle_straight_ahead_fires_front_when_within_range():
    # A tall bar 3 cm beyond the front rim: the front field (+-22.5 deg) meets it; the side
    # fields' edge rays reach only 4.35 cm ahead of the rim, so they meet it as well.
    bar = Rect(100.0 + R + 3.0, 70.0, 100.0 + R + 4.0, 80.0)
    assert int(arena([(100.0, 75.0, 0.0)], obstacles=(bar,)).sense()[0]) == 0b111
    # A thin post on the axis, 2 cm beyond the rim: only the front field's rays pass it.
    post = Rect(100.0 + R + 2.0, 74.8, 100.0 + R + 2.4, 75.2)
    assert int(arena([(100.0, 75.0, 0.0)], obstacles=(post,)).sense()[0]) == const.SENSOR_FRONT
    # Rotated robot: the same post now behind it.
    assert int(arena([(100.0, 75.0, math.pi)], obstacles=(post,)).sense()[0]) == 0


def test_robot_directly_behind_fires_nothing_but_sees_the_one_it_faces():
    # Robot 1 is 9 cm centre to centre behind robot 0 (2 cm rim to rim), facing robot 0's back.
    a = arena([(100.0, 75.0, 0.0), (91.0, 75.0, 0.0)])
    bits = a.sense()
    assert int(bits[0]) == 0
    assert int(bits[1]) & const.SENSOR_FRONT
    # Turned away from each other: neither sees the other.
    a = arena([(100.0, 75.0, 0.0), (91.0, 75.0, math.pi)])
    assert [int(b) for b in a.sense()] == [0, 0]


def test_robots_on_both_sides_fire_left_and_right():
    # Two robots 10 cm away (3 cm rim to rim) at +-45 deg: on the side axes, within range.
    # The front field's edge ray at 22.5 deg passes 3.83 cm from their centres (> R): clear.
    x, y, c = 100.0, 75.0, 10.0 * math.cos(math.radians(45))
    a = arena([(x, y, 0.0), (x + c, y + c, 0.0), (x + c, y - c, 0.0)])
    assert int(a.sense()[0]) == const.SENSOR_LEFT | const.SENSOR_RIGHT == 0b101
    # Only the left one.
    a = arena([(x, y, 0.0), (x + c, y + c, 0.0)])
    assert int(a.sense()[0]) == const.SENSOR_LEFT
    # Moved out to 14 cm (7 cm rim to rim): out of range.
    c = 14.0 * math.cos(math.radians(45))
    a = arena([(x, y, 0.0), (x + c, y + c, 0.0), (x + c, y - c, 0.0)])
    assert int(a.sense()[0]) == 0


# --- 2. the reflex in the body --------------------------------------------------------

@pytest.mark.parametrize("bits", range(8))
def test_reflex_overrides_a_command_only_while_sensors_fire(bits):
    command = (5.0, 7.0)  # an arc, distinct from every Table 1 action
    start = (100.0, 75.0, 0.3)
    a = arena([start])
    a.sensors = np.array([bits])  # what the robot reported before this step
    a.step({0: command})
    wheels = laws.reflex(bits) if bits else command
    assert wheels is not None
    assert tuple(a.state[0]) == pytest.approx(laws.drive(*start, *wheels, H), abs=1e-12)
    assert int(a.reflex_steps[0]) == (1 if bits else 0)
    if bits:
        assert wheels == const.REFLEX_ACTIONS[const.REFLEX_TABLE[bits]]
        assert tuple(a.state[0]) != pytest.approx(laws.drive(*start, *command, H), abs=1e-6)


@pytest.mark.parametrize("bits", range(8))
def test_without_a_command_the_robot_stays_put_even_with_sensors_firing(bits):
    a = arena([(100.0, 75.0, 0.3)])
    a.sensors = np.array([bits])
    a.step({})
    assert tuple(a.state[0]) == (100.0, 75.0, 0.3)
    assert int(a.reflex_steps[0]) == 0
    assert float(a.path_length[0]) == 0.0


def test_wall_ahead_makes_a_commanded_robot_back_off_at_slow_speed():
    # Sensed by geometry: the wall 4.5 cm beyond the front rim fires the front bit only,
    # Table 1 says slow backward, so full-speed forward becomes 0.3 V_MAX backward.
    x0 = W - R - 4.5
    a = arena([(x0, 75.0, 0.0)])
    assert int(a.sensors[0]) == const.SENSOR_FRONT
    a.step({0: (const.V_MAX, const.V_MAX)})
    assert a.state[0, 0] == pytest.approx(x0 - const.REFLEX_SLOW_SPEED * H)
    assert a.state[0, 1] == pytest.approx(75.0)


def test_reflex_keeps_a_robot_driven_at_a_wall_off_it():
    # Full speed straight at the right wall from 20 cm: the reflex stops it before contact.
    a = arena([(W - 20.0, 75.0, 0.0)])
    for _ in range(300):
        a.step({0: (const.V_MAX, const.V_MAX)})
    assert a.collisions.robot_wall == 0
    assert a.state[0, 0] < W - R
    assert int(a.reflex_steps[0]) > 0


# --- 3. collisions --------------------------------------------------------------------

BACK = (-const.V_MAX, -const.V_MAX)  # reversing: there is no rear sensor, so no reflex
AHEAD = (const.V_MAX, const.V_MAX)


def test_two_robots_backing_into_each_other_count_one_collision_and_do_not_overlap():
    # Back to back, 10 cm between centres (3 cm gap): they close 2 * 0.376 cm a step,
    # so they touch on the 4th step and stay in contact while both keep reversing.
    a = arena([(95.0, 75.0, math.pi), (105.0, 75.0, 0.0)])
    assert [int(b) for b in a.sensors] == [0, 0]
    for k in range(1, 21):
        a.step({0: BACK, 1: BACK})
        gap = math.dist(a.state[0, :2], a.state[1, :2])
        assert gap >= const.ROBOT_DIAMETER - 1e-9, f"overlap after step {k}"
        assert a.collisions.robot_robot == (1 if k >= 4 else 0), f"step {k}"
        assert int(a.reflex_steps.sum()) == 0
    # The pushes are along the line of centres, symmetric.
    assert a.state[0, 0] + a.state[1, 0] == pytest.approx(200.0)
    assert a.state[:, 1] == pytest.approx([75.0, 75.0])
    # Part, then meet again: a second contact is a second collision.
    for _ in range(5):
        a.step({0: AHEAD, 1: AHEAD})
    assert math.dist(a.state[0, :2], a.state[1, :2]) > const.ROBOT_DIAMETER
    for _ in range(10):
        a.step({0: BACK, 1: BACK})
    assert a.collisions.robot_robot == 2
    assert a.collisions.robot_wall == a.collisions.robot_obstacle == 0


def test_robot_backing_into_a_wall_counts_one_collision_and_stays_inside():
    # Facing away from the left wall, 1.5 cm from it: contact on the 4th step (4 * 0.376 > 1.5).
    a = arena([(R + 1.5, 75.0, 0.0)])
    for k in range(1, 21):
        a.step({0: BACK})
        assert a.state[0, 0] >= R
        assert a.collisions.robot_wall == (1 if k >= 4 else 0), f"step {k}"
    assert a.state[0, 0] == R
    assert a.state[0, 1] == pytest.approx(75.0)
    for _ in range(5):
        a.step({0: AHEAD})
    for _ in range(10):
        a.step({0: BACK})
    assert a.collisions.robot_wall == 2
    assert a.collisions.robot_robot == a.collisions.robot_obstacle == 0


def test_robot_backing_into_an_obstacle_counts_one_collision_and_is_pushed_out():
    # The obstacle's right face at x = 45, the robot's rim 1.5 cm from it.
    box = Rect(40.0, 60.0, 45.0, 90.0)
    a = arena([(45.0 + R + 1.5, 75.0, 0.0)], obstacles=(box,))
    assert int(a.sensors[0]) == 0
    for k in range(1, 21):
        a.step({0: BACK})
        assert a.state[0, 0] >= 45.0 + R - 1e-9
        assert a.collisions.robot_obstacle == (1 if k >= 4 else 0), f"step {k}"
    assert a.state[0, 0] == pytest.approx(45.0 + R)
    assert a.state[0, 1] == pytest.approx(75.0)
    for _ in range(5):
        a.step({0: AHEAD})
    for _ in range(10):
        a.step({0: BACK})
    assert a.collisions.robot_obstacle == 2
    assert a.collisions.robot_robot == a.collisions.robot_wall == 0


def test_robot_pushed_against_the_corner_of_an_obstacle_ends_at_the_radius_from_it():
    # Reversing at 45 deg into the box's top-right corner: pushed out along the diagonal.
    box = Rect(40.0, 40.0, 50.0, 50.0)
    d = (R + 1.0) / math.sqrt(2)
    a = arena([(50.0 + d, 50.0 + d, math.radians(45))], obstacles=(box,))
    for _ in range(15):
        a.step({0: BACK})
    assert math.dist(a.state[0, :2], (50.0, 50.0)) == pytest.approx(R)
    assert a.collisions.robot_obstacle == 1


def test_robot_pushed_into_a_wall_by_another_stays_inside():
    # Robot 0 rests against the left wall; robot 1 reverses into it.
    a = arena([(R, 75.0, 0.0), (R + 7.5, 75.0, 0.0)])
    for _ in range(10):
        a.step({1: BACK})
        assert a.state[0, 0] >= R - 1e-9


# --- 4. the moving target -------------------------------------------------------------

SPEED = 10.0  # cm/s: 0.4 cm a step
# The corner, 10.2 cm on, falls inside a step (after 25.5 steps): the rest of that step's
# 0.4 cm goes on along the second leg.
MOVER = TargetSpec(100.0, 75.0, 5.0, path=((110.2, 75.0), (110.2, 95.0)), speed=SPEED, trigger=15.0)
PATH = ((100.0, 75.0), (110.2, 75.0), (110.2, 95.0))  # 10.2 + 20 = 30.2 cm


def along_path(s: float) -> tuple[float, float]:
    """The point `s` cm along PATH, held at its end."""
    for (x0, y0), (x1, y1) in itertools.pairwise(PATH):
        leg = math.dist((x0, y0), (x1, y1))
        if s <= leg:
            return x0 + (x1 - x0) * s / leg, y0 + (y1 - y0) * s / leg
        s -= leg
    return PATH[-1]


def test_moving_target_waits_for_a_robot_within_trigger_then_follows_its_path():
    # Robot 0 will trigger; robot 1 sits 18.3 cm from the start (beyond the trigger),
    # 4.8 cm from the path's end (inside the radius there). Neither is commanded: they stay put.
    a = arena([(100.0 - 15.5, 75.0, 0.0), (110.2, 90.2, 0.0)], targets=(MOVER,))
    m = a.targets[0]
    for _ in range(25):
        a.step({})
    assert m.started is None
    assert (m.x, m.y) == (100.0, 75.0)
    assert "tracking" not in a.record(1.0, {})
    assert a.target_messages()[0].x == 100.0

    a.state[0, 0] = 100.0 - 14.5  # now within 15 cm, centre to centre
    a.step({})
    assert m.started == pytest.approx(26 * H)
    assert (m.x, m.y) == (100.0, 75.0)  # starts from the next step

    positions = [(m.x, m.y)]
    for n in range(1, 121):
        a.step({})
        positions.append((m.x, m.y))
        assert (m.x, m.y) == pytest.approx(along_path(SPEED * n * H), abs=1e-9), f"step {n}"
    assert positions[20] == pytest.approx((108.0, 75.0))  # 8 cm: on the first leg
    assert positions[26] == pytest.approx((110.2, 75.2))  # 10.4 cm: 0.2 cm past the corner
    assert positions[30] == pytest.approx((110.2, 76.8))  # 12 cm
    assert positions[75] == pytest.approx((110.2, 94.8))  # 30 cm
    assert positions[76] == (110.2, 95.0)  # 30.4 cm: held at the end
    assert (m.x, m.y) == (110.2, 95.0)  # and it stays there
    assert not m.moving
    assert a.target_messages()[0].x == 110.2 and a.target_messages()[0].y == 95.0

    # Tracking: every step from the start step on, distance from each (resting) robot.
    tracking = a.record(1.0, {})["tracking"]
    assert tracking["started_s"] == pytest.approx(26 * H)
    for i, robot in enumerate([(85.5, 75.0), (110.2, 90.2)]):
        d = [math.dist(robot, p) for p in positions]
        assert tracking["mean_distance_cm"][i] == pytest.approx(sum(d) / len(d), abs=0.006)
        assert tracking["max_distance_cm"][i] == pytest.approx(max(d), abs=0.006)
        inside = sum(x <= MOVER.radius for x in d) / len(d)
        assert tracking["inside_fraction"][i] == pytest.approx(inside, abs=6e-4)
    assert tracking["inside_fraction"][0] == 0.0
    assert tracking["inside_fraction"][1] > 0.4  # the end of the path is by robot 1
    assert tracking["max_distance_cm"][0] == pytest.approx(math.dist((85.5, 75.0), (110.2, 95.0)), abs=0.006)


def test_a_target_without_path_or_speed_never_moves():
    still = TargetSpec(100.0, 75.0, 5.0, path=((150.0, 75.0),), speed=0.0)
    a = arena([(95.0, 75.0, 0.0)], targets=(still,))
    for _ in range(20):
        a.step({})
    assert (a.targets[0].x, a.targets[0].y) == (100.0, 75.0)
    assert a.targets[0].started is None
    assert "tracking" not in a.record(1.0, {})


# --- 5. reach times -------------------------------------------------------------------

def test_reach_time_is_the_first_step_the_centre_is_inside_and_is_kept():
    # Target edge at x = 90; robot 0 starts at x = 50 and drives at 0.376 cm a step:
    # 106 steps give 89.856, 107 give 90.232 -> reached at 107 * 0.04 = 4.28 s.
    target = TargetSpec(100.0, 75.0, 10.0)
    a = arena([(50.0, 75.0, 0.0), (50.0, 20.0, 0.0)], targets=(target,))
    for _ in range(106):
        a.step({0: AHEAD})
    assert a.reach_time == [None, None]
    a.step({0: AHEAD})
    assert a.reach_time[0] == pytest.approx(107 * H)
    # Through and out the far side (x > 110), then back in: the time stays.
    for _ in range(100):
        a.step({0: AHEAD})
    assert not a.inside(0)
    for _ in range(60):  # 127.8 - 60 * 0.376 = 105.2
        a.step({0: BACK})
    assert a.inside(0)
    assert a.reach_time[0] == pytest.approx(107 * H)
    assert a.reach_time[1] is None

    rec = a.record(2.0, {"pose": {"0": 3}})
    assert rec["reach_time_s"] == [4.28, None]
    assert rec["all_reached"] is False
    assert rec["time_to_all_reached_s"] is None
    # Straight-line bound: 40 cm to the edge for robot 0, hypot(50, 55) - 10 for robot 1, at V_MAX.
    far = math.hypot(50.0, 55.0) - 10.0
    assert rec["straight_line_cm"] == [40.0, pytest.approx(far, abs=0.006)]
    assert a.lower_bound() == pytest.approx(far / const.V_MAX)
    assert rec["path_length_cm"][0] == pytest.approx(267 * STEP_FULL, abs=0.006)
    assert rec["path_length_cm"][1] == 0.0
    assert rec["steps"] == 267 and rec["sim_time_s"] == pytest.approx(267 * H)
    assert rec["dropped_total"] == 3


def test_all_reached_time_is_the_last_robot_in():
    target = TargetSpec(100.0, 75.0, 10.0)
    a = arena([(50.0, 75.0, 0.0), (70.0, 75.0, 0.0)], targets=(target,))
    # Both drive at full speed, robot 1 13 cm ahead of robot 0 (beyond its sensors):
    # robot 1 is 20 cm from the edge (in at step 54), robot 0 40 cm (in at step 107).
    for _ in range(120):
        a.step({0: AHEAD, 1: AHEAD})
    rec = a.record(1.0, {})
    assert rec["reach_time_s"] == [pytest.approx(107 * H), pytest.approx(54 * H)]
    assert rec["all_reached"] is True
    assert rec["time_to_all_reached_s"] == pytest.approx(107 * H)


# --- 6. scenario errors ---------------------------------------------------------------

GOOD = """\
name = "t"
[arena]
width = 200.0
height = 150.0
[robots]
count = 3
home = [0.0, 0.0, 50.0, 40.0]
[[targets]]
x = 160.0
y = 110.0
radius = 20.0
[[obstacles]]
rect = [70.0, 30.0, 85.0, 70.0]
[[obstacles]]
rect = [110.0, 85.0, 125.0, 125.0]
[controller]
name = "paper"
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def test_the_good_base_scenario_loads(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert sc.robots == 3
    assert sc.obstacles[1] == Rect(110.0, 85.0, 125.0, 125.0)
    assert sc.targets == (TargetSpec(160.0, 110.0, 20.0),)


@pytest.mark.parametrize(("old", "new", "key", "reason"), [
    ("count = 3", "count = 0", "robots.count", "must be >= 1"),
    ("count = 3", 'count = "six"', "robots.count", "must be an integer"),
    ("radius = 20.0", "radius = 0.5", "targets[0].radius", "must be >= 1.0"),
    ("x = 160.0", "x = 260.0", "targets[0].x", "outside the arena"),
    ("rect = [110.0, 85.0, 125.0, 125.0]", "rect = [110.0, 85.0, 125.0]", "obstacles[1].rect",
     "must have 4 numbers"),
    ("rect = [110.0, 85.0, 125.0, 125.0]", "rect = [125.0, 85.0, 110.0, 125.0]", "obstacles[1].rect",
     "x0 < x1"),
    ("rect = [110.0, 85.0, 125.0, 125.0]", "rect = [110.0, 85.0, 125.0, 160.0]", "obstacles[1].rect",
     "inside the 200.0 x 150.0 cm arena"),
    ('name = "paper"', 'name = "genetic"', "controller.name", "unknown controller 'genetic' (known: paper, improved"),
    ('name = "paper"', 'name = "paper"\nc1 = -1.0', "controller.c1", "must be >= 0.0"),
    ('name = "t"', 'name = "t"\nrobot_count = 6', "robot_count", "unknown key"),
    ("radius = 20.0", "radius = 20.0\ncolour = 1", "targets[0].colour", "unknown key"),
    ("count = 3", "count = 3\nspeed = 1", "robots.speed", "unknown key"),
    ("home = [0.0, 0.0, 50.0, 40.0]", "", "robots.home", "is required"),
])
def test_bad_scenario_names_file_key_and_reason(tmp_path, old, new, key, reason):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    text = str(err.value)
    assert text.startswith(f"{path}: {key}: "), text
    assert reason in text


def test_scenario_without_targets_or_not_toml_is_refused(tmp_path):
    start, end = GOOD.index("[[targets]]"), GOOD.index("[[obstacles]]")
    path = write(tmp_path, GOOD[:start] + GOOD[end:])
    with pytest.raises(ConfigError, match=r"bad\.toml: targets: at least one"):
        load_scenario(path)
    path = write(tmp_path, "name = \n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_scenario(path)
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")


def test_home_too_small_for_the_robots_names_robots_home():
    # 10 x 10 cm leaves centres a 3 x 3 cm square; two robots cannot be 12 cm apart in it.
    sc = scenario(2, home=Rect(0.0, 0.0, 10.0, 10.0), min_spacing=12.0)
    with pytest.raises(ValueError, match=r"test\.toml: robots\.home: cannot place 2 robots"):
        Arena(sc, np.random.default_rng(0))
    # One robot fits.
    Arena(scenario(1, home=Rect(0.0, 0.0, 10.0, 10.0), min_spacing=12.0), np.random.default_rng(0))


# --- 7. shipped scenarios -------------------------------------------------------------

SHIPPED = sorted((ROOT / "scenarios").glob("*.toml")) + sorted((ROOT / "bench" / "scenarios").glob("*.toml"))
PAPER = sorted((ROOT / "scenarios").glob("paper-*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    sc = load_scenario(path)
    assert sc.source == str(path)
    assert sc.targets
    for t in sc.targets:
        assert 0 <= t.x <= sc.limits.width and 0 <= t.y <= sc.limits.height


def test_the_five_paper_scenarios_have_the_papers_figures():
    assert [p.stem for p in PAPER] == ["paper-1-one-target", "paper-2-one-target-obstacles",
                                       "paper-3-two-targets", "paper-4-two-targets-obstacles",
                                       "paper-5-moving-target"]
    for path in PAPER:
        sc = load_scenario(path)
        assert sc.name == path.stem
        assert sc.robots == 6
        assert (sc.limits.width, sc.limits.height) == (200.0, 150.0)
        c = sc.controller
        assert (c.c1, c.c2, c.w) == (1.5, 1.5, 0.5)
        assert c.sample_time == sc.step == 0.04
        assert c.v_max == 9.4
        # The starts fit: six robots placed apart in the home corner, outside the obstacles.
        a = make_arena(sc)
        xy = a.state[:, :2]
        assert all(math.dist(xy[i], xy[j]) >= sc.min_spacing for i in range(6) for j in range(i))
        assert (xy[:, 0] >= sc.home.x0 + R).all() and (xy[:, 0] <= sc.home.x1 - R).all()
    moving = load_scenario(PAPER[4]).targets[0]
    assert (moving.speed, moving.trigger) == (3.0, 15.0)
    assert moving.path[-1] == (30.0, 25.0)


# --- files that are not what they should be (issue 14, item 12) -----------------------

def _not_utf8(tmp_path: Path) -> Path:
    p = tmp_path / "latin1.toml"
    p.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    return p


def _a_directory(tmp_path: Path) -> Path:
    p = tmp_path / "scenario.toml"
    p.mkdir()
    return p


@pytest.mark.parametrize(("make", "reason"), [(_not_utf8, "not UTF-8"), (_a_directory, "is a directory")])
def test_a_file_that_is_not_text_gives_one_line_and_exit_2(tmp_path, capsys, make, reason):
    from swarm import cli

    path = make(tmp_path)
    with pytest.raises(ConfigError, match=reason):
        load_scenario(path)
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and reason in err[0], err


def test_an_unreadable_file_gives_one_line(tmp_path, monkeypatch):
    # Tests may run as root, who reads any file: the refusal is the OS's, so stand in for it.
    path = write(tmp_path, GOOD)

    def refuse(self, *a, **k):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "open", refuse)
    with pytest.raises(ConfigError, match=r"bad\.toml: cannot read: Permission denied"):
        load_scenario(path)


@pytest.mark.parametrize(("rect", "reason"), [
    ("[40.0, 30.0, 60.0, 60.0]", "overlaps the home region robots.home"),
    ("[130.0, 80.0, 190.0, 140.0]", "covers the whole of target 0"),
])
def test_an_obstacle_that_would_sink_the_run_is_named_at_load(tmp_path, rect, reason):
    path = write(tmp_path, GOOD.replace("rect = [110.0, 85.0, 125.0, 125.0]", f"rect = {rect}"))
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert str(err.value).startswith(f"{path}: obstacles[1].rect: obstacle 1 "), err.value
    assert reason in str(err.value)
