"""The tracker, reading a video file, feeds an agent process over real Zenoh (issue 6,
test 3): router hub, tracker and agent as clients, the test listening as a third."""

from __future__ import annotations

import threading

import zenoh
from swarmkit import wait_for
from trackerkit import arena, arena_file, calibration_file, write_video

from agents import keys
from agents.messages import Frame, WheelCommand
from swarm.launch import swarm_cmd

FRAMES = 40


def test_tracker_frames_reach_an_agent_which_answers_them(tmp_path, fleet, router, client):
    a = arena()
    video = tmp_path / "arena.avi"
    rig, _ = write_video(video, a, FRAMES, seed=67, hidden=lambda k, r: False)
    site = arena_file(tmp_path)
    conn = ["--mode", "client", "--connect", router]
    lock = threading.Lock()
    frames: list[Frame] = []
    commands: list[WheelCommand] = []

    def on_frame(sample: zenoh.Sample) -> None:
        with lock:
            frames.append(Frame.decode(sample.payload.to_bytes(), a.limits))

    def on_cmd(sample: zenoh.Sample) -> None:
        with lock:
            commands.append(WheelCommand.decode(sample.payload.to_bytes()))

    subs = [client.declare_subscriber(keys.FRAME, on_frame), client.declare_subscriber(keys.cmd_key(0), on_cmd)]
    try:
        fleet.start("agent", swarm_cmd("agent", "--id", "0", "--scenario", str(site), *conn))
        wait_for(lambda: list(client.liveliness().get(keys.alive_key(keys.ROLE_AGENT, 0), timeout=0.5)),
                 20, "the agent's liveliness token")
        tracker = fleet.start("tracker", swarm_cmd(
            "tracker", "--camera", str(video), "--arena", str(site),
            "--calibration", str(calibration_file(tmp_path, rig.intrinsics)), *conn))
        wait_for(lambda: tracker.proc.poll() is not None, 60, "the tracker to finish the video")
        assert tracker.proc.returncode == 0
        wait_for(lambda: len(commands) >= FRAMES - 5, 10, "the agent's answers")
        with lock:
            got_frames, got_cmds = list(frames), list(commands)
    finally:
        for s in subs:
            s.undeclare()
    assert len(got_frames) >= FRAMES - 5  # the first few may go before the links settle
    assert all(len(f.poses) == a.robots and f.targets == a.targets for f in got_frames)
    assert [f.seq for f in got_frames] == sorted(f.seq for f in got_frames)
    # The agent answers each frame with a command for that frame; moving means it saw its
    # own pose fresh (a stale pose makes it stand still).
    assert {c.seq for c in got_cmds} <= {f.seq for f in got_frames} | set(range(FRAMES))
    assert any(c.left != 0 or c.right != 0 for c in got_cmds)
