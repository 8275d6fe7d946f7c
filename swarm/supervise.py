"""`swarm up`, `swarm status`, `swarm down`: one host's share of a site, supervised.

`swarm up SITE.toml` starts this host's router, then the pose source (world or
tracker) and the gateway where the site has them, then one agent per robot of
this host, all as clients of the router. A process that dies is restarted after
a backoff that doubles with each quick death (agents.const RESTART_*); every
restart is logged to the run dir's supervise.log. The world ending its run
(exit 0) brings the host down: the run is over.

The run dir holds state.json (the supervisor's pid, every child's pid and
restarts, and how to reach the router), logs/ and, with security, the
router's generated config. `swarm status` reads it and asks the bus what is
alive; `swarm down` signals the supervisor, which stops its children and
removes state.json.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents import keys
from agents.bus import Stop, fetch, session_for
from agents.config import Table, ZenohConfig, arena_limits, read_toml
from agents.const import (
    PROCESS_STOP_GRACE,
    READY_TIMEOUT,
    RESTART_BACKOFF_FIRST,
    RESTART_BACKOFF_MAX,
    RESTART_STEADY_AFTER,
)
from agents.messages import Frame, Stats
from swarm import secure
from swarm.launch import Fleet, swarm_cmd

log = logging.getLogger(__name__)

STATE = "state.json"
SOURCES = ("world", "tracker", "none")
STATUS_LISTEN = 1.0  # s wall, how long `swarm status` listens for a frame and answers


@dataclass(frozen=True)
class ProcSpec:
    name: str
    argv: tuple[str, ...]
    ends_run: bool = False  # exiting 0 means the run is over (the world), not a crash


@dataclass(frozen=True)
class Backoff:
    first: float = RESTART_BACKOFF_FIRST  # s
    most: float = RESTART_BACKOFF_MAX  # s
    steady_after: float = RESTART_STEADY_AFTER  # s

    def delay(self, quick_deaths: int) -> float:
        return min(self.most, self.first * 2.0 ** quick_deaths)


@dataclass(frozen=True)
class Site:
    source: Path
    run_dir: Path
    connect: str  # the endpoint this host's processes use to reach its router
    router: ProcSpec
    processes: tuple[ProcSpec, ...]  # started in this order after the router
    backoff: Backoff = field(default_factory=Backoff)
    operator: tuple[str, str] | None = None  # user and credentials file for status and down


def _local(endpoint: str) -> str:
    """The endpoint a process on this host dials for a router listening on `endpoint`."""
    return endpoint.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]")


def _path(t: Table, key: str, base: Path, default: str | None = None) -> Path:
    p = Path(t.text(key, default))
    return p if p.is_absolute() else (base / p).resolve()


def load_site(path: Path, run_dir: Path | None = None) -> Site:
    t = read_toml(path)
    base = path.resolve().parent
    t.reject_unknown({"name", "run_dir", "router", "security", "pose", "gateway", "agents", "supervise"})
    rd = run_dir.resolve() if run_dir else _path(t, "run_dir", base, "run")

    rt = t.table("router")
    rt.reject_unknown({"listen", "connect"})
    listen = _strings(rt, "listen", ["tcp/127.0.0.1:7447"])
    if not listen:
        raise rt.fail("listen", "needs at least one endpoint")
    connect = _strings(rt, "connect", [])

    sec = t.table("security")
    sec.reject_unknown({"credentials", "tls_ca"})
    creds = _path(sec, "credentials", base) if sec.has("credentials") else None
    tls_ca = str(_path(sec, "tls_ca", base)) if sec.has("tls_ca") else ""

    pose = t.table("pose")
    pose.reject_unknown({"source", "scenario", "seed", "clock", "camera", "arena", "calibration"})
    src = pose.text("source", "world", SOURCES)
    ag = t.table("agents")
    ag.reject_unknown({"ids", "scenario", "seed"})
    if ag.has("scenario"):
        agent_file = _path(ag, "scenario", base)
    elif src == "tracker" or (src == "none" and pose.has("arena")):
        agent_file = _path(pose, "arena", base)
    else:
        agent_file = _path(pose, "scenario", base)
    robots = arena_limits(read_toml(agent_file)).robots
    ids = [int(x) for x in ag.nums("ids", default=[float(i) for i in range(robots)])]
    for i in ids:
        if not 0 <= i < robots:
            raise ag.fail("ids", f"robot {i} is not below the {robots} robots of {agent_file}")
    seed = ag.whole("seed") if ag.has("seed") else pose.whole("seed") if pose.has("seed") else None

    ep = _local(listen[0])

    def joins(user: str) -> list[str]:
        out = ["--mode", "client", "--connect", ep]
        if creds is not None:
            out += ["--user", user, "--credentials", str(creds)]
        if tls_ca:
            out += ["--tls-ca", tls_ca]
        return out

    if creds is not None:
        conf = rd / "router.json5"
        router = ProcSpec("router", tuple(swarm_cmd("router", "--config", str(conf))))
    else:
        router = ProcSpec("router", tuple(swarm_cmd("router", *(a for e in listen for a in ("--listen", e)),
                                                    *(a for e in connect for a in ("--connect", e)))))
    procs: list[ProcSpec] = []
    if src == "world":
        scen = _path(pose, "scenario", base)
        argv = ["world", str(scen), "--out", str(rd / "world"), "--checkpoint", str(rd / "world.ckpt")]
        if seed is not None:
            argv += ["--seed", str(seed)]
        if pose.has("clock"):
            argv.append("--" + pose.text("clock", choices=("lockstep", "realtime")))
        if len(ids) < robots:
            argv += ["--wait-agents", str(robots)]
        procs.append(ProcSpec("world", tuple(swarm_cmd(*argv, *joins(secure.WORLD_USER))), ends_run=True))
    elif src == "tracker":
        argv = ["tracker", "--camera", pose.text("camera"), "--arena", str(_path(pose, "arena", base))]
        if pose.has("calibration"):
            argv += ["--calibration", str(_path(pose, "calibration", base))]
        procs.append(ProcSpec("tracker", tuple(swarm_cmd(*argv, *joins(secure.TRACKER_USER)))))
    if t.has("gateway"):
        gw = t.table("gateway")
        gw.reject_unknown({"port", "robots"})
        procs.append(ProcSpec("gateway", tuple(swarm_cmd(
            "gateway", "--port", gw.text("port"), "--robots", str(_path(gw, "robots", base)),
            *joins(secure.GATEWAY_USER)))))
    for i in ids:
        argv = ["agent", "--id", str(i), "--scenario", str(agent_file)]
        if seed is not None:
            argv += ["--seed", str(seed)]
        procs.append(ProcSpec(f"agent/{i}", tuple(swarm_cmd(*argv, *joins(secure.robot_user(i))))))

    sv = t.table("supervise")
    sv.reject_unknown({"backoff_first", "backoff_max", "steady_after"})
    d = Backoff()
    backoff = Backoff(sv.num("backoff_first", d.first, 0.0), sv.num("backoff_max", d.most, 0.0),
                      sv.num("steady_after", d.steady_after, 0.0))
    site = Site(path.resolve(), rd, ep, router, tuple(procs), backoff,
                (secure.OPERATOR_USER, str(creds)) if creds is not None else None)
    if creds is not None:
        # Written here, not in `up`, so a bad credentials file fails before anything starts.
        rd.mkdir(parents=True, exist_ok=True)
        (rd / "router.json5").write_text(secure.render(secure.router_config(robots, str(creds), listen, connect)))
    return site


def _strings(t: Table, key: str, default: list[str]) -> list[str]:
    v = t.data.get(key, default)
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise t.fail(key, "must be an array of strings")
    return list(v)


def _host_port(endpoint: str) -> tuple[str, int]:
    addr = endpoint.split("/", 1)[1].split("#", 1)[0]
    host, _, port = addr.rpartition(":")
    return host.strip("[]"), int(port)


def wait_endpoint(endpoint: str, timeout: float = READY_TIMEOUT) -> None:
    host, port = _host_port(endpoint)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection((host, port), timeout=0.2):
            return
        time.sleep(0.02)
    raise TimeoutError(f"nothing listening on {endpoint} after {timeout:.0f} s")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie has exited; only its parent has yet to reap it.
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    return True


def read_state(run_dir: Path) -> dict[str, Any] | None:
    try:
        return dict(json.loads((run_dir / STATE).read_text()))
    except (OSError, ValueError):
        return None


@dataclass
class _Watch:
    spec: ProcSpec
    pid: int = 0
    started: float = 0.0  # monotonic
    restarts: int = 0
    quick_deaths: int = 0
    last_exit: int | None = None
    due: float | None = None  # monotonic time of the pending restart


class Supervisor:
    def __init__(self, site: Site, fleet: Fleet) -> None:
        self.site, self.fleet = site, fleet
        self.watch = {p.name: _Watch(p) for p in (site.router, *site.processes)}

    def start(self, name: str) -> None:
        w = self.watch[name]
        if name in self.fleet.children:
            self.fleet.stop([name])  # already exited: reaps it and closes its log
        child = self.fleet.start(name, list(w.spec.argv), append=True)
        w.pid, w.started, w.due = child.proc.pid, time.monotonic(), None

    def write_state(self) -> None:
        s = self.site
        state = {"supervisor": os.getpid(), "site": str(s.source), "connect": s.connect,
                 "operator": list(s.operator) if s.operator else None, "started": time.time(),
                 "processes": {n: {"pid": w.pid, "restarts": w.restarts, "last_exit": w.last_exit,
                                   "waiting": w.due is not None} for n, w in self.watch.items()}}
        tmp = s.run_dir / (STATE + ".tmp")
        tmp.write_text(json.dumps(state, indent=1))
        os.replace(tmp, s.run_dir / STATE)

    def poll(self) -> bool:
        """Restart what died; False once the run is over."""
        now, changed = time.monotonic(), False
        for name, w in self.watch.items():
            child = self.fleet.children.get(name)
            if w.due is None and child is not None and (rc := child.proc.poll()) is not None:
                if rc == 0 and w.spec.ends_run:
                    log.info("%s finished the run", name)
                    return False
                lived = now - w.started
                w.quick_deaths = 0 if lived >= self.site.backoff.steady_after else w.quick_deaths + 1
                delay = self.site.backoff.delay(w.quick_deaths - 1 if w.quick_deaths else 0)
                w.last_exit, w.due = rc, now + delay
                log.warning("%s (pid %d) exited with %d after %.1f s; restart %d in %.2f s",
                            name, w.pid, rc, lived, w.restarts + 1, delay)
                changed = True
            if w.due is not None and now >= w.due:
                w.restarts += 1
                self.start(name)
                log.warning("%s restarted as pid %d (restart %d)", name, w.pid, w.restarts)
                changed = True
        if changed:
            self.write_state()
        return True


def up(site: Site) -> int:
    stop = Stop().install()
    rd = site.run_dir
    rd.mkdir(parents=True, exist_ok=True)
    old = read_state(rd)
    if old is not None and _alive(int(old["supervisor"])):
        print(f"swarm up: already up in {rd} (supervisor pid {old['supervisor']}); swarm down first",
              file=sys.stderr)
        return 1
    handler = logging.FileHandler(rd / "supervise.log")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logging.getLogger().addHandler(handler)
    fleet = Fleet(log_dir=rd / "logs")
    sup = Supervisor(site, fleet)
    code = 0
    try:
        sup.start("router")
        log.info("router pid %d, waiting for %s", sup.watch["router"].pid, site.connect)
        wait_endpoint(site.connect)
        for p in site.processes:
            sup.start(p.name)
        sup.write_state()
        log.info("up: %s", ", ".join(f"{n} pid {w.pid}" for n, w in sup.watch.items()))
        while not stop and sup.poll():
            stop.event.wait(0.05)
        if stop:
            log.info("stopping on request")
    except TimeoutError as exc:
        log.error("%s", exc)
        code = 1
    finally:
        # The router last, so the others can still say goodbye through it.
        fleet.stop([n for n in fleet.children if n != "router"], PROCESS_STOP_GRACE)
        fleet.stop(["router"] if "router" in fleet.children else [], PROCESS_STOP_GRACE)
        (rd / STATE).unlink(missing_ok=True)
        logging.getLogger().removeHandler(handler)
        handler.close()
        log.info("down")
    return code


def down(run_dir: Path, timeout: float = 2 * PROCESS_STOP_GRACE + 5.0) -> int:
    state = read_state(run_dir)
    if state is None:
        print(f"swarm down: nothing up in {run_dir} (no {STATE})", file=sys.stderr)
        return 1
    pid = int(state["supervisor"])
    if _alive(pid):
        os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if _alive(pid):
        # The supervisor is stuck: end what it started ourselves.
        for proc in state["processes"].values():
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(int(proc["pid"]), signal.SIGKILL)
        os.kill(pid, signal.SIGKILL)
        (run_dir / STATE).unlink(missing_ok=True)
        print(f"swarm down: supervisor {pid} did not stop; killed it and its children", file=sys.stderr)
        return 1
    print(f"swarm down: stopped {len(state['processes'])} processes")
    return 0


def survey(state: dict[str, Any], listen: float = STATUS_LISTEN) -> dict[str, Any]:
    """What the bus says: live tokens, each robot's pose age, every process's counters."""
    user, password = "", ""
    if state.get("operator"):
        user = state["operator"][0]
        password = secure.password_for(state["operator"][1], user)
    cfg = ZenohConfig(mode="client", connect=(state["connect"],), user=user, password=password)
    frames: list[tuple[float, bytes]] = []
    with session_for(cfg) as s:
        sub = s.declare_subscriber(keys.FRAME, lambda smp: frames.append((time.monotonic(),
                                                                          smp.payload.to_bytes())))
        tokens = sorted(str(r.ok.key_expr) for r in s.liveliness().get(keys.ALIVE_ALL, timeout=listen)
                        if r.ok is not None)
        stats: dict[str, dict[str, Any]] = {}
        for _, payload in fetch(s, keys.STATS_ALL, listen):
            with contextlib.suppress(ValueError):
                msg = Stats.decode(payload)
                stats[msg.process] = {"dropped": sum(msg.dropped.values()), **msg.figures}
        deadline = time.monotonic() + listen
        while not frames and time.monotonic() < deadline:
            time.sleep(0.02)
        sub.undeclare()
    robots: dict[str, dict[str, Any]] = {}
    frame_age = None
    if frames:
        at, payload = frames[-1]
        frame = Frame.decode(payload)
        frame_age = round(time.monotonic() - at, 3)
        for p in frame.poses:
            name = f"{keys.ROLE_AGENT}/{p.robot}"
            robots[str(p.robot)] = {
                "agent_alive": keys.alive_key(keys.ROLE_AGENT, p.robot) in tokens,
                "pose_age_s": round(frame.stamp - p.stamp, 3),
                "link": _link(name in stats, stats.get(name, {})),
            }
    return {"tokens": tokens, "frame_age_s": frame_age, "robots": robots, "stats": stats}


def _link(heard: bool, st: dict[str, Any]) -> str:
    if not heard:
        return "silent"
    bad = [f"{k} {int(st[k])}" for k in ("dropped", "stale_frames", "claims_rejected") if st.get(k)]
    return "ok" if not bad else "ok, " + ", ".join(bad)


def status(run_dir: Path, as_json: bool = False) -> int:
    state = read_state(run_dir)
    if state is None:
        print(f"swarm status: nothing up in {run_dir} (no {STATE})", file=sys.stderr)
        return 1
    try:
        bus = survey(state)
        reachable = True
    except Exception as exc:  # zenoh raises its own ZError when the router is gone
        bus, reachable = {"error": str(exc), "tokens": [], "robots": {}, "stats": {}, "frame_age_s": None}, False
    report = {"run_dir": str(run_dir), "site": state["site"], "supervisor": state["supervisor"],
              "router": {"endpoint": state["connect"], "reachable": reachable},
              "processes": state["processes"], **bus}
    if as_json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"site {state['site']}: supervisor pid {state['supervisor']}, router {state['connect']} "
          f"{'reachable' if reachable else 'NOT reachable: ' + bus.get('error', '')}")
    print(f"{'process':<12} {'pid':>8} {'restarts':>8}  alive")
    for name, p in state["processes"].items():
        role, _, ident = name.partition("/")
        alive = reachable if name == "router" else keys.alive_key(role, ident or "0") in bus["tokens"]
        wait = " (restart pending)" if p["waiting"] else ""
        print(f"{name:<12} {p['pid']:>8} {p['restarts']:>8}  {'yes' if alive else 'no'}{wait}")
    if bus["robots"]:
        print(f"last frame {bus['frame_age_s']:.2f} s ago")
        print(f"{'robot':<6} {'agent':<6} {'pose age':>9}  link")
        for rid, r in sorted(bus["robots"].items(), key=lambda kv: int(kv[0])):
            print(f"{rid:<6} {'alive' if r['agent_alive'] else 'gone':<6} {r['pose_age_s']:>8.2f}s  {r['link']}")
    elif reachable:
        print("no frame heard: is the pose source up?")
    return 0
