"""`swarm`: one command line for every process. Parse, build the config, call main.

The subcommands are declared in swarm/subcommands.py (shared option groups in
swarm/options.py); each names its handler (swarm/commands.py) with set_defaults,
so main is a lookup, not a ladder.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

from agents.config import ConfigError
from swarm import subcommands

DESCRIPTION = """\
Cooperative multi-robot target tracking with PSO: every robot is its own agent
process sharing gBest over Zenoh. Start with `swarm demo`, then `swarm run
SCENARIO --out DIR`; watch with `swarm view`; deploy with `swarm up SITE`."""

EPILOG = "Every subcommand has its own --help. Docs: README.md, docs/scenarios.md."


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pso-swarm")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


class _Version(argparse.Action):
    """--version, looked up only when asked: reading the installed metadata cost every
    process ~0.1 CPU s at start-up (docs/benchmarks.md, suite section)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kw: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(f"{parser.prog} {_version()}")  # on stdout, as argparse's own version action
        parser.exit()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    subcommands.run(sub)
    subcommands.tool(sub)
    subcommands.process(sub)
    subcommands.hardware(sub)
    subcommands.site(sub)
    return p


def _default_action(argv: list[str]) -> list[str]:
    """`swarm tracker --camera ...` still means `swarm tracker track --camera ...`."""
    if len(argv) >= 2 and argv[0] == "tracker" and argv[1] not in ("track", "calibrate", "-h", "--help"):
        return ["tracker", "track", *argv[1:]]
    return argv


def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(_default_action(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.DEBUG if a.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("matplotlib").setLevel(logging.WARNING)
    try:
        return int(a.func(a))
    except ConfigError as exc:
        print(f"swarm {a.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
