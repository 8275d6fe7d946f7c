"""`swarm world --hil`: the world node with firmware bodies (hil/node.py) on the Zenoh runner.

The same runner as `swarm world` (agents/zrunner.py); all this adds is the I/O a
node must not do: building the firmware and the simavr harness, one `robotsim`
per robot, the simulated coordinator on a pty for the real gateway, the
camera's renderer, and the run's files. Every simulator and the pty are closed
on every exit path.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.bus import Stop
from agents.config import ZenohConfig
from agents.const import READY_TIMEOUT
from agents.zrunner import ZenohRunner
from hil import robotsim as rs
from hil.bodies import FirmwareBodies
from hil.config import HilConfig
from hil.link import RadioBodies
from hil.node import HilWorldNode
from hil.xbee import SimXBee
from world.core import WorldOptions
from world.node import RunProgress
from world.scenario import Scenario

PORT_NAME = "ttyXBEE"  # the coordinator's pty, as a symlink in the run directory
ROBOTS_NAME = "robots.toml"  # the gateway's robots file for the run


def port_path(out: Path) -> Path:
    return out / PORT_NAME


@dataclass(frozen=True)
class HilWorldConfig:
    scenario: Scenario
    zenoh: ZenohConfig
    out: Path
    hil: HilConfig
    build: Path  # where the firmware and harness are built
    ready_timeout: float = READY_TIMEOUT  # s wall
    progress: bool = True
    camera: bool = False  # the real tracker reads rendered images (hil/camera.py) and publishes the frames


def run(cfg: HilWorldConfig, stop: Stop) -> dict[str, Any]:
    sc, n = cfg.scenario, cfg.scenario.robots
    cfg.out.mkdir(parents=True, exist_ok=True)  # the coordinator's pty link goes there (swarm up: RUN/world)
    harness = rs.build_harness(cfg.build)
    elves = [rs.build_robot(cfg.build, i) for i in range(n)]
    hang = [rs.symbol(e, rs.HANG_SYMBOL) for e in elves]
    camera = None
    if cfg.camera:
        from hil.camera import Camera  # OpenCV only for --camera: it costs the world's start-up

        camera = Camera(cfg.out, sc)
    sims: list[rs.RobotSim] = []
    xbee = SimXBee(port_path(cfg.out))
    try:
        sims += [rs.RobotSim(harness, e) for e in elves]
        bodies = FirmwareBodies(sims, hang, cfg.hil.slice)
        for stall in cfg.hil.stalls:
            bodies.stall(stall.robot, stall.at)
        link = RadioBodies(cfg.hil, sc.seed, bodies, xbee)
        opts = WorldOptions(ready_timeout=cfg.ready_timeout, epoch=time.time_ns())
        node = HilWorldNode(sc, opts, link, camera, RunProgress() if cfg.progress else None)
        ZenohRunner([node], cfg.zenoh, stop).run()
    finally:
        for sim in sims:
            sim.close()
        xbee.close()
    summary = node.summary
    assert summary is not None
    from world.runout import write_run

    write_run(cfg.out, node.arena, summary)
    return summary


def main(cfg: HilWorldConfig) -> int:
    summary = run(cfg, Stop().install())
    return 0 if summary["steps"] > 0 else 1
