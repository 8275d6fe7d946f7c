"""`swarm`: one command line for every process. Parse, build the config, call main."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from agents.config import ConfigError, ZenohConfig

DEMO_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper-1-one-target.toml"


def _zenoh_args(p: argparse.ArgumentParser, mode: str = "peer") -> None:
    g = p.add_argument_group("zenoh")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to listen on (repeatable)")
    g.add_argument("--mode", choices=("peer", "client", "router"), default=mode)
    g.add_argument("--user", default="", help="usrpwd username (deploy/README.md: robotN, world, tracker, ...)")
    g.add_argument("--credentials", type=Path, metavar="FILE",
                   help="user:password lines; the password of --user is read from it")
    g.add_argument("--tls-ca", default="", metavar="PEM", help="CA certificate trusted for tls/ endpoints")
    g.add_argument("--config", default="", metavar="FILE.json5",
                   help="a zenoh config file (routers: auth, access control, TLS); flags override it")


def _zenoh(a: argparse.Namespace) -> ZenohConfig:
    password = ""
    if a.user:
        from swarm.secure import password_for

        if a.credentials is None:
            raise ConfigError("--user needs --credentials FILE")
        password = password_for(a.credentials, a.user)
    return ZenohConfig(mode=a.mode, connect=tuple(a.connect), listen=tuple(a.listen), user=a.user,
                       password=password, root_ca=a.tls_ca, config_file=a.config)


def _clock_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--lockstep", dest="clock", action="store_const", const="lockstep")
    g.add_argument("--realtime", dest="clock", action="store_const", const="realtime")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm", description=__doc__)
    p.add_argument("-v", "--verbose", action="store_true")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario: router, world and one agent process per robot")
    r.add_argument("scenario", type=Path)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--seed", type=int)
    r.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    r.add_argument("--record", type=Path, metavar="FILE.mcap", help="record all bus traffic")
    r.add_argument("--per-process", type=int, default=1, metavar="N", help="agents hosted by one process")
    r.add_argument("--in-process", action="store_true", help="the fast mode: one process, in-memory bus")
    _clock_args(r)

    d = sub.add_parser("demo", help="the built-in one-target scenario with six robots")
    d.add_argument("--out", type=Path, default=Path("demo-out"))
    d.add_argument("--seed", type=int)

    a = sub.add_parser("agent", help="one robot's agent")
    ag = a.add_mutually_exclusive_group(required=True)
    ag.add_argument("--id", type=int, help="robot id")
    ag.add_argument("--ids", help="several robots in this process, e.g. 0-99 or 0-4,10")
    a.add_argument("--scenario", type=Path, default=DEMO_SCENARIO,
                   help="scenario or site TOML giving arena, robot count and controller")
    a.add_argument("--seed", type=int)
    _zenoh_args(a)

    w = sub.add_parser("world", help="the simulated arena, camera and radios")
    w.add_argument("scenario", type=Path)
    w.add_argument("--out", type=Path)
    w.add_argument("--seed", type=int)
    w.add_argument("--wait-agents", type=int, help="agents alive before the first step (default: all)")
    w.add_argument("--checkpoint", type=Path, metavar="FILE", help="save the run here and resume from it on start")
    _clock_args(w)
    _zenoh_args(w)

    ex = sub.add_parser("experiment", help="run a sweep of trials: results.csv, summary table, plots")
    ex.add_argument("sweep", type=Path, metavar="SWEEP.toml")
    ex.add_argument("--out", type=Path, required=True)
    ex.add_argument("--jobs", type=int, help="trials at once (default: the machine's cores)")
    ex.add_argument("--mode", choices=("zenoh", "in-process"), help="override the sweep's mode")

    rp = sub.add_parser("replay", help="publish a recording again on its keys")
    rp.add_argument("recording", type=Path, metavar="FILE.mcap")
    rp.add_argument("--speed", type=float, default=1.0, help="x real time; 0 = as fast as possible")
    _zenoh_args(rp)

    pl = sub.add_parser("plot", help="trajectories and snapshots from a recording")
    pl.add_argument("recording", type=Path, metavar="FILE.mcap")
    pl.add_argument("--out", type=Path, help="folder for the PNGs (default: beside the recording)")
    pl.add_argument("--scenario", type=Path, help="scenario or site TOML giving the arena's size")

    cm = sub.add_parser("compare", help="paper vs improved controller on the five paper scenarios -> docs/results.md")
    cm.add_argument("--seeds", type=int, default=20)
    cm.add_argument("--out", type=Path, default=Path("docs/results.md"))
    cm.add_argument("--workers", type=int, default=2)

    ro = sub.add_parser("router", help="a Zenoh router")
    _zenoh_args(ro, mode="router")

    up = sub.add_parser("up", help="start and supervise a site: router, pose source, gateway, agents")
    up.add_argument("site", type=Path, help="site TOML (deploy/site.toml)")
    up.add_argument("--run-dir", type=Path, help="state, logs and configs (default: the site's run_dir)")
    up.add_argument("--fresh", action="store_true",
                    help="start a new run even if the run dir holds an unfinished one's checkpoint")
    st = sub.add_parser("status", help="what is alive, each robot's pose age and link health")
    st.add_argument("--run-dir", type=Path, default=Path("run"))
    st.add_argument("--json", action="store_true")
    dn = sub.add_parser("down", help="stop everything `swarm up` started")
    dn.add_argument("--run-dir", type=Path, default=Path("run"))

    t = sub.add_parser("tracker", help="the overhead camera: ArUco markers to robot poses on the frame key")
    t.add_argument("action", nargs="?", choices=("track", "calibrate"), default="track",
                   help="track (default), or calibrate the camera from a ChArUco board")
    t.add_argument("--camera", required=True, metavar="SOURCE", help="device index, video file or stream URL")
    t.add_argument("--arena", type=Path, help="arena TOML: size, fixed and robot markers, targets (track)")
    t.add_argument("--calibration", type=Path, metavar="FILE.toml",
                   help="camera intrinsics: read when tracking, written by calibrate")
    t.add_argument("--dump", type=Path, metavar="FILE.jsonl", help="also write every published pose here")
    t.add_argument("--preview", type=Path, metavar="FILE.png", help="annotated latest frame, rewritten each second")
    t.add_argument("--video-out", type=Path, metavar="FILE.avi", help="annotated video (MJPG)")
    t.add_argument("--no-pace", dest="pace", action="store_false",
                   help="read a video file as fast as possible, not at its frame rate")
    t.add_argument("--squares", default="7x5", help="calibrate: board squares, COLUMNSxROWS")
    t.add_argument("--square-size", type=float, default=3.0, help="calibrate: square side, cm")
    t.add_argument("--marker-size", type=float, default=2.2, help="calibrate: marker side, cm")
    t.add_argument("--board-dictionary", default="DICT_5X5_100", help="calibrate: the board's ArUco dictionary")
    _zenoh_args(t)

    gw = sub.add_parser("gateway", help="the radio gateway: command and sensor keys <-> XBee frames on a serial port")
    gw.add_argument("--port", required=True, help="pyserial port or URL: /dev/ttyUSB0, a pty, loop://")
    gw.add_argument("--robots", type=Path, required=True, help="robots TOML: robot id -> XBee address, radio mode")
    _zenoh_args(gw)
    return p


def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if a.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("matplotlib").setLevel(logging.WARNING)
    try:
        return dispatch(a)
    except ConfigError as exc:
        print(f"swarm {a.command}: {exc}", file=sys.stderr)
        return 2


def dispatch(a: argparse.Namespace) -> int:
    if a.command in ("run", "demo"):
        from swarm import run

        scenario = a.scenario if a.command == "run" else DEMO_SCENARIO
        return run.main(run.RunConfig(scenario, a.out, a.seed, getattr(a, "clock", None),
                                      getattr(a, "port", None), getattr(a, "record", None),
                                      getattr(a, "per_process", 1), getattr(a, "in_process", False)))
    if a.command == "compare":
        from swarm import compare

        return compare.main(compare.CompareConfig(a.seeds, a.out, a.out.parent / "img", a.workers))
    if a.command == "agent":
        from agents import node
        from agents.config import load_agent_config

        if a.ids is not None:
            from agents import host

            try:
                ids = host.parse_ids(a.ids)
            except ValueError as exc:
                raise ConfigError(f"--ids: {exc}") from None
            return host.main([load_agent_config(a.scenario, i, _zenoh(a), a.seed) for i in ids])
        return node.main(load_agent_config(a.scenario, a.id, _zenoh(a), a.seed))
    if a.command == "world":
        from world import node as world_node
        from world.scenario import load_scenario

        sc = load_scenario(a.scenario, a.seed, a.clock)
        return world_node.main(world_node.WorldConfig(sc, _zenoh(a), a.out, a.wait_agents,
                                                      checkpoint=a.checkpoint))
    if a.command == "experiment":
        from swarm import experiment

        return experiment.main(experiment.load_sweep(a.sweep, a.mode), a.out, a.jobs)
    if a.command == "replay":
        from agents.bus import Stop, session_for
        from swarm import recording

        with session_for(_zenoh(a)) as s:
            sent = recording.replay(s, a.recording, a.speed, Stop().install())
        print(f"replayed {sent} messages from {a.recording}")
        return 0
    if a.command == "plot":
        from agents.config import arena_limits, read_toml
        from swarm import recording

        lim = arena_limits(read_toml(a.scenario)) if a.scenario else None
        try:
            made = recording.plot(a.recording, a.out or a.recording.parent,
                                  lim.width if lim else None, lim.height if lim else None)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        print("wrote " + ", ".join(map(str, made)))
        return 0
    if a.command == "router":
        from swarm import router

        if not a.listen and not a.config:
            a.listen = ["tcp/127.0.0.1:7447"]
        return router.main(_zenoh(a))
    if a.command in ("up", "status", "down"):
        from swarm import site, status, supervise

        if a.command == "up":
            return supervise.up(site.load_site(a.site, a.run_dir), a.fresh)
        if a.command == "status":
            return status.status(a.run_dir, a.json)
        return supervise.down(a.run_dir)
    if a.command == "tracker":
        from tracker import calibrate
        from tracker import node as tracker_node

        if a.action == "calibrate":
            if a.calibration is None:
                raise ConfigError("calibrate needs --calibration FILE.toml to write")
            board = calibrate.BoardSpec(calibrate.parse_squares(a.squares), a.square_size, a.marker_size,
                                        a.board_dictionary)
            return calibrate.main(calibrate.CalibrateConfig(a.camera, a.calibration, board))
        if a.arena is None:
            raise ConfigError("--arena FILE.toml is required")
        return tracker_node.main(tracker_node.load_config(a.camera, a.arena, a.calibration, _zenoh(a), a.dump,
                                                          a.preview, a.video_out, a.pace))
    if a.command == "gateway":
        from gateway import node as gateway_node
        from gateway.config import load_gateway_config

        return gateway_node.main(load_gateway_config(a.robots, a.port, _zenoh(a)))
    raise AssertionError(a.command)


if __name__ == "__main__":
    sys.exit(main())
