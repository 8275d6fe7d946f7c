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


def _zenoh(a: argparse.Namespace) -> ZenohConfig:
    return ZenohConfig(mode=a.mode, connect=tuple(a.connect), listen=tuple(a.listen))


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
    _clock_args(r)

    d = sub.add_parser("demo", help="the built-in one-target scenario with six robots")
    d.add_argument("--out", type=Path, default=Path("demo-out"))
    d.add_argument("--seed", type=int)

    a = sub.add_parser("agent", help="one robot's agent")
    a.add_argument("--id", type=int, required=True, help="robot id")
    a.add_argument("--scenario", type=Path, default=DEMO_SCENARIO,
                   help="scenario or site TOML giving arena, robot count and controller")
    a.add_argument("--seed", type=int)
    _zenoh_args(a)

    w = sub.add_parser("world", help="the simulated arena, camera and radios")
    w.add_argument("scenario", type=Path)
    w.add_argument("--out", type=Path)
    w.add_argument("--seed", type=int)
    w.add_argument("--wait-agents", type=int, help="agents alive before the first step (default: all)")
    _clock_args(w)
    _zenoh_args(w)

    ro = sub.add_parser("router", help="a Zenoh router")
    _zenoh_args(ro, mode="router")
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
                                      getattr(a, "port", None)))
    if a.command == "agent":
        from agents import node
        from agents.config import load_agent_config

        return node.main(load_agent_config(a.scenario, a.id, _zenoh(a), a.seed))
    if a.command == "world":
        from world import node as world_node
        from world.scenario import load_scenario

        sc = load_scenario(a.scenario, a.seed, a.clock)
        return world_node.main(world_node.WorldConfig(sc, _zenoh(a), a.out, a.wait_agents))
    if a.command == "router":
        from swarm import router

        if not a.listen:
            a.listen = ["tcp/127.0.0.1:7447"]
        return router.main(_zenoh(a))
    raise AssertionError(a.command)


if __name__ == "__main__":
    sys.exit(main())
