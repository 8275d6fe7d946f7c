"""Start, watch and stop the processes of one run on this machine.

Each child gets its own process group, so a signal for the run reaches every
process it started and nothing else; every child is reaped on every exit path.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from agents.const import PROCESS_STOP_GRACE, READY_TIMEOUT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def host_port(endpoint: str) -> tuple[str, int]:
    """(host, port) of a zenoh endpoint such as tcp/10.0.0.1:7447 or tls/[::1]:7447#..."""
    addr = endpoint.split("/", 1)[1].split("#", 1)[0]
    host, _, port = addr.rpartition(":")
    return host.strip("[]"), int(port)


def wait_port(where: int | str, timeout: float = READY_TIMEOUT) -> None:
    """Until something accepts TCP connections on a port of 127.0.0.1 or at an endpoint."""
    host, port = ("127.0.0.1", where) if isinstance(where, int) else host_port(where)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection((host, port), timeout=0.2):
            return
        time.sleep(0.02)
    raise TimeoutError(f"nothing listening on {host}:{port} after {timeout:.0f} s")


def swarm_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm.cli", *args]


@dataclass
class Child:
    name: str
    proc: subprocess.Popen[bytes]
    log: IO[bytes] | None = None


@dataclass
class Fleet:
    """The children of one run, by name."""

    log_dir: Path | None = None
    children: dict[str, Child] = field(default_factory=dict)

    def start(self, name: str, argv: list[str], show_stderr: bool = False, append: bool = False) -> Child:
        """`append` keeps the log of an earlier process of that name (a restart)."""
        log = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log = (self.log_dir / f"{name.replace('/', '-')}.log").open("ab" if append else "wb")
        err = None if show_stderr else (log or subprocess.DEVNULL)
        proc = subprocess.Popen(argv, stdout=log or subprocess.DEVNULL, stderr=err,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        child = Child(name, proc, log)
        self.children[name] = child
        return child

    def exited(self) -> list[tuple[str, int]]:
        return [(c.name, rc) for c in self.children.values() if (rc := c.proc.poll()) is not None]

    def tail(self, name: str) -> str:
        """The last line a child wrote to its log: usually why it died."""
        if self.log_dir is None:
            return ""
        try:
            lines = (self.log_dir / f"{name.replace('/', '-')}.log").read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return next((line.strip() for line in reversed(lines) if line.strip()), "")

    def signal(self, name: str, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.children[name].proc.pid, sig)

    def stop(self, names: list[str] | None = None, grace: float = PROCESS_STOP_GRACE) -> None:
        """SIGTERM, then SIGKILL after `grace`; always reaps."""
        chosen = [self.children[n] for n in (names or list(self.children))]
        for c in chosen:
            if c.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace
        for c in chosen:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
            if c.log is not None:
                c.log.close()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
