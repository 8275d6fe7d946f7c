"""Option groups several `swarm` subcommands share (swarm/cli.py): zenoh endpoints
and credentials, the world's clock, the seed, --set overrides, hardware in the loop."""

from __future__ import annotations

import argparse
from pathlib import Path


def zenoh(p: argparse.ArgumentParser, mode: str = "peer", listen: bool = True) -> None:
    g = p.add_argument_group("zenoh")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    if listen:
        g.add_argument("--listen", dest="zlisten", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to listen on (repeatable)")
    g.add_argument("--mode", choices=("peer", "client", "router"), default=mode,
                   help=f"how this process joins the bus (default: {mode})")
    g.add_argument("--user", default="", help="usrpwd username (deploy/README.md: robotN, world, tracker, ...)")
    g.add_argument("--credentials", type=Path, metavar="FILE",
                   help="user:password lines; the password of --user is read from it")
    g.add_argument("--tls-ca", default="", metavar="PEM", help="CA certificate trusted for tls/ endpoints")
    g.add_argument("--config", default="", metavar="FILE.json5",
                   help="a zenoh config file (routers: auth, access control, TLS); flags override it")


def clock(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--lockstep", dest="clock", action="store_const", const="lockstep",
                   help="the world waits for every agent's command before each step (reproducible; default)")
    g.add_argument("--realtime", dest="clock", action="store_const", const="realtime",
                   help="the world steps on wall-clock ticks whatever the agents do, as real robots would")


def seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, help="random seed for every draw (default: the scenario's seed)")


def sets(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help=f"override a {what} key, value in TOML (e.g. controller.w=0.7); repeatable")


def hil(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hil", action="store_true",
                   help="hardware in the loop: each body runs its firmware in simavr, commands go over the real "
                        "gateway, a simulated XBee coordinator and a radio model (lockstep, or --realtime on "
                        "the wall clock; docs/hil.md)")
    p.add_argument("--hil-config", type=Path, metavar="FILE.toml",
                   help="radio mode, loss and latency, and faults to inject (docs/hil.md)")
    p.add_argument("--hil-build", type=Path, metavar="DIR",
                   help="where the firmware and simavr harness are built (default: OUT/firmware)")
    p.add_argument("--camera", action="store_true",
                   help="with --hil: the world renders each step's overhead image and the real `swarm tracker` "
                        "publishes the poses it finds in it (docs/hil.md)")
