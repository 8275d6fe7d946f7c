"""`swarm run`: a router, the world and one agent process per robot, on loopback.

The router only forwards; nothing here computes for the robots. The run ends
when the world does (all reached or the time limit); a child that dies before
that ends the run with an error naming it.
"""

from __future__ import annotations

import json
import signal
import socket
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.bus import session_for
from agents.config import ConfigError, ZenohConfig
from agents.const import RECORD_DRAIN
from swarm.launch import Fleet, free_port, swarm_cmd, wait_port
from swarm.recording import McapLog, recording
from swarm.viewstate import Static
from world.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class RunConfig:
    scenario: Path
    out: Path
    seed: int | None = None
    clock: str | None = None  # lockstep | realtime; default from the scenario
    port: int | None = None  # router port; default a free one
    record: Path | None = None  # MCAP file of all bus traffic
    per_process: int = 1  # agents hosted by one agent process
    in_process: bool = False  # the fast mode: world/local.py, no processes, no network
    hil: bool = False  # hardware in the loop: firmware in simavr, the real gateway, a radio model
    hil_config: Path | None = None
    hil_build: Path | None = None  # firmware build directory; default OUT/firmware
    camera: bool = False  # with hil: rendered images through the real tracker (hil/camera.py)


class RunFailed(RuntimeError):
    pass


def run(cfg: RunConfig) -> dict[str, Any]:
    sc = load_scenario(cfg.scenario, cfg.seed, cfg.clock)  # fail here, before any process starts
    if cfg.camera and not cfg.hil:
        raise ConfigError("--camera runs with --hil (the world renders images only in hardware-in-the-loop runs)")
    if cfg.in_process:
        return _run_in_process(cfg, sc)
    hil = _hil_args(cfg, sc)
    port = cfg.port or free_port()
    if cfg.port:
        _check_free(port)
    endpoint = f"tcp/127.0.0.1:{port}"
    common = ["--connect", endpoint, "--mode", "client"]
    seed = ["--seed", str(sc.seed)]
    clock = ["--realtime" if sc.clock == "realtime" else "--lockstep"]
    cfg.out.mkdir(parents=True, exist_ok=True)
    summary_path = cfg.out / "summary.json"
    summary_path.unlink(missing_ok=True)
    rig = _camera_rig(cfg, sc)  # written before the world and the tracker start: both read it
    with Fleet(log_dir=cfg.out / "logs") as fleet, ExitStack() as stack:
        fleet.start("router", swarm_cmd("router", "--listen", endpoint))
        wait_port(port)
        if cfg.record is not None:
            # Subscribed before the world starts, so the first frame is in the file.
            session = stack.enter_context(session_for(ZenohConfig(mode="client", connect=(endpoint,))))
            log = stack.enter_context(recording(session, cfg.record, Static.of(sc)))
        fleet.start("world", swarm_cmd("world", str(cfg.scenario), "--out", str(cfg.out), *common, *seed,
                                       *clock, *hil), show_stderr=True)
        if cfg.hil:
            _start_gateway(fleet, cfg, sc, common)
        if rig is not None:
            from tracker.node import LOCKSTEP

            fleet.start("tracker", swarm_cmd("tracker", "track", "--camera", LOCKSTEP, "--arena", str(rig[0]),
                                             "--calibration", str(rig[1]), *common))
        for i in range(0, sc.robots, cfg.per_process):
            ids = f"{i}-{min(i + cfg.per_process, sc.robots) - 1}"
            which = ["--id", str(i)] if cfg.per_process == 1 else ["--ids", ids]
            fleet.start(f"agent/{i}" if cfg.per_process == 1 else f"agents/{ids}",
                        swarm_cmd("agent", *which, "--scenario", str(cfg.scenario), *common, *seed))
        while True:
            done = dict(fleet.exited())
            if "world" in done:
                if done["world"] != 0:
                    raise RunFailed(f"the world exited with code {done['world']}; see {cfg.out}/logs")
                if cfg.record is not None:
                    _drain(log)
                break
            # Agents exit 0 once the world announces the end, maybe before it has exited.
            crashed = sorted(n for n, code in done.items() if n != "world" and code != 0)
            if crashed:
                names = ", ".join(f"{n} (exit code {done[n]}: {fleet.tail(n) or 'no output'})" for n in crashed)
                raise RunFailed(f"{names} died before the run ended; see {cfg.out}/logs")
            time.sleep(0.05)
    return dict(json.loads(summary_path.read_text()))


def _drain(log: McapLog) -> None:
    """The world has exited, but under load its last frames can still be queued for the recorder
    (it writes on zenoh's thread): closing now would cut the file's tail (464 of 500 frames, seen)."""
    deadline = time.monotonic() + RECORD_DRAIN
    while not log.ended and time.monotonic() < deadline:
        time.sleep(0.02)
    if not log.ended:
        print(f"warning: {log.path} misses the run's end: its last {RECORD_DRAIN:.0f} s brought no end "
              f"announcement ({log.frames} frames recorded)", file=sys.stderr)


def _check_free(port: int) -> None:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            raise RunFailed(f"cannot start the router on 127.0.0.1:{port}: {exc.strerror}; "
                            "choose another --port, or leave it out for a free one") from None


def _hil_args(cfg: RunConfig, sc: Scenario) -> list[str]:
    if not cfg.hil:
        return []
    from hil.config import load_hil_config

    load_hil_config(cfg.hil_config, sc.robots)  # fail here, before any process starts
    out = ["--hil", "--hil-build", str(cfg.hil_build or cfg.out / "firmware")]
    return out + (["--hil-config", str(cfg.hil_config)] if cfg.hil_config else []) + (
        ["--camera"] if cfg.camera else [])


def _start_gateway(fleet: Fleet, cfg: RunConfig, sc: Scenario, common: list[str]) -> None:
    """The real gateway on the world's simulated coordinator; it retries until the pty exists."""
    from hil import world as hil_world
    from hil.config import load_hil_config
    from hil.xbee import robots_toml

    robots = robots_toml(cfg.out / hil_world.ROBOTS_NAME, list(range(sc.robots)),
                         load_hil_config(cfg.hil_config, sc.robots).mode)
    fleet.start("gateway", swarm_cmd("gateway", "--port", str(hil_world.port_path(cfg.out)),
                                     "--robots", str(robots), *common))


def _camera_rig(cfg: RunConfig, sc: Scenario) -> tuple[Path, Path] | None:
    """The arena file and calibration the world renders with and the real tracker reads."""
    if not cfg.camera:
        return None
    from hil.camera import write_rig

    return write_rig(cfg.out, sc)


def _run_in_process(cfg: RunConfig, sc: Scenario) -> dict[str, Any]:
    from world.local import run_local

    if cfg.record is None:
        return run_local(sc, cfg.out)[0]
    log = McapLog(cfg.record, Static.of(sc))
    try:
        return run_local(sc, cfg.out, log.write)[0]
    finally:
        log.close()


def describe(summary: dict[str, Any], out: Path) -> str:
    reached = sum(t is not None for t in summary["reach_time_s"])
    coll = summary["collisions"]
    lines = [
        f"{summary['scenario']} (seed {summary['seed']}, {summary['controller']} controller, "
        f"{summary['clock']}): {reached}/{summary['robots']} robots reached"
        + (f", all by {summary['time_to_all_reached_s']:.1f} s" if summary["all_reached"] else ""),
        f"  collisions: robot-robot {coll['robot_robot']}, robot-wall {coll['robot_wall']}, "
        f"robot-obstacle {coll['robot_obstacle']}",
        f"  {summary['sim_time_s']:.1f} s simulated in {summary['wall_time_s']:.1f} s wall "
        f"({summary['steps']} steps), dropped messages {summary['dropped_total']}",
        f"  wrote {out / 'summary.json'}, {out / 'trajectories.png'} and {out / 'snapshots.png'}",
    ]
    return "\n".join(lines)


def main(cfg: RunConfig) -> int:
    # SIGTERM (and a SIGINT a background shell left ignored) must unwind through the
    # Fleet, which stops every child: they run in process groups of their own.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        summary = run(cfg)
    except RunFailed as exc:
        print(f"swarm run: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("swarm run: interrupted; every process stopped", file=sys.stderr)
        return 130
    print(describe(summary, cfg.out))
    return 0
