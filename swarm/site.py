"""One host's share of a site, from its TOML: what `swarm up` starts, and how.

`load_site` checks the whole file (and the scenario or arena it names) and
writes the run dir's generated files before anything starts: the router's
config with its access control and, with security, one credentials file per
process holding only that process's own line (the router alone reads them all).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from agents.config import ConfigError, Table, load_limits, read_toml
from agents.const import RESTART_BACKOFF_FIRST, RESTART_BACKOFF_MAX, RESTART_STEADY_AFTER
from swarm import secure
from swarm.launch import swarm_cmd
from world.scenario import load_scenario

SOURCES = ("world", "tracker", "none")
CREDENTIALS_DIR = "credentials"  # in the run dir: <user>.txt, one line each, mode 0600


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


def _strings(t: Table, key: str, default: list[str]) -> list[str]:
    v = t.data.get(key, default)
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise t.fail(key, "must be an array of strings")
    return list(v)


def _router_tls(rt: Table, base: Path, listen: list[str], tls_ca: str) -> dict[str, str] | None:
    """The router's transport.link.tls block: its own certificate where it listens
    on tls/, the site CA where it dials or is dialled over tls/."""
    tls = {"root_ca_certificate": tls_ca} if tls_ca else {}
    if rt.has("certificate") or rt.has("private_key"):
        tls |= {"listen_certificate": str(_path(rt, "certificate", base)),
                "listen_private_key": str(_path(rt, "private_key", base))}
    elif any(e.startswith("tls/") for e in listen):
        raise rt.fail("certificate", "is required to listen on a tls/ endpoint (with private_key)")
    return tls or None


def own_credentials(creds: Path, users: list[str], out_dir: Path) -> dict[str, Path]:
    """One file per user with only that user's line, readable by its owner only: a
    process given robot 3's file cannot log in as the world or the router."""
    known = secure.read_credentials(creds)
    out_dir.mkdir(parents=True, exist_ok=True)
    out_dir.chmod(0o700)
    files = {}
    for user in users:
        if user not in known:
            raise ConfigError(f"{creds}: no password for user {user!r}")
        path = out_dir / f"{user}.txt"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{user}:{known[user]}\n")
        path.chmod(0o600)  # an older file of another mode
        files[user] = path
    return files


@dataclass(frozen=True)
class _Routing:
    """The [router] and [security] tables, checked together."""

    listen: list[str]
    connect: list[str]
    peers: list[str]
    tls: dict[str, str] | None
    tls_ca: str
    creds: Path | None


def _routing(t: Table, base: Path) -> _Routing:
    rt = t.table("router")
    rt.reject_unknown({"listen", "connect", "certificate", "private_key", "peers"})
    listen = _strings(rt, "listen", ["tcp/127.0.0.1:7447"])
    if not listen:
        raise rt.fail("listen", "needs at least one endpoint")
    connect = _strings(rt, "connect", [])
    sec = t.table("security")
    sec.reject_unknown({"credentials", "tls_ca"})
    creds = _path(sec, "credentials", base) if sec.has("credentials") else None
    tls_ca = str(_path(sec, "tls_ca", base)) if sec.has("tls_ca") else ""
    peers = _strings(rt, "peers", [])
    if creds is not None and connect:
        if any(not e.startswith("tls/") for e in connect):
            raise rt.fail("connect", "a router that dials another must use tls/ endpoints: its certificate "
                          "is how this one knows it (deploy/README.md)")
        if not tls_ca:
            raise sec.fail("tls_ca", "is required with router.connect: the CA that signed the other router's "
                           "certificate")
        if not peers:
            raise rt.fail("peers", "is required with router.connect: the certificate names of the routers dialled")
    return _Routing(listen, connect, peers, _router_tls(rt, base, listen, tls_ca), tls_ca, creds)


def _agent_file(t: Table, src: str, base: Path) -> Path:
    """Where agents read arena, robot count and controller."""
    ag, pose = t.table("agents"), t.table("pose")
    if ag.has("scenario"):
        return _path(ag, "scenario", base)
    if src == "tracker" or (src == "none" and pose.has("arena")):
        return _path(pose, "arena", base)
    return _path(pose, "scenario", base)


def _pose_source(pose: Table, src: str, base: Path, rd: Path, seed: int | None, wait_agents: int | None,
                 joins: Callable[[str], list[str]]) -> list[ProcSpec]:
    if src == "world":
        argv = ["world", str(_path(pose, "scenario", base)), "--out", str(rd / "world")]
        if pose.flag("hil", False):
            # No checkpoint: a restarted world could not restore the firmware's state.
            argv += ["--hil", "--hil-build", str(_path(pose, "hil_build", base, str(rd / "firmware")))]
            argv += ["--hil-config", str(_path(pose, "hil_config", base))] if pose.has("hil_config") else []
        else:
            argv += ["--checkpoint", str(rd / "world.ckpt")]
        if seed is not None:
            argv += ["--seed", str(seed)]
        if pose.has("clock"):
            argv.append("--" + pose.text("clock", choices=("lockstep", "realtime")))
        if wait_agents is not None:
            argv += ["--wait-agents", str(wait_agents)]
        return [ProcSpec("world", tuple(swarm_cmd(*argv, *joins(secure.WORLD_USER))), ends_run=True)]
    if src == "tracker":
        argv = ["tracker", "--camera", pose.text("camera"), "--arena", str(_path(pose, "arena", base))]
        if pose.has("calibration"):
            argv += ["--calibration", str(_path(pose, "calibration", base))]
        return [ProcSpec("tracker", tuple(swarm_cmd(*argv, *joins(secure.TRACKER_USER))))]
    return []


def _hil_gateway(gw: Table, pose: Table, base: Path, rd: Path, robots: int) -> tuple[str, Path]:
    """The real gateway on the HIL world's simulated coordinator: its pty in the world's run
    directory, and a robots file for every robot of the scenario unless the site names one."""
    from hil import world as hil_world  # the HIL parts only for a HIL site
    from hil.config import load_hil_config
    from hil.xbee import robots_toml

    mode = load_hil_config(_path(pose, "hil_config", base) if pose.has("hil_config") else None, robots).mode
    rd.mkdir(parents=True, exist_ok=True)
    robots_file = _path(gw, "robots", base) if gw.has("robots") else robots_toml(
        rd / hil_world.ROBOTS_NAME, list(range(robots)), mode)
    return str(hil_world.port_path(rd / "world")), robots_file


def _backoff(t: Table) -> Backoff:
    sv = t.table("supervise")
    sv.reject_unknown({"backoff_first", "backoff_max", "steady_after"})
    d = Backoff()
    return Backoff(sv.num("backoff_first", d.first, 0.0), sv.num("backoff_max", d.most, 0.0),
                   sv.num("steady_after", d.steady_after, 0.0))


def load_site(path: Path, run_dir: Path | None = None) -> Site:
    t = read_toml(path)
    base = path.resolve().parent
    t.reject_unknown({"name", "run_dir", "router", "security", "pose", "gateway", "agents", "supervise"})
    rd = run_dir.resolve() if run_dir else _path(t, "run_dir", base, "run")
    net = _routing(t, base)

    pose = t.table("pose")
    pose.reject_unknown({"source", "scenario", "seed", "clock", "camera", "arena", "calibration",
                         "hil", "hil_config", "hil_build"})
    src = pose.text("source", "world", SOURCES)
    hil = pose.flag("hil", False)
    if hil and src != "world":
        raise pose.fail("hil", 'hardware in the loop needs the simulated world (source = "world")')
    ag = t.table("agents")
    ag.reject_unknown({"ids", "scenario", "seed"})
    agent_file = _agent_file(t, src, base)
    if src == "world":
        load_scenario(_path(pose, "scenario", base))  # the whole scenario, before anything is written or started
    robots = load_limits(agent_file).robots
    ids = [int(x) for x in ag.nums("ids", default=[float(i) for i in range(robots)])]
    for i in ids:
        if not 0 <= i < robots:
            raise ag.fail("ids", f"robot {i} is not below the {robots} robots of {agent_file}")
    seed = ag.whole("seed") if ag.has("seed") else pose.whole("seed") if pose.has("seed") else None
    backoff = _backoff(t)
    gw = t.table("gateway")
    gw.reject_unknown({"port", "robots"})

    ep = _local(net.listen[0])
    users = [*(secure.robot_user(i) for i in ids), secure.OPERATOR_USER,
             {"world": secure.WORLD_USER, "tracker": secure.TRACKER_USER}.get(src, ""),
             secure.GATEWAY_USER if t.has("gateway") or hil else ""]
    own = own_credentials(net.creds, [u for u in users if u], rd / CREDENTIALS_DIR) if net.creds else {}

    def joins(user: str) -> list[str]:
        out = ["--mode", "client", "--connect", ep]
        if own:
            out += ["--user", user, "--credentials", str(own[user])]
        if net.tls_ca:
            out += ["--tls-ca", net.tls_ca]
        return out

    if net.creds is not None:
        router = ProcSpec("router", tuple(swarm_cmd("router", "--config", str(rd / "router.json5"))))
    else:
        router = ProcSpec("router", tuple(swarm_cmd("router", *(a for e in net.listen for a in ("--listen", e)),
                                                    *(a for e in net.connect for a in ("--connect", e)))))
    procs = _pose_source(pose, src, base, rd, seed, robots if len(ids) < robots else None, joins)
    if t.has("gateway") or hil:
        port, robots_file = (gw.text("port"), _path(gw, "robots", base)) if not hil else _hil_gateway(
            gw, pose, base, rd, robots)
        procs.append(ProcSpec("gateway", tuple(swarm_cmd(
            "gateway", "--port", port, "--robots", str(robots_file), *joins(secure.GATEWAY_USER)))))
    for i in ids:
        argv = ["agent", "--id", str(i), "--scenario", str(agent_file)]
        if seed is not None:
            argv += ["--seed", str(seed)]
        procs.append(ProcSpec(f"agent/{i}", tuple(swarm_cmd(*argv, *joins(secure.robot_user(i))))))

    operator = (secure.OPERATOR_USER, str(own[secure.OPERATOR_USER])) if own else None
    if net.creds is not None:
        # Written here, not in `up`, so a bad credentials file fails before anything starts.
        conf = secure.router_config(robots, str(net.creds), net.listen, net.connect, net.tls, net.peers)
        (rd / "router.json5").write_text(secure.render(conf))
    return Site(path.resolve(), rd, ep, router, tuple(procs), backoff, operator)
