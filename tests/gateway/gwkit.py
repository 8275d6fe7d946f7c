"""Gateway fixtures: a simulated XBee on a pty, robots files, the gateway as a child process.

The firmware build helpers and the robotsim client are the firmware tests' own
(tests/firmware/fwkit.py), loaded by path so both suites drive simavr the same way.
"""

from __future__ import annotations

import importlib.util
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from agents import keys
from agents.messages import SensorReport, Stats, WheelCommand
from swarm.launch import Fleet, swarm_cmd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from hil.xbee import SimXBee, address, robots_toml  # noqa: E402, F401  (re-exported to the tests)

_spec = importlib.util.spec_from_file_location("fwkit_for_gateway", HERE.parent / "firmware" / "fwkit.py")
assert _spec and _spec.loader
fw = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fw  # dataclasses look their module up there
_spec.loader.exec_module(fw)

ROOT = HERE.parents[1]


@pytest.fixture
def sim_xbee(tmp_path: Path) -> Iterator[SimXBee]:
    s = SimXBee(tmp_path / "ttyXBEE")
    try:
        yield s
    finally:
        s.close()


def start_gateway(fleet: Fleet, router: str, port: str, robots: Path) -> None:
    fleet.start("gateway", swarm_cmd("gateway", "--port", port, "--robots", str(robots),
                                     "--mode", "client", "--connect", router))


@dataclass
class Seen:
    """What the test's session heard on the gateway's keys, with a lock (zenoh's threads)."""

    lock: threading.Lock
    reports: list[SensorReport]
    stats: list[Stats]

    def last_stats(self) -> Stats | None:
        with self.lock:
            return self.stats[-1] if self.stats else None

    def figure(self, name: str) -> float | None:
        st = self.last_stats()
        return None if st is None else st.figures.get(name)

    def reports_of(self, robot: int) -> list[SensorReport]:
        with self.lock:
            return [r for r in self.reports if r.robot == robot]


@pytest.fixture
def seen(client: zenoh.Session) -> Iterator[Seen]:
    s = Seen(threading.Lock(), [], [])

    def on_report(sample: zenoh.Sample) -> None:
        with s.lock:
            s.reports.append(SensorReport.decode(sample.payload.to_bytes()))

    def on_stats(sample: zenoh.Sample) -> None:
        with s.lock:
            s.stats.append(Stats.decode(sample.payload.to_bytes()))

    subs = [client.declare_subscriber(keys.SENSORS_ALL, on_report),
            client.declare_subscriber(keys.stats_key(keys.ROLE_GATEWAY, 0), on_stats)]
    try:
        yield s
    finally:
        for sub in subs:
            sub.undeclare()


class Publisher:
    """Wheel commands for some robots at 25 Hz from a thread, like agents in real time."""

    def __init__(self, session: zenoh.Session, speeds: dict[int, tuple[float, float]], seq0: int = 1,
                 period: float = 0.040) -> None:
        self.session, self.speeds, self.seq, self.period = session, dict(speeds), seq0, period
        self.stop_event = threading.Event()
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def set(self, robot: int, left: float, right: float) -> None:
        with self.lock:
            self.speeds[robot] = (left, right)

    def _run(self) -> None:
        while not self.stop_event.wait(self.period):
            with self.lock:
                items = list(self.speeds.items())
                self.seq += 1
                seq = self.seq
            for rid, (left, right) in items:
                self.session.put(keys.cmd_key(rid), WheelCommand(rid, seq, left, right).encode())

    def __enter__(self) -> Publisher:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_event.set()
        self.thread.join(timeout=5)
