"""The whole swarm over real Zenoh on loopback: world plus one process per robot."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest
import zenoh
from swarmkit import SCENARIOS, client_args, dump_logs, wait_for

from agents import keys
from agents.messages import Frame
from swarm.launch import swarm_cmd

PAPER1 = SCENARIOS / "paper-1-one-target.toml"
GOOD_SEED = "5"  # a seed whose paper-controller run finishes in ~40 s simulated


@pytest.mark.heavy(24)  # CPU s, children included (bench/suite_cpu.py)
def test_swarm_run_completes_the_one_target_scenario(tmp_path, pictures):
    out = tmp_path / "run"
    proc = subprocess.run(swarm_cmd("run", str(PAPER1), "--out", str(out), "--seed", GOOD_SEED),
                          check=False, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["all_reached"], summary
    assert summary["collisions"] == {"robot_robot": 0, "robot_wall": 0, "robot_obstacle": 0}
    assert len(summary["reach_time_s"]) == summary["robots"] == 6
    assert summary["time_to_all_reached_s"] == max(summary["reach_time_s"])
    assert set(summary["dropped_messages"]) == {f"agent/{i}" for i in range(6)} | {"world/0"}
    assert (out / "trajectories.png").stat().st_size > 10_000
    assert "6/6 robots reached" in proc.stdout


def _start_world_and_agents(fleet, router, out, n=6, seed=GOOD_SEED, stay=()):
    fleet.start("world", swarm_cmd("world", str(PAPER1), "--out", str(out), "--seed", seed,
                                   *client_args(router)))
    for i in range(n):
        fleet.start(f"agent/{i}", swarm_cmd("agent", "--id", str(i), "--scenario", str(PAPER1),
                                            "--seed", seed, *(["--stay"] if i in stay else []), *client_args(router)))


class Frames:
    """The latest frame and every lost-agent notice, as a test process sees them."""

    def __init__(self, session: zenoh.Session) -> None:
        self.last: Frame | None = None
        self.history: list[Frame] = []
        self.gone: dict[str, float] = {}
        self._subs = [
            session.declare_subscriber(keys.FRAME, self._frame),
            session.liveliness().declare_subscriber(keys.ALIVE_AGENTS, self._alive),
        ]

    def _frame(self, sample: zenoh.Sample) -> None:
        self.last = Frame.decode(sample.payload.to_bytes())
        self.history.append(self.last)

    def _alive(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self.gone[str(sample.key_expr)] = time.monotonic()


@pytest.mark.heavy(22)  # CPU s, children included (bench/suite_cpu.py)
def test_killed_agent_leaves_the_rest_finishing_and_its_robot_stopped(fleet, router, client, tmp_path):
    # Started by hand as README's by-hand run is: at the end the world announces it on
    # swarm/end and the agents exit 0 by themselves, except one told --stay.
    frames = Frames(client)
    out = tmp_path / "world"
    _start_world_and_agents(fleet, router, out, stay=(5,))
    wait_for(lambda: frames.last and frames.last.stamp > 3.0, 60, "3 s of simulated time")
    killed_at = time.monotonic()
    fleet.signal("agent/2", signal.SIGKILL)
    key = keys.alive_key(keys.ROLE_AGENT, 2)
    wait_for(lambda: key in frames.gone, 5, "the liveliness token to vanish")
    assert frames.gone[key] - killed_at < 0.1, "a killed agent must be noticed within 100 ms"
    fleet.children["world"].proc.wait(timeout=180)
    assert fleet.children["world"].proc.returncode == 0, dump_logs(fleet)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["lost_agents"] == [2]
    reached = [i for i, t in enumerate(summary["reach_time_s"]) if t is not None]
    assert set(reached) >= {0, 1, 3, 4, 5}, summary
    assert summary["collisions"]["robot_robot"] == 0
    # From one frame after the world saw the loss, robot 2 stays where it stopped.
    after = [f for f in frames.history if f.stamp > 3.5]
    start, end = after[0].pose(2), after[-1].pose(2)
    assert start and end
    assert abs(start.x - end.x) + abs(start.y - end.y) < 1.0, (start, end)
    assert summary["end"] == "all reached" and summary["agents"]["never_appeared"] == []
    wait_for(lambda: all(fleet.children[f"agent/{i}"].proc.poll() is not None for i in (0, 1, 3, 4)), 20,
             "the agents to exit at the end of the run")
    assert [fleet.children[f"agent/{i}"].proc.returncode for i in (0, 1, 3, 4)] == [0] * 4
    assert fleet.children["agent/5"].proc.poll() is None, "--stay keeps an agent running"


def test_a_busy_port_is_the_message_not_see_logs(tmp_path):
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        router = subprocess.run(swarm_cmd("router", "--listen", f"tcp/127.0.0.1:{port}"), capture_output=True,
                                text=True, timeout=60, check=False)
        run = subprocess.run(swarm_cmd("run", str(SCENARIOS / "paper-1-one-target.toml"), "--out",
                                       str(tmp_path / "out"), "--port", str(port)),
                             capture_output=True, text=True, timeout=60, check=False)
    assert router.returncode == 1
    assert "Traceback" not in router.stderr and "Address already in use" in router.stderr, router.stderr
    assert router.stderr.strip().count("\n") == 0, router.stderr
    assert run.returncode == 1
    assert f"127.0.0.1:{port}" in run.stderr and "Address already in use" in run.stderr, run.stderr
