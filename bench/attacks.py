"""Attacks on a secured router, against a reference router with zenoh's defaults, in one run.

    nice -n 10 .venv/bin/python bench/attacks.py [--stallers 100 300 1000] [--big-mb 10] [--big-count 10]
                                                 [--rounds 4000]

Both routers carry the generated access control and usrpwd (swarm.secure). The
reference keeps zenoh's defaults for what issue 14 found open: a 10 s handshake
timeout, 100 pending logins, 1 GiB messages. Ours: ROUTER_ACCEPT_TIMEOUT_MS,
ROUTER_ACCEPT_PENDING, MAX_MESSAGE_SIZE (agents/const.py) as a low_pass_filter.

Lockout: N TCP connections that never speak, each reopened once the router drops
it; then an honest robot login (agents.bus.open_session, with its retries) is
timed. Oversized: robot 1 puts big payloads on its gBest key; the world's
subscriber counts what arrives, and the router's RSS is read before and after.
Cost of the size filter: the median ping-pong round trip (100 B, client -> router
-> client and back) with and without it in all three sessions, two set-ups pinged
alternately so that both see the same load.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import zenoh  # noqa: E402
from deploykit import as_user, stalling  # noqa: E402

from agents import keys  # noqa: E402
from agents.bus import open_session, size_filter  # noqa: E402
from swarm import secure  # noqa: E402
from swarm.launch import Fleet, free_port, wait_port  # noqa: E402

# The reference router: the same config file, opened as is (not through agents.bus,
# which would put our limits in).
RAW_ROUTER = """
import sys, threading, zenoh
s = zenoh.open(zenoh.Config.from_file(sys.argv[1]))
threading.Event().wait()
"""


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def start_router(fleet: Fleet, d: Path, name: str, reference: bool) -> tuple[str, dict[str, str], int]:
    creds = d / "credentials.txt"
    if not creds.exists():
        creds.write_text(secure.make_credentials(3))
    ep = f"tcp/127.0.0.1:{free_port()}"
    conf = secure.router_config(3, str(creds), [ep])
    if reference:
        conf["transport"].pop("unicast")
        conf["transport"]["link"].pop("rx")
        conf.pop("low_pass_filter")
    path = d / f"{name}.json5"
    path.write_text(json.dumps(conf))
    child = fleet.start(name, [sys.executable, "-c", RAW_ROUTER, str(path)])
    wait_port(ep)
    return ep, secure.read_credentials(creds), child.proc.pid


def raw_client(ep: str, user: str, creds: dict[str, str]) -> zenoh.Config:
    c = zenoh.Config()
    for k, v in (("mode", '"client"'), ("connect/endpoints", json.dumps([ep])), ("scouting/multicast/enabled", "false"),
                 ("transport/auth/usrpwd/user", json.dumps(user)),
                 ("transport/auth/usrpwd/password", json.dumps(creds[user]))):
        c.insert_json5(k, v)
    return c


def lockout(fleet: Fleet, d: Path, reference: bool, stallers: int) -> str:
    ep, creds, _ = start_router(fleet, d, f"lock-{reference}-{stallers}", reference)
    with stalling(ep, stallers):
        t0 = time.monotonic()
        try:
            open_session(as_user(ep, creds, "robot1")).close()
            return f"in {time.monotonic() - t0:.2f} s"
        except zenoh.ZError:
            return f"refused after {time.monotonic() - t0:.1f} s"
        finally:
            fleet.stop([f"lock-{reference}-{stallers}"])


def oversized(fleet: Fleet, d: Path, reference: bool, mb: int, count: int) -> tuple[int, float, float]:
    name = f"big-{reference}"
    ep, creds, pid = start_router(fleet, d, name, reference)
    got: list[int] = []
    # Both raw sessions: ours would drop the payloads themselves.
    with zenoh.open(raw_client(ep, secure.WORLD_USER, creds)) as world, \
            zenoh.open(raw_client(ep, "robot1", creds)) as r1:
        sub = world.declare_subscriber(keys.gbest_key(0), lambda s: got.append(len(s.payload.to_bytes())))
        pub = r1.declare_publisher(keys.gbest_key(0), congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(0.5)
        before = rss_mb(pid)
        for _ in range(count):
            pub.put(b"x" * (mb << 20))
        pub.put(b"end")
        deadline = time.monotonic() + 30
        while 3 not in got and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        after = rss_mb(pid)
        sub.undeclare()
        pub.undeclare()
    fleet.stop([name])
    return sum(1 for n in got if n > 3), before, after


def _plain(mode: str, ep: str, filtered: bool) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("listen/endpoints" if mode == "router" else "connect/endpoints", json.dumps([ep]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if filtered:
        c.insert_json5("low_pass_filter", json.dumps(size_filter()))
    return c


class _Echo:
    """A router and two clients, one echoing what the other sends."""

    def __init__(self, filtered: bool) -> None:
        ep = f"tcp/127.0.0.1:{free_port()}"
        self.sessions = [zenoh.open(_plain("router", ep, filtered)), zenoh.open(_plain("client", ep, filtered)),
                         zenoh.open(_plain("client", ep, filtered))]
        _, a, b = self.sessions
        self.a, self.back = a, threading.Event()
        self.subs = [b.declare_subscriber("bench/ping", lambda s: b.put("bench/pong", s.payload.to_bytes())),
                     a.declare_subscriber("bench/pong", lambda s: self.back.set())]

    def once(self) -> float | None:
        self.back.clear()
        t0 = time.perf_counter()
        self.a.put("bench/ping", b"x" * 100)
        return time.perf_counter() - t0 if self.back.wait(1.0) else None

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        for s in reversed(self.sessions):
            s.close()


def filter_cost(rounds: int) -> tuple[float, float]:
    """Median round trips (us) without and with the size filter, the two set-ups
    pinged alternately so that both see the same moments of machine load."""
    plain, filtered = _Echo(False), _Echo(True)
    try:
        time.sleep(0.5)
        out: tuple[list[float], list[float]] = ([], [])
        for _ in range(rounds):
            for rtts, echo in zip(out, (plain, filtered), strict=True):
                if (t := echo.once()) is not None:
                    rtts.append(t)
        return statistics.median(out[0]) * 1e6, statistics.median(out[1]) * 1e6
    finally:
        plain.close()
        filtered.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stallers", type=int, nargs="+", default=[100, 300, 1000])
    p.add_argument("--big-mb", type=int, default=10)
    p.add_argument("--big-count", type=int, default=10)
    p.add_argument("--rounds", type=int, default=4000, help="size filter cost: ping-pongs with and without")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp, Fleet() as fleet:
        d = Path(tmp)
        print("| stalled connections | zenoh defaults: honest login | ours: honest login |")
        print("|---|---|---|")
        for n in a.stallers:
            print(f"| {n} | {lockout(fleet, d, True, n)} | {lockout(fleet, d, False, n)} |", flush=True)
        print()
        print(f"| {a.big_count} x {a.big_mb} MB on a robot's key | delivered | router RSS before -> after |")
        print("|---|---|---|")
        for ref in (True, False):
            n, before, after = oversized(fleet, d, ref, a.big_mb, a.big_count)
            print(f"| {'zenoh defaults' if ref else 'ours'} | {n} of {a.big_count} | "
                  f"{before:.0f} -> {after:.0f} MB |", flush=True)
        print()
        off, on = filter_cost(a.rounds)
        print(f"size filter cost: {a.rounds} alternated ping-pongs each, p50 without {off:.0f} us, with {on:.0f} us, "
              f"ratio {on / off:.2f}")

if __name__ == "__main__":
    main()
