"""Hardware in the loop, whole runs: router, agents, the real gateway process, the world with
every body's firmware in simavr and the radio model between. Lockstep: every figure below is
SIMULATED time, whatever the machine's load.

paper-1 and paper-2 run to the end (29.5 s and 46.8 s simulated; ~12 s and ~19 s wall here):
no shortened limit was needed, because the firmware sleeps between interrupts and simavr skips
a sleeping core's idle cycles (3x real time with six MCUs on two cores).

The runs host their agents in one process (HOSTED): what these tests check is the firmware, the
radio and the gateway, and a lockstep run's summary is the same with one agent a process
(paper-2, seed 1: every simulated figure equal; only wall-clock ones such as latencies and the
gateway's superseded repeats differ). Five agent processes fewer: ~45 % of a run's CPU."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from agents import keys
from agents.bus import session_for
from agents.config import ZenohConfig
from agents.messages import Frame
from swarm.launch import Fleet, free_port, swarm_cmd, wait_port
from swarm.run import RunConfig, run
from world.local import run_local
from world.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from swarmkit import SCENARIOS, dump_logs, near_paper_1, wait_for

SHORT = """name = "hil-short"
seed = {seed}
time_limit = {limit}
[arena]
width = 200.0
height = 150.0
[robots]
count = 2
home = [0.0, 0.0, 50.0, 40.0]
min_spacing = 12.0
[[targets]]
x = {tx}
y = 110.0
radius = 25.0
[controller]
name = "paper"
[clock]
mode = "lockstep"
"""


HOSTED = 6  # agents a process: all of a run's robots in one (RunConfig.per_process)


def short(tmp_path: Path, limit: float = 4.0, seed: int = 1, tx: float = 160.0) -> Path:
    p = tmp_path / "short.toml"
    p.write_text(SHORT.format(limit=limit, seed=seed, tx=tx))
    return p


def firmware_clean(s: dict) -> None:
    h = s["hil"]
    assert h["missed_commands"] == h["frames_missing"] == h["reports_missing"] == 0, h
    assert h["radio"]["lost"] == 0 and h["radio"]["delivered"] > 0
    for r in h["robots"]:
        assert r["frames_rejected"] == 0 and r["watchdog_resets"] == 0, r
        assert r["frames_in"] >= s["steps"] - 2  # one command a step (unicast), reached the UART
    assert s["dropped_total"] == 0


def hil_clean(s: dict) -> None:
    """A whole HIL run: everyone reached without touching, the firmware clean, the reflex ran."""
    assert s["mode"] == "hil" and s["all_reached"], s["reach_time_s"]
    assert s["collisions"]["robot_obstacle"] == 0 and s["collisions"]["robot_robot"] == 0
    firmware_clean(s)
    assert sum(r["reflex_interrupts"] for r in s["hil"]["robots"]) > 0  # Table 1 ran in the firmware
    assert 0 < s["hil"]["radio"]["air_use"] < 1


# paper-1 runs whole in HIL in the camera test below (the same run, with the tracker's poses),
# which asserts hil_clean too; a second paper-1 run here without the camera cost ~50 CPU s
# for no check the camera run and paper-2 here do not make.
@pytest.mark.heavy(45)  # CPU s, children included (bench/suite_cpu.py)
def test_paper_runs_in_hil_lockstep(tmp_path: Path, hil_build: Path):
    path = SCENARIOS / "paper-2-one-target-obstacles.toml"
    s = run(RunConfig(path, tmp_path / "out", hil=True, hil_build=hil_build, per_process=HOSTED))
    hil_clean(s)
    # Against the pure simulation of the same seed: all reached in both, the time to all reached
    # within 50 % and the mean reach time within 25 % (seed 1: paper-2 46.8 s vs 44.6 s, mean
    # 37.5 s vs 32.9 s; paper-1 when it ran here: 29.5 s vs 40.3 s, mean 22.4 s vs 22.6 s).
    # They differ because a command reaches the firmware ~6-9 ms into its step (radio latency,
    # air time, 23 bytes at 38400 baud), speeds are quantised to mm/s and to duty /255, the
    # agents see sensors one report later, and the firmware's reflex starts at the pin edge
    # instead of on the step grid; PSO amplifies those small differences after the first reflex.
    pure, _ = run_local(load_scenario(path))
    assert pure["all_reached"]
    t_hil, t_pure = s["time_to_all_reached_s"], pure["time_to_all_reached_s"]
    assert abs(t_hil - t_pure) <= 0.5 * t_pure, (t_hil, t_pure)
    mean = sum(s["reach_time_s"]) / s["robots"], sum(pure["reach_time_s"]) / pure["robots"]
    assert abs(mean[0] - mean[1]) <= 0.25 * mean[1], mean


@pytest.mark.heavy(60)  # CPU s, children included (bench/suite_cpu.py)
@pytest.mark.timeout(600)  # ~300 s wall at load 15 (measured): the run is long, not stuck
def test_paper_1_with_the_camera_in_the_loop(tmp_path: Path, hil_build: Path):
    """--hil --camera: the world renders every step, the real tracker process finds the robots in
    it and publishes the frames the agents steer by. It runs under paper-1's own time limit
    (300 s simulated), since all reached is what says the tracker's poses are good enough to
    steer by; the run ends there. Every frame costs the same (~60 ms of CPU: render, JPEG both
    ways, detection), so the test's cost is its length: paper-1 with the target nearer home
    (swarmkit.near_paper_1) ends at 20.1 s simulated with seed 10 (502 frames; 30.6 s, 766
    frames, on paper-1 itself, and seed 12, not tuned on, 21.8 s), still starting every robot
    in the image's most distorted corner and crossing to its middle."""
    s = run(RunConfig(near_paper_1(tmp_path), tmp_path / "out", seed=10, hil=True,
                      hil_build=hil_build, camera=True, per_process=HOSTED))
    hil_clean(s)
    tr = s["tracker"]
    assert tr["frames"] == s["steps"] and tr["frames_missing"] == 0, tr  # one tracked frame a step
    assert tr["tracker"]["frames"] == s["steps"] and tr["tracker"]["bad_images"] == 0, tr
    assert tr["detection_rate"] >= 0.98, tr
    assert tr["pose_error_mm"]["p95"] <= 2.0, tr
    assert s["hil"]["missed_commands"] == 0 and s["dropped_total"] == 0


def test_hil_lockstep_is_reproducible(tmp_path: Path, hil_build: Path):
    sc = short(tmp_path, limit=3.0, seed=5)
    a = run(RunConfig(sc, tmp_path / "a", hil=True, hil_build=hil_build, per_process=HOSTED))
    b = run(RunConfig(sc, tmp_path / "b", hil=True, hil_build=hil_build, per_process=HOSTED))
    for k in ("path_length_cm", "reflex_steps", "steps", "collisions"):
        assert a[k] == b[k], k
    assert a["hil"]["radio"] == b["hil"]["radio"] and a["hil"]["robots"] == b["hil"]["robots"]
    assert sum(a["path_length_cm"]) > 10  # they drove
    firmware_clean(a)


def test_hil_runs_on_the_wall_clock(tmp_path: Path, hil_build: Path):
    """--hil --realtime: the world ticks every H of wall time, simavr and the radio model advance
    one step a tick, the gateway forwards on its own cadence. Nothing here is timed: the figures
    are counts, which do not depend on how late a tick came on a loaded machine."""
    s = run(RunConfig(short(tmp_path, limit=2.0), tmp_path / "out", clock="realtime", hil=True,
                      hil_build=hil_build, per_process=HOSTED))
    h = s["hil"]
    assert s["mode"] == "hil" and s["clock"] == "realtime" and s["steps"] == 50
    assert sum(s["path_length_cm"]) > 5  # they drove on the commands that came over the radio
    assert h["radio"]["lost"] == 0 and h["radio"]["delivered"] > 0 and h["gateway"]["reports"] > 0
    for r in h["robots"]:
        assert r["frames_rejected"] == 0 and r["watchdog_resets"] == 0, r
        assert r["frames_in"] > 0
    assert s["dropped_total"] == 0


def test_packed_mode_runs_over_one_broadcast_a_step_reproducibly(tmp_path: Path, hil_build: Path):
    """Packed lockstep twice, same seed: the gateway broadcasts a step as soon as it holds every
    robot's command and numbers it by the step, so what goes on the air, and so the whole run,
    does not depend on the wall clock (its 40 ms cadence only adds superseded repeats)."""
    cfg = tmp_path / "hil.toml"
    cfg.write_text('[radio]\nmode = "packed"\n')
    sc = short(tmp_path, limit=2.0, seed=5)
    s = run(RunConfig(sc, tmp_path / "a", hil=True, hil_config=cfg, hil_build=hil_build, per_process=HOSTED))
    b = run(RunConfig(sc, tmp_path / "b", hil=True, hil_config=cfg, hil_build=hil_build, per_process=HOSTED))
    for k in ("path_length_cm", "reflex_steps", "steps", "collisions", "reach_time_s"):
        assert s[k] == b[k], k
    assert s["hil"]["radio"] == b["hil"]["radio"] and s["hil"]["robots"] == b["hil"]["robots"]
    h = s["hil"]
    assert h["radio_mode"] == "packed" and h["frames_missing"] == 0
    reports = h["gateway"]["reports"]
    assert h["radio"]["frames"] == pytest.approx(s["steps"] + reports, abs=4)  # one broadcast a step + reports
    assert all(r["frames_in"] >= s["steps"] - 2 for r in h["robots"])  # each robot heard the broadcasts
    assert sum(s["path_length_cm"]) > 5


def test_faults_dropout_stall_garbage(tmp_path: Path, hil_build: Path):
    cfg = tmp_path / "hil.toml"
    cfg.write_text("[[dropout]]\nrobot = 0\nat_s = 1.0\nfor_s = 1.0\n"
                   "[[stall]]\nrobot = 1\nat_s = 2.5\n"
                   "[[garbage]]\nat_s = 3.5\nbytes = 300\nframes = 6\n")
    s = run(RunConfig(short(tmp_path, limit=5.0), tmp_path / "out", hil=True, hil_config=cfg, hil_build=hil_build,
                      per_process=HOSTED))
    h = s["hil"]
    # Radio dropout: the firmware stops the motors within 200 ms, and they run again when it returns.
    d = h["dropouts"][0]
    assert d["stopped_after_s"] is not None and d["stopped_after_s"] <= 0.200, d
    assert d["moving_again_after_s"] is not None and d["moving_again_after_s"] <= 0.1, d
    assert h["radio"]["dropped_out"] >= 25 + 4  # a second of commands (25 Hz) and reports (5 Hz) not carried
    # A hung main loop: the watchdog resets the robot (counted), its motors stop, and it drives on.
    st = h["stalls"][0]
    assert h["robots"][1]["watchdog_resets"] == 1 and h["robots"][1]["stalls_injected"] == 1
    assert h["robots"][0]["watchdog_resets"] == 0
    assert st["stopped_after_s"] is not None and st["stopped_after_s"] <= 0.075, st
    assert st["moving_again_after_s"] is not None and st["moving_again_after_s"] <= 0.2, st
    # Garbage: every junk payload was rejected by every firmware (none applied), the gateway
    # counted the noise on its line and kept going.
    for r in h["robots"]:
        assert r["bad_type"] + r["bad_length"] == 6, r
    gw = h["gateway"]
    assert gw["garbage_bytes"] + gw["bad_frames"] > 0, gw
    assert h["reports_missing"] == 0 and s["steps"] == 125


BACKOFF = 0.3  # s wall the supervisor waits before restarting a process that died
SITE = """name = "hil-up"
run_dir = "{rd}"
[router]
listen = ["tcp/127.0.0.1:{port}"]
[pose]
source = "world"
scenario = "{sc}"
hil = true
hil_build = "{build}"
[supervise]
backoff_first = {backoff}
"""


def _moving(frames: list[Frame], since: int, robot: int) -> bool:
    later = [f for f in frames if f.seq >= since]
    if len(later) < 2:
        return False
    a, b = later[0].pose(robot), later[-1].pose(robot)
    return a is not None and b is not None and abs(a.x - b.x) + abs(a.y - b.y) > 0.5


def test_gateway_killed_and_restarted_by_swarm_up(tmp_path: Path, hil_build: Path, fleet: Fleet):
    """`swarm up` of a HIL site; the gateway is SIGKILLed mid-run and the supervisor restarts it.
    Asserted in the loop, from the firmware bodies' own motor log (simulated time): every robot
    stopped within the firmware's 200 ms command timeout of the gateway going, and drove again
    once it was back. While the gateway is gone lockstep is paced to the wall clock, so its
    restart (the supervisor's backoff plus the gateway's start, 0.45-2 s wall) lasts about as long
    simulated: at least the backoff, less a step."""
    rd, port = tmp_path / "run", free_port()
    site = tmp_path / "site.toml"
    site.write_text(SITE.format(rd=rd, port=port, sc=short(tmp_path, limit=9.0, tx=190.0), build=hil_build,
                                backoff=BACKOFF))
    fleet.start("up", swarm_cmd("up", str(site)))
    wait_port(port)
    frames: list[Frame] = []
    with session_for(ZenohConfig(mode="client", connect=(f"tcp/127.0.0.1:{port}",))) as client:
        sub = client.declare_subscriber(keys.FRAME, lambda smp: frames.append(Frame.decode(smp.payload.to_bytes())))
        try:
            wait_for(lambda: len(frames) > 25 and _moving(frames, 12, 0) and _moving(frames, 12, 1), 60,
                     "robots driving")
            state = json.loads((rd / "state.json").read_text())
            os.kill(int(state["processes"]["gateway"]["pid"]), signal.SIGKILL)  # ours: swarm up started it
            assert fleet.children["up"].proc.wait(timeout=120) == 0
        except (AssertionError, subprocess.TimeoutExpired):
            print(dump_logs(fleet), (rd / "supervise.log").read_text(errors="replace") if rd.exists() else "")
            raise
        finally:
            sub.undeclare()
    assert "gateway restarted as pid" in (rd / "supervise.log").read_text()
    s = json.loads((rd / "world" / "summary.json").read_text())
    (out,) = s["hil"]["gateway_outages"]
    assert out["back_s"] is not None and out["back_s"] - out["down_s"] > BACKOFF - 0.04, out  # paced, not frozen
    for stopped, again in zip(out["stopped_after_s"], out["moving_again_after_s"], strict=True):
        assert stopped is not None and stopped <= 0.2 + 0.04, out  # the firmware's timeout (+ a step)
        assert again is not None and again <= 0.1, out  # after the first frame through the new gateway
    assert s["hil"]["missed_commands"] == 0 and s["sim_time_s"] == 9.0
