"""Recordings: Foxglove schemas a reader decodes, old files still read, replay paced by
simulated time and stopped by Ctrl-C, `swarm plot` from the recording alone, echo and hz."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory
from swarmkit import SCENARIOS, client_args, wait_for

from agents import keys
from agents.bus import Stop
from agents.messages import Frame, Pose, Target
from swarm import foxglove, recording
from swarm.launch import Fleet, swarm_cmd
from swarm.viewstate import Static
from world.local import run_local
from world.scenario import load_scenario

P4 = SCENARIOS / "paper-4-two-targets-obstacles.toml"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """A short in-process run of paper-4 (two targets, obstacles) recorded to MCAP."""
    sc = dataclasses.replace(load_scenario(P4), time_limit=6.0)
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    log = recording.McapLog(path, Static.of(sc))
    try:
        run_local(sc, None, log.write)
    finally:
        log.close()
    return path, sc


def _decoded(path: Path) -> dict[str, list[tuple[str, object]]]:
    """Every Foxglove channel's messages, decoded from the schema in the file as a reader does."""
    out: dict[str, list[tuple[str, object]]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, _, msg in reader.iter_decoded_messages(
                topics=[foxglove.SCENE_TOPIC, foxglove.POSES_TOPIC]):
            assert channel.message_encoding == "protobuf"
            out.setdefault(channel.topic, []).append((schema.name, msg))
    return out


def test_foxglove_channels_decode_with_their_own_schemas(recorded) -> None:
    path, sc = recorded
    got = _decoded(path)
    fs = recording.frames(path)
    assert len(got[foxglove.SCENE_TOPIC]) == len(got[foxglove.POSES_TOPIC]) == len(fs) == 150
    assert {n for n, _ in got[foxglove.SCENE_TOPIC]} == {"foxglove.SceneUpdate"}
    assert {n for n, _ in got[foxglove.POSES_TOPIC]} == {"foxglove.PosesInFrame"}
    first = {e.id: e for e in got[foxglove.SCENE_TOPIC][0][1].entities}
    assert set(first) == {"arena", "targets", "robots", "gbest"}
    assert len(first["arena"].cubes) == 1 + len(sc.obstacles)  # home region + obstacles
    assert len(first["targets"].cylinders) == len(sc.targets) == 2
    last = {e.id: e for e in got[foxglove.SCENE_TOPIC][-1][1].entities}
    assert "arena" not in last  # drawn once
    assert sorted(t.text for t in last["robots"].texts) == [str(i) for i in range(6)]
    assert len(last["robots"].arrows) == 6
    assert any("gBest T" in t.text for t in last["gbest"].texts)
    # Poses in metres, the frame's robots in id order.
    poses = got[foxglove.POSES_TOPIC][-1][1]
    assert poses.frame_id == foxglove.FRAME_ID
    for p, fp in zip(sorted(fs[-1].poses, key=lambda p: p.robot), poses.poses, strict=True):
        assert fp.position.x == pytest.approx(p.x / 100) and fp.position.y == pytest.approx(p.y / 100)
    assert got[foxglove.SCENE_TOPIC][-1][1].entities[0].timestamp.ToNanoseconds() == round(fs[-1].stamp * 1e9)


def test_the_bus_channels_are_kept_and_read_back_without_the_foxglove_ones(recorded) -> None:
    path, _ = recorded
    topics = {k for k, _, _ in recording.read(path)}
    assert keys.FRAME in topics and keys.cmd_key(0) in topics
    assert not topics & {foxglove.SCENE_TOPIC, foxglove.POSES_TOPIC}


def _old_style(path: Path, n: int = 25, step: float = 0.04) -> list[bytes]:
    """A recording as written before schemas: msgpack channels only, no arena metadata."""
    frames = [Frame(k, k * step, tuple(Pose(i, 20.0 + i * 10 + k, 30.0, 0.0, k * step) for i in range(3)),
                    (Target(0, 150.0, 100.0, 15.0),)).encode() for k in range(n)]
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="pso-swarm")
        ch = w.register_channel(keys.FRAME, "msgpack", schema_id=0)
        for k, data in enumerate(frames):
            w.add_message(ch, log_time=1_000_000 * k, data=data, publish_time=1_000_000 * k)  # 1 ms apart
        w.finish()
    return frames


def test_old_recordings_still_replay_and_plot(tmp_path: Path) -> None:
    path = tmp_path / "old.mcap"
    _old_style(path)
    assert len(recording.frames(path)) == 25
    assert recording.static_of(path) is None
    pic = recording.picture(path)
    assert (pic.width, pic.height) == (160.0, 110.0)  # the extent seen: target centre + 10 cm
    made = recording.plot(path, tmp_path / "plots")
    assert all(p.stat().st_size > 10_000 for p in made)


def test_plot_draws_the_recorded_arena_beside_the_run_not_over_its_pictures(recorded, tmp_path: Path) -> None:
    path, sc = recorded
    pic = recording.picture(path)
    assert (pic.width, pic.height) == (200.0, 150.0)
    assert pic.obstacles == [(r.x0, r.y0, r.x1, r.y1) for r in sc.obstacles]
    assert pic.home == (sc.home.x0, sc.home.y0, sc.home.x1, sc.home.y1)
    run = tmp_path / "run"
    run.mkdir()
    rec = run / "run.mcap"
    rec.write_bytes(path.read_bytes())
    (run / "trajectories.png").write_bytes(b"the run's own")
    p = subprocess.run(swarm_cmd("plot", str(rec)), check=False, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert (run / "trajectories.png").read_bytes() == b"the run's own"
    assert (run / "run-plot" / "trajectories.png").stat().st_size > 10_000


class _Pub:
    def __init__(self, log: list[tuple[str, float]], key: str) -> None:
        self.log, self.key = log, key

    def put(self, payload: bytes) -> None:
        self.log.append((self.key, time.monotonic()))

    def undeclare(self) -> None:
        pass


class _Session:
    """Enough of a zenoh session to watch when replay publishes."""

    def __init__(self) -> None:
        self.log: list[tuple[str, float]] = []

    def declare_publisher(self, key: str, **_: object) -> _Pub:
        return _Pub(self.log, key)


def test_replay_is_paced_by_simulated_time_not_the_recorder_clock(tmp_path: Path) -> None:
    path = tmp_path / "old.mcap"
    _old_style(path, n=26)  # 1.0 s simulated, recorded within 25 ms of wall clock
    s = _Session()
    t0 = time.monotonic()
    assert recording.replay(s, path, 4.0, Stop()) == 26  # type: ignore[arg-type]
    for k, (_, at) in enumerate(s.log):
        assert at - t0 >= k * 0.04 / 4.0 - 1e-3  # never early: 1 s simulated takes >= 0.25 s at 4x
    s2 = _Session()
    recording.replay(s2, path, 0.0, Stop())  # type: ignore[arg-type]
    assert len(s2.log) == 26


def test_replay_exits_130_on_sigint(tmp_path: Path, fleet: Fleet, router: str, client) -> None:
    path = tmp_path / "slow.mcap"
    _old_style(path, n=500, step=0.2)  # 100 s simulated
    got: list[bytes] = []
    sub = client.declare_subscriber(keys.FRAME, lambda s: got.append(s.payload.to_bytes()))
    try:
        fleet.start("replay", swarm_cmd("replay", str(path), "--speed", "1", *client_args(router)))
        wait_for(lambda: got, 20, "the first replayed frame")
        fleet.signal("replay", signal.SIGINT)
        assert fleet.children["replay"].proc.wait(20) == 130
    finally:
        sub.undeclare()
    assert len(got) < 500


def test_echo_prints_decoded_messages_and_hz_their_rate(fleet: Fleet, router: str, client) -> None:
    fleet.start("echo", swarm_cmd("echo", keys.FRAME, "--count", "3", *client_args(router)))
    fleet.start("hz", swarm_cmd("hz", keys.ROOT + "/**", "--count", "40", "--window", "0.2", *client_args(router)))
    frame = Frame(7, 1.5, (Pose(2, 10.0, 20.0, 0.5, 1.5),), ()).encode()

    def publish() -> bool:
        client.put(keys.FRAME, frame)
        client.put(keys.cmd_key(2), b"junk")
        return all(fleet.children[n].proc.poll() is not None for n in ("echo", "hz"))

    wait_for(publish, 30, "echo and hz to see their messages and exit", step=0.02)
    assert fleet.children["echo"].proc.returncode == 0 and fleet.children["hz"].proc.returncode == 0
    logs = fleet.log_dir
    assert logs is not None
    lines = [json.loads(x) for x in (logs / "echo.log").read_text().splitlines() if x.startswith("{")]
    assert len(lines) == 3
    assert lines[0]["key"] == keys.FRAME and lines[0]["type"] == "Frame" and lines[0]["seq"] == 7
    assert lines[0]["poses"][0]["robot"] == 2
    hz_out = (logs / "hz.log").read_text()
    assert f"{keys.FRAME}: " in hz_out and " Hz" in hz_out and keys.cmd_key(2) in hz_out


def test_a_run_closes_its_recording_only_after_the_worlds_end_announcement(tmp_path, monkeypatch, capsys):
    """Under load the world exits with its last frames still queued for the recorder; `swarm run`
    waits for the end announcement (the last thing the world says) before closing the file."""
    import threading

    from agents.messages import RunEnd
    from swarm import run

    log = recording.McapLog(tmp_path / "late.mcap")
    late = threading.Timer(0.3, lambda: log.write(keys.END, RunEnd("time_limit", 1.0).encode(), 1))
    late.start()
    run._drain(log)
    assert log.ended and capsys.readouterr().err == ""
    log.close()
    monkeypatch.setattr(run, "RECORD_DRAIN", 0.2)
    never = recording.McapLog(tmp_path / "cut.mcap")
    never.write(keys.FRAME, b"\x80", 1)
    run._drain(never)
    never.close()
    assert not never.ended and "misses the run's end" in capsys.readouterr().err
