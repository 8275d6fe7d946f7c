"""The scenario reference: every key of a scenario file with its type, unit, default and
bounds, and docs/scenarios.md generated from it.

    .venv/bin/python -m swarm.scenario_ref > docs/scenarios.md

The loader (world/scenario.py, agents/config.py) validates; this table
describes. tests/test_scenario_ref.py holds the two together: every key the
loader accepts is here (it records what the loader's unknown-key checks
allow), each documented default is what the loader gives when the key is
left out, each bound is one the loader enforces, and docs/scenarios.md is
this module's output.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from agents import const, registry
from agents.config import TOPOLOGIES, ControllerConfig, SharingConfig
from world.scenario import CLOCKS, UNTILS, Scenario

_C, _S = ControllerConfig(), SharingConfig()


@dataclass(frozen=True)
class Key:
    key: str  # dotted; "targets[]." is each [[targets]] table
    type: str
    unit: str
    default: Any  # None: required; a string in backticks: described, not a value
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    text: str = ""
    get: Callable[[Scenario], Any] | None = None  # the loaded value, to check the default


def _c(name: str, type_: str, unit: str, lo: float | None, hi: float | None, text: str) -> Key:
    return Key(f"controller.{name}", type_, unit, getattr(_C, name), lo, hi, text=text,
               get=lambda sc: getattr(sc.controller, name))


def _s(name: str, unit: str, lo: float | None, hi: float | None, text: str) -> Key:
    return Key(f"sharing.{name}", "number", unit, getattr(_S, name), lo, hi, text=text,
               get=lambda sc: getattr(sc.sharing, name))


KEYS: tuple[Key, ...] = (
    Key("name", "string", "", "`the file's stem`", text="the run's name in summaries and pictures"),
    Key("seed", "integer", "", 0, text="seeds every random draw; `--seed` overrides it", get=lambda sc: sc.seed),
    Key("time_limit", "number", "s simulated", 300.0, 1.0, text="the run stops here if not all reached",
        get=lambda sc: sc.time_limit),
    Key("arena.width", "number", "cm", const.ARENA_WIDTH, 10.0, get=lambda sc: sc.limits.width),
    Key("arena.height", "number", "cm", const.ARENA_HEIGHT, 10.0, get=lambda sc: sc.limits.height),
    Key("robots.count", "integer", "", 6, 1, get=lambda sc: sc.robots),
    Key("robots.home", "[x0, y0, x1, y1]", "cm", None, text="where robots start; inside the arena, x0 < x1, y0 < y1"),
    Key("robots.min_spacing", "number", "cm", 12.0, const.ROBOT_DIAMETER, text="between robot centres at the start",
        get=lambda sc: sc.min_spacing),
    Key("targets[].x", "number", "cm", None, text="centre; at least one [[targets]] table, inside the arena"),
    Key("targets[].y", "number", "cm", None),
    Key("targets[].radius", "number", "cm", 15.0, 1.0, get=lambda sc: sc.targets[0].radius),
    Key("targets[].path", "[[x, y], ...]", "cm", "`[]`", text="waypoints after the centre: a moving target"),
    Key("targets[].speed", "number", "cm/s", 0.0, 0.0, text="along the path", get=lambda sc: sc.targets[0].speed),
    Key("targets[].trigger", "number", "cm", 15.0, 0.0, text="a robot this close (centre to centre) starts it moving",
        get=lambda sc: sc.targets[0].trigger),
    Key("obstacles[].rect", "[x0, y0, x1, y1]", "cm", None, text="one per [[obstacles]] table, inside the arena"),
    Key("controller.name", "string", "", _C.name, choices=tuple(registry.BUILTIN),
        text="docs/algorithm.md; or your own: pkg.module:Class, file.py:Class (README)",
        get=lambda sc: sc.controller.name),
    _c("w", "number", "", 0.0, 1.5, "PSO inertia"),
    _c("c1", "number", "", 0.0, 10.0, "PSO cognitive (pBest) weight"),
    _c("c2", "number", "", 0.0, 10.0, "PSO social (gBest) weight"),
    _c("v_max", "number", "cm/s", 0.1, const.V_MAX, "top wheel speed"),
    _c("sample_time", "number", "s", 0.001, 1.0, "H, the PSO step"),
    _c("steer_gain", "number", "1/s", 0.1, 100.0, "turn rate per rad of heading error"),
    _c("obstacle_memory", "number", "s", 0.0, None, "how long a sensed obstacle is remembered"),
    _c("lookahead", "number", "cm", 0.0, None, "how far ahead 'near an obstacle' looks"),
    _c("resample", "integer", "", 0, None, "new random draws when the next position is near an obstacle"),
    _c("park_margin", "number", "cm", 0.0, None, "inside the target edge where a robot stops"),
    Key("until", "string", "", "all-reached", choices=UNTILS,
        text="when the run stops besides its time limit: every robot reached, or a moving target's path ended",
        get=lambda sc: sc.until),
    Key("hold", "number", "s simulated", 0.0, 0.0, text="the run goes on this long after `until` is met",
        get=lambda sc: sc.hold),
    Key("clock.mode", "string", "", "lockstep", choices=CLOCKS, text="`--lockstep` / `--realtime` override it",
        get=lambda sc: sc.clock),
    Key("clock.step", "number", "s", const.SAMPLE_TIME, 0.001, 1.0, text="simulated time per world step",
        get=lambda sc: sc.step),
    Key("clock.lockstep_timeout", "number", "s wall", const.LOCKSTEP_TIMEOUT, 0.01,
        text="a command missing this long counts as stop", get=lambda sc: sc.lockstep_timeout),
    Key("clock.command_timeout", "number", "s", const.COMMAND_TIMEOUT, 0.01,
        text="a command older than this means stop", get=lambda sc: sc.command_timeout),
    Key("sharing.topology", "string", "", _S.topology, choices=TOPOLOGIES, text="who hears whose gBest claims",
        get=lambda sc: sc.sharing.topology),
    _s("radius", "cm", 0.0, None, "receiver to claimer, for topology radius"),
    _s("loss", "", 0.0, 1.0, "probability that one claim is lost on one link"),
    _s("delay", "s simulated", 0.0, None, "added to every claim"),
    _s("jitter", "s simulated", 0.0, None, "uniform extra delay in [0, jitter]"),
)


def _fmt(v: Any) -> str:
    if v is None:
        return "required"
    if isinstance(v, str) and v.startswith("`"):
        return v.strip("`")
    return f"`{v!r}`" if isinstance(v, str) else f"`{v:g}`" if isinstance(v, float) else f"`{v}`"


def _bounds(k: Key) -> str:
    if k.choices:
        return " / ".join(f"`{c}`" for c in k.choices)
    lo = "" if k.lo is None else f"{k.lo:g}"
    hi = "" if k.hi is None else f"{k.hi:g}"
    return f"{lo} .. {hi}" if lo and hi else f">= {lo}" if lo else f"<= {hi}" if hi else ""


def markdown() -> str:
    lines = [
        "# Scenario files",
        "",
        "<!-- generated by `.venv/bin/python -m swarm.scenario_ref > docs/scenarios.md`; do not edit -->",
        "",
        "A scenario is a TOML file (`scenarios/*.toml`). Every key, its type, unit, default and bounds;",
        "an unknown key, a wrong type or a value out of bounds is an error naming the file and the key.",
        "Check a file without running it: `swarm scenario check FILE`. Override any key from the",
        "command line: `swarm run FILE --out DIR --set controller.w=0.7 --set robots.count=12`",
        "(`--set targets.0.speed=5` indexes an array of tables).",
        "",
        "| key | type | unit | default | bounds | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for k in KEYS:
        key = k.key.replace("targets[].", "[[targets]] ").replace("obstacles[].", "[[obstacles]] ")
        lines.append(f"| `{key}` | {k.type} | {k.unit} | {_fmt(k.default)} | {_bounds(k)} | {k.text} |")
    lines += ["", "Tables: `[arena]`, `[robots]`, `[controller]`, `[clock]`, `[sharing]`; arrays of tables:",
              "`[[targets]]`, `[[obstacles]]`. The five paper experiments ship as `scenarios/paper-*.toml`.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(markdown())
