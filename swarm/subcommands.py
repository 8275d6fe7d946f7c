"""The subcommands of `swarm`, grouped as its --help lists them; each names its
handler in swarm/commands.py with set_defaults."""

from __future__ import annotations

import argparse
from pathlib import Path

from swarm import commands as c
from swarm import options as o


def run(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("run", help="run a scenario: router, world and one agent process per robot",
                       description="Run a scenario on loopback and write summary.json and the pictures.")
    r.add_argument("scenario", type=Path, help="scenario TOML (scenarios/*.toml; keys in docs/scenarios.md)")
    r.add_argument("--out", type=Path, required=True, help="folder for summary.json, pictures and logs")
    o.seed(r)
    r.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    r.add_argument("--record", type=Path, metavar="FILE.mcap",
                   help="record all bus traffic, with Foxglove scene and pose channels")
    r.add_argument("--per-process", type=int, default=1, metavar="N", help="agents hosted by one process")
    r.add_argument("--in-process", action="store_true", help="the fast mode: one process, in-memory bus")
    o.sets(r, "scenario")
    o.hil(r)
    o.clock(r)
    r.set_defaults(func=c.run)

    d = sub.add_parser("demo", help="the built-in one-target scenario with six robots",
                       description="Run scenarios/paper-1-one-target.toml as `swarm run` would.")
    d.add_argument("--out", type=Path, default=Path("demo-out"), help="output folder (default: demo-out)")
    o.seed(d)
    o.sets(d, "scenario")
    d.set_defaults(func=c.run, scenario=c.DEMO_SCENARIO, port=None, record=None, per_process=1,
                   in_process=False, clock=None, hil=False, hil_config=None, hil_build=None, camera=False)

    ex = sub.add_parser("experiment", help="run a sweep of trials: results.csv, summary table, plots")
    ex.add_argument("sweep", type=Path, metavar="SWEEP.toml", help="sweep TOML (experiments/*.toml)")
    ex.add_argument("--out", type=Path, help="output folder (required unless --plan); a re-run resumes it")
    ex.add_argument("--jobs", type=int, help="trials at once (default: the machine's cores)")
    ex.add_argument("--mode", choices=("zenoh", "in-process"), help="override the sweep's mode")
    ex.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT",
                    help="where trials run: the local process pool (default) or a Dask distributed scheduler "
                         "(in-process trials; results still stream into --out)")
    ex.add_argument("--plan", action="store_true",
                    help="run nothing but a few pilot trials; print trials, estimated wall time, seeds needed")
    ex.add_argument("--pilot", type=int, default=12, help="pilot trials for --plan (default 12)")
    ex.add_argument("--detect", type=float, default=5.0, metavar="SECONDS",
                    help="--plan: difference in median time to detect (default 5 s)")
    ex.add_argument("--power", type=float, default=0.8, help="--plan: wanted power (default 0.8)")
    o.sets(ex, "sweep")
    ex.set_defaults(func=c.experiment)

    cm = sub.add_parser("compare", help="controllers against each other on scenarios, many seeds each")
    cm.add_argument("--seeds", type=int, default=20, help="seeds per scenario and controller (default: 20)")
    cm.add_argument("--first-seed", type=int, default=1, help="the first seed (default: 1)")
    cm.add_argument("--out", type=Path, default=Path("out/compare/results.md"),
                    help="the Markdown table to write, trials.jsonl beside it (default: out/compare/results.md; "
                         "--out docs/results.md replaces the shipped one)")
    cm.add_argument("--workers", type=int, default=2, help="trials at once (default: 2)")
    cm.add_argument("--controllers", default="paper,improved",
                    help="comma-separated registry names: paper, improved, pkg.module:Class, file.py:Class "
                         "(default: paper,improved)")
    cm.add_argument("--scenarios", type=Path, nargs="+", metavar="FILE",
                    help="scenario files (default: the five paper ones)")
    cm.add_argument("--suite", type=Path, metavar="DIR", help="every *.toml in DIR, after --scenarios if given")
    cm.add_argument("--pictures", type=Path, metavar="DIR", help="draw seed 1 of each scenario and controller here")
    cm.add_argument("--from", dest="from_trials", type=Path, nargs="+", metavar="TRIALS.jsonl",
                    help="run nothing: render the table from trials.jsonl files of earlier runs")
    cm.set_defaults(func=c.compare)

    cc = sub.add_parser("check-controller", help="run the controller contract suite against a controller")
    cc.add_argument("controller", help="a registry name: paper, improved, pkg.module:Class or file.py:Class")
    cc.set_defaults(func=c.check_controller)

    sc = sub.add_parser("scenario", help="check a scenario file without running it")
    sc.add_argument("action", choices=("check",), help="check: load and validate, print what it describes")
    sc.add_argument("file", type=Path, help="scenario TOML")
    o.sets(sc, "scenario")
    sc.set_defaults(func=c.scenario)


def process(sub: argparse._SubParsersAction) -> None:
    a = sub.add_parser("agent", help="one robot's agent (or several, hosted)")
    ag = a.add_mutually_exclusive_group(required=True)
    ag.add_argument("--id", type=int, help="robot id")
    ag.add_argument("--ids", help="several robots in this process, e.g. 0-99 or 0-4,10")
    a.add_argument("--scenario", type=Path, default=c.DEMO_SCENARIO,
                   help="scenario or site TOML giving arena, robot count and controller")
    o.seed(a)
    a.add_argument("--stay", action="store_true",
                   help="keep running when the world announces the end of the run (default: exit)")
    o.zenoh(a)
    a.set_defaults(func=c.agent)

    w = sub.add_parser("world", help="the simulated arena, camera and radios")
    w.add_argument("scenario", type=Path, help="scenario TOML")
    w.add_argument("--out", type=Path, help="folder for summary.json and the pictures (default: none)")
    o.seed(w)
    w.add_argument("--wait-agents", type=int, help="agents alive before the first step (default: all)")
    w.add_argument("--checkpoint", type=Path, metavar="FILE", help="save the run here and resume from it on start")
    o.hil(w)
    w.add_argument("--allow-missing", action="store_true",
                   help="run on when expected agents never appeared (default: fail with exit code 1)")
    o.clock(w)
    o.zenoh(w)
    w.set_defaults(func=c.world)

    ro = sub.add_parser("router", help="a Zenoh router (forwards only)")
    o.zenoh(ro, mode="router")
    ro.set_defaults(func=c.router)


def hardware(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("tracker", help="the overhead camera: ArUco markers to robot poses on the frame key",
                       description="Track robots with an overhead camera (`track`, the default), or calibrate "
                                   "the camera (`calibrate`). Each has its own --help.")
    ts = t.add_subparsers(dest="action", required=True, metavar="ACTION", help="track (default) or calibrate")
    tr = ts.add_parser("track", help="publish robot poses from the camera (the default action)",
                       description="Publish every robot's pose on the frame key from an overhead camera.")
    tr.add_argument("--camera", required=True, metavar="SOURCE", help="device index, video file or stream URL")
    tr.add_argument("--arena", type=Path, required=True,
                    help="arena TOML: size, fixed and robot markers, targets")
    tr.add_argument("--calibration", type=Path, metavar="FILE.toml", help="camera intrinsics (from calibrate)")
    tr.add_argument("--dump", type=Path, metavar="FILE.jsonl", help="also write every published pose here")
    tr.add_argument("--preview", type=Path, metavar="FILE.png", help="annotated latest frame, rewritten each second")
    tr.add_argument("--video-out", type=Path, metavar="FILE.avi", help="annotated video (MJPG)")
    tr.add_argument("--no-pace", dest="pace", action="store_false",
                    help="read a video file as fast as possible, not at its frame rate")
    o.zenoh(tr)
    tr.set_defaults(func=c.tracker)
    ca = ts.add_parser("calibrate", help="camera intrinsics from views of a ChArUco board",
                       description="Calibrate the camera from a ChArUco board held in front of it; writes "
                                   "the intrinsics that `swarm tracker track --calibration` reads.")
    ca.add_argument("--camera", required=True, metavar="SOURCE", help="device index, video file or stream URL")
    ca.add_argument("--calibration", type=Path, required=True, metavar="FILE.toml", help="the intrinsics to write")
    ca.add_argument("--squares", default="7x5", help="board squares, COLUMNSxROWS (default: 7x5)")
    ca.add_argument("--square-size", type=float, default=3.0, help="square side, cm (default: 3)")
    ca.add_argument("--marker-size", type=float, default=2.2, help="marker side, cm (default: 2.2)")
    ca.add_argument("--board-dictionary", default="DICT_5X5_100",
                    help="the board's ArUco dictionary (default: DICT_5X5_100)")
    ca.set_defaults(func=c.tracker)

    gw = sub.add_parser("gateway", help="the radio gateway: command and sensor keys <-> XBee frames on a serial port")
    gw.add_argument("--port", required=True, help="pyserial port or URL: /dev/ttyUSB0, a pty, loop://")
    gw.add_argument("--robots", type=Path, required=True, help="robots TOML: robot id -> XBee address, radio mode")
    o.zenoh(gw)
    gw.set_defaults(func=c.gateway)


def site(sub: argparse._SubParsersAction) -> None:
    up = sub.add_parser("up", help="start and supervise a site: router, pose source, gateway, agents")
    up.add_argument("site", type=Path, help="site TOML (deploy/site.toml)")
    up.add_argument("--run-dir", type=Path, help="state, logs and configs (default: the site's run_dir)")
    up.add_argument("--fresh", action="store_true",
                    help="start a new run even if the run dir holds an unfinished one's checkpoint")
    up.set_defaults(func=c.up)
    st = sub.add_parser("status", help="what is alive, each robot's pose age and link health")
    st.add_argument("--run-dir", type=Path, default=Path("run"), help="the run folder of `swarm up` (default: run)")
    st.add_argument("--json", action="store_true", help="print JSON instead of a table")
    st.set_defaults(func=c.status)
    dn = sub.add_parser("down", help="stop everything `swarm up` started")
    dn.add_argument("--run-dir", type=Path, default=Path("run"), help="the run folder of `swarm up` (default: run)")
    dn.set_defaults(func=c.down)


def tool(sub: argparse._SubParsersAction) -> None:
    v = sub.add_parser("view", help="a live view of the swarm in the browser (read-only on the bus)",
                       description="Join the bus read-only and serve a page drawing the swarm live.")
    v.add_argument("--listen", dest="serve", default="127.0.0.1:8080", metavar="HOST:PORT",
                   help="where the web page is served (default: 127.0.0.1:8080)")
    v.add_argument("--scenario", type=Path,
                   help="scenario TOML for what is not on the wire: obstacles, home region, arena size")
    v.add_argument("--rate", type=float, default=20.0, help="page updates per second (default: 20)")
    o.zenoh(v, mode="client", listen=False)
    v.set_defaults(func=c.view)

    rp = sub.add_parser("replay", help="publish a recording again on its keys, paced by simulated time")
    rp.add_argument("recording", type=Path, metavar="FILE.mcap", help="a `swarm run --record` file")
    rp.add_argument("--speed", type=float, default=1.0, help="x simulated time; 0 = as fast as possible")
    o.zenoh(rp)
    rp.set_defaults(func=c.replay)

    pl = sub.add_parser("plot", help="trajectories and snapshots from a recording")
    pl.add_argument("recording", type=Path, metavar="FILE.mcap", help="a `swarm run --record` file")
    pl.add_argument("--out", type=Path, help="folder for the PNGs (default: <recording>-plot beside it)")
    pl.add_argument("--scenario", type=Path, help="scenario or site TOML for the arena (default: the recording's)")
    pl.set_defaults(func=c.plot)

    for name, what in (("echo", "print each decoded message on a key"), ("hz", "message rates on a key")):
        e = sub.add_parser(name, help=what, description=f"{what.capitalize()}, like `ros2 topic {name}`.")
        e.add_argument("key", help="key expression, e.g. swarm/frame, swarm/cmd/3, swarm/**")
        e.add_argument("--count", type=int, default=0, help="stop after this many messages (default: never)")
        if name == "hz":
            e.add_argument("--window", type=float, default=1.0, help="seconds per printed rate (default: 1)")
        o.zenoh(e, mode="client", listen=False)
        e.set_defaults(func=c.echo if name == "echo" else c.hz)
