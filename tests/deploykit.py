"""Helpers for the deployment and fault tests (and bench/deploy.py): a site file on
free ports, `swarm up` as a child, an operator session that watches the bus."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import zenoh
from swarmkit import PAPER1, ROOT, wait_for

from agents import keys
from agents.bus import session_for
from agents.config import ZenohConfig
from agents.messages import Frame
from swarm import secure
from swarm.launch import Fleet, free_port, host_port, swarm_cmd, wait_port

SEED = 5


def write_site(d: Path, *, port: int | None = None, secure_: bool = True, clock: str = "lockstep",
               source: str = "world", ids: list[int] | None = None, listen: str | None = None,
               connect: list[str] | None = None, scenario: Path = PAPER1, robots: int = 6,
               credentials: Path | None = None, tls: dict[str, object] | None = None) -> Path:
    """A site TOML in d; its credentials file too unless one is given. `tls`: the
    router's certificate, private_key and peers (router table) and the ca (security)."""
    d.mkdir(parents=True, exist_ok=True)
    listen = listen or f"tcp/127.0.0.1:{port or free_port()}"
    tls = dict(tls or {})
    ca = tls.pop("ca", None)
    ends = [listen, *([tls.pop("listen_tls")] if "listen_tls" in tls else [])]
    lines = ['run_dir = "run"', "[router]", f"listen = {json.dumps(ends)}",
             f"connect = {json.dumps(connect or [])}", *(f"{k} = {json.dumps(v)}" for k, v in tls.items())]
    if secure_:
        if credentials is None:
            credentials = d / "credentials.txt"
            credentials.write_text(secure.make_credentials(robots))
        lines += ["[security]", f"credentials = {json.dumps(str(credentials))}"]
        if ca is not None:
            lines.append(f"tls_ca = {json.dumps(str(ca))}")
    lines += ["[pose]", f'source = "{source}"', f"scenario = {json.dumps(str(scenario))}", f"seed = {SEED}",
              f'clock = "{clock}"']
    if ids is not None:
        lines += ["[agents]", f"ids = {json.dumps(ids)}"]
    lines += ["[supervise]", "backoff_first = 0.2", "backoff_max = 2.0", "steady_after = 5.0"]
    path = d / "site.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@contextmanager
def stalling(endpoint: str, n: int) -> Iterator[list[int]]:
    """n TCP connections that never say a word, each reopened as soon as the router
    drops it, for as long as the block runs. Yields [connections opened]."""
    host, port = host_port(endpoint)
    done, opened = threading.Event(), [0]

    def hold() -> None:
        socks: list[socket.socket] = []
        try:
            while not done.is_set():
                socks = [s for s in socks if _still_open(s)]
                while len(socks) < n and not done.is_set():
                    try:
                        socks.append(socket.create_connection((host, port)))
                    except OSError:  # the router is gone (the test is ending) or its backlog is full
                        break
                    opened[0] += 1
                done.wait(0.05)
        finally:
            for s in socks:
                s.close()

    t = threading.Thread(target=hold, daemon=True)
    t.start()
    try:
        wait_for(lambda: opened[0] >= n, 10, f"{n} stalled connections")
        yield opened
    finally:
        done.set()
        t.join(5)


def _still_open(s: socket.socket) -> bool:
    """False once the router has closed it (then it is closed here too)."""
    s.setblocking(False)
    try:
        gone = s.recv(1) == b""
    except BlockingIOError:
        gone = False
    except OSError:
        gone = True
    if gone:
        s.close()
    return not gone


def make_pki(d: Path, names: dict[str, str]) -> dict[str, Path]:
    """A CA and, per name, a certificate (CN = name, subjectAltName = the IP given)
    and key, made with the openssl command: {"ca": ..., "NAME.pem": ..., "NAME.key": ...}."""
    if shutil.which("openssl") is None:
        raise AssertionError("the TLS tests need the openssl command: apt-get install -y openssl")
    d.mkdir(parents=True, exist_ok=True)
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]

    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=d)

    run("req", "-x509", *ec, "-days", "2", "-subj", "/CN=swarm-test-ca", "-keyout", "ca.key", "-out", "ca.pem")
    out = {"ca": d / "ca.pem"}
    for name, ip in names.items():
        run("req", *ec, "-subj", f"/CN={name}", "-addext", f"subjectAltName=IP:{ip}", "-keyout", f"{name}.key",
            "-out", f"{name}.csr")
        run("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
            "-days", "2", "-copy_extensions", "copy", "-out", f"{name}.pem")
        out[f"{name}.pem"], out[f"{name}.key"] = d / f"{name}.pem", d / f"{name}.key"
    return out


def secure_router(fleet: Fleet, d: Path, robots: int = 3, name: str = "router", listen: list[str] | None = None,
                  connect: list[str] | None = None, tls: dict[str, str] | None = None,
                  peers: list[str] | None = None, creds: Path | None = None) -> tuple[str, dict[str, str]]:
    """A router with the generated access control on free ports: (its first endpoint, credentials)."""
    if creds is None:
        creds = d / "credentials.txt"
        creds.write_text(secure.make_credentials(robots))
    listen = listen or [f"tcp/127.0.0.1:{free_port()}"]
    conf = d / f"{name}.json5"
    conf.write_text(secure.render(secure.router_config(robots, str(creds), listen, connect, tls, peers)))
    fleet.start(name, swarm_cmd("router", "--config", str(conf)))
    for e in listen:
        wait_port(e)
    return listen[0], secure.read_credentials(creds)


def as_user(endpoint: str, creds: dict[str, str], user: str) -> ZenohConfig:
    return ZenohConfig(mode="client", connect=(endpoint,), user=user, password=creds[user])


def state(run_dir: Path) -> dict | None:
    try:
        return json.loads((run_dir / "state.json").read_text())
    except (OSError, ValueError):
        return None


def start_up(fleet: Fleet, site: Path, name: str = "up", prefix: tuple[str, ...] = ()) -> Path:
    run_dir = site.parent / "run"
    fleet.start(name, [*prefix, *swarm_cmd("up", str(site))])
    wait_for(lambda: state(run_dir), 30, "swarm up's state.json")
    return run_dir


def operator(site: Path) -> ZenohConfig:
    st = state(site.parent / "run")
    assert st is not None
    user, password = "", ""
    if st["operator"]:
        user = st["operator"][0]
        password = secure.password_for(st["operator"][1], user)
    return ZenohConfig(mode="client", connect=(st["connect"],), user=user, password=password)


class Watch:
    """What an operator sees: frames (with arrival time) and liveliness changes."""

    def __init__(self, session: zenoh.Session) -> None:
        self.frames: list[tuple[float, Frame]] = []
        self.events: list[tuple[float, str, bool]] = []  # wall, key, alive
        self._subs = [
            session.declare_subscriber(keys.FRAME, self._frame),
            session.liveliness().declare_subscriber(keys.ALIVE_ALL, self._alive, history=True),
        ]

    def _frame(self, sample: zenoh.Sample) -> None:
        self.frames.append((time.monotonic(), Frame.decode(sample.payload.to_bytes())))

    def _alive(self, sample: zenoh.Sample) -> None:
        self.events.append((time.monotonic(), str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    @property
    def stamp(self) -> float:
        return self.frames[-1][1].stamp if self.frames else -1.0

    def first(self, key: str, alive: bool, after: float) -> float | None:
        for t, k, a in self.events:
            if k == key and a == alive and t >= after:
                return t
        return None


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "world" / "summary.json").read_text())


def wait_done(fleet: Fleet, name: str = "up", timeout: float = 120) -> int:
    return fleet.children[name].proc.wait(timeout=timeout)

__all__ = ["PAPER1", "ROOT", "SEED", "Watch", "as_user", "make_pki", "operator", "secure_router", "session_for",
           "stalling", "start_up", "state", "summary", "wait_done", "write_site"]
