"""Sweeps, as pure logic: the file, its expansion into trials, one trial's
scenario file, results rows and the statistics of a cell. No processes here
(swarm/experiment.py runs them).

A sweep file:

    name = "topology-x-loss"
    scenarios = ["../scenarios/paper-1-one-target.toml"]  # relative to this file
    seeds = 10                      # 1..10, or a list [3, 5, 8]
    mode = "in-process"             # or "zenoh": every agent its own process
    [set]                           # applied to every trial
    sharing.radius = 60.0
    [vary]                          # the cartesian product of these
    sharing.topology = ["global", "radius", "ring", "none"]
    sharing.loss = [0.0, 0.5]
    controller.w = [0.3, 0.5]
    # a factor (any name) whose levels each set several keys, column value = label:
    topology = [{label = "global", sharing.topology = "global"},
                {label = "radius-30", sharing.topology = "radius", sharing.radius = 30.0}]

A key is any scenario key, dotted (`robots.count`, `controller.c1`,
`sharing.delay`, `time_limit`); the trial's scenario file is checked like any
other, so a misspelt key fails before anything runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from agents.config import ConfigError, Table, read_toml

MODES = ("zenoh", "in-process")
Value = str | int | float | bool
Setting = Value | list[Value]


@dataclass(frozen=True)
class Sweep:
    name: str
    source: Path
    scenarios: tuple[Path, ...]
    seeds: tuple[int, ...]
    mode: str
    fixed: tuple[tuple[str, Value], ...]
    vary: tuple[tuple[str, tuple[Value, ...]], ...]
    per_process: int = 1
    # (factor, label) -> the scenario keys that level sets
    linked: tuple[tuple[tuple[str, Value], tuple[tuple[str, Setting], ...]], ...] = ()

    def settings(self, key: str, value: Value) -> list[tuple[str, Setting]]:
        """The scenario keys one factor level sets."""
        for (k, label), sets in self.linked:
            if k == key and label == value:
                return list(sets)
        return [(key, value)]


@dataclass(frozen=True)
class Trial:
    scenario: Path
    seed: int
    params: tuple[tuple[str, Value], ...]  # the varied keys' values, in the sweep's order

    @property
    def cell(self) -> str:
        """Everything but the seed: trials of one cell differ only by chance."""
        return "|".join([self.scenario.stem, *(f"{k}={v}" for k, v in self.params)])

    @property
    def ident(self) -> str:
        return f"{self.cell}|seed={self.seed}"

    @property
    def folder(self) -> str:
        """A file-system-safe name that is still readable, unique by its hash."""
        slug = re.sub(r"[^A-Za-z0-9.=_-]+", "_", self.ident)[:80]
        return f"{slug}-{hashlib.sha1(self.ident.encode()).hexdigest()[:8]}"


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def _scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool))


def _setting(v: Any) -> bool:
    """A scalar, or an array of them (robots.home)."""
    return _scalar(v) or (isinstance(v, list) and bool(v) and all(_scalar(x) for x in v))


def load_sweep(path: Path, mode: str | None = None) -> Sweep:
    t = read_toml(path)
    t.reject_unknown({"name", "scenarios", "seeds", "mode", "set", "vary", "per_process"})
    names = t.data.get("scenarios")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise t.fail("scenarios", "must be a non-empty array of scenario file names")
    scenarios = tuple((path.parent / n).resolve() for n in names)
    for s in scenarios:
        if not s.is_file():
            raise t.fail("scenarios", f"no such file {s}")
    seeds = _seeds(t)
    fixed = _flatten(t.table("set").data)
    for k, v in fixed.items():
        if not _setting(v):
            raise t.fail(f"set.{k}", "must be a number, string, bool or an array of them")
    vary = _flatten(t.table("vary").data)
    linked: list[tuple[tuple[str, Value], tuple[tuple[str, Setting], ...]]] = []
    for k, v in vary.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            levels = _linked(t, k, v)
            linked += [((k, label), sets) for label, sets in levels]
            vary[k] = [label for label, _ in levels]
        elif not isinstance(v, list) or not v or not all(_scalar(x) for x in v):
            raise t.fail(f"vary.{k}", "must be a non-empty array of numbers, strings or bools, or of tables")
        if k in fixed:
            raise t.fail(f"vary.{k}", "is also under [set]")
        if k == "seed":
            raise t.fail("vary.seed", "use seeds = ... instead")
    return Sweep(
        name=t.text("name", path.stem), source=path, scenarios=scenarios, seeds=seeds,
        mode=mode or t.text("mode", "zenoh", MODES), fixed=tuple(fixed.items()),
        vary=tuple((k, tuple(v)) for k, v in vary.items()), per_process=t.whole("per_process", 1, 1),
        linked=tuple(linked))


def _seeds(t: Table) -> tuple[int, ...]:
    v = t.data.get("seeds", 1)
    if isinstance(v, int) and not isinstance(v, bool) and v >= 1:
        return tuple(range(1, v + 1))
    if isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        return tuple(v)
    raise t.fail("seeds", "must be a count >= 1 or an array of integers")


def _linked(t: Table, key: str, levels: list[dict[str, Any]]) -> list[tuple[str, tuple[tuple[str, Setting], ...]]]:
    """A linked factor's levels: (label, the settings it makes)."""
    out = []
    for i, level in enumerate(levels):
        sets = _flatten({kk: vv for kk, vv in level.items() if kk != "label"})
        label = level.get("label")
        if not isinstance(label, str) or not label or not sets:
            raise t.fail(f"vary.{key}[{i}]", "a linked level needs a label and at least one key")
        if not all(_setting(x) for x in sets.values()):
            raise t.fail(f"vary.{key}[{i}]", "values must be numbers, strings, bools or arrays of them")
        out.append((label, tuple(sets.items())))
    if len({label for label, _ in out}) != len(out):
        raise t.fail(f"vary.{key}", "labels must differ")
    return out


def expand(sw: Sweep) -> list[Trial]:
    """Every trial, cells in the sweep's order, seeds innermost, so a partial run
    covers whole cells first."""
    keys = [k for k, _ in sw.vary]
    out: list[Trial] = []
    for sc in sw.scenarios:
        for combo in itertools.product(*(v for _, v in sw.vary)):
            params = tuple(zip(keys, combo, strict=True))
            out.extend(Trial(sc, seed, params) for seed in sw.seeds)
    return out


def scenario_data(sw: Sweep, trial: Trial) -> dict[str, Any]:
    """The base scenario's TOML data with the sweep's settings, the trial's values and seed."""
    with trial.scenario.open("rb") as fh:
        data = tomllib.load(fh)
    varied = [s for k, v in trial.params for s in sw.settings(k, v)]
    for key, value in (*sw.fixed, *varied, ("seed", trial.seed)):
        node = data
        *path, last = key.split(".")
        for p in path:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"{sw.source}: {key}: {p} is not a table in {trial.scenario.name}")
            node = nxt
        node[last] = value
    return data


def dump_toml(data: dict[str, Any]) -> str:
    """A scenario as TOML text (tomli-w); tomllib reads it back to the same data."""
    return tomli_w.dumps(data)


def row(trial: Trial, summary: dict[str, Any]) -> dict[str, Any]:
    """One results.csv row: the trial, then every summary field; maps of figures are
    spread into columns, anything longer (per-robot lists, per-process drops) is JSON."""
    out: dict[str, Any] = {"trial": trial.ident, "cell": trial.cell, "scenario_file": trial.scenario.stem,
                           "seed": trial.seed}
    out |= {k: v for k, v in trial.params}
    for k, v in summary.items():
        if isinstance(v, dict) and all(_scalar(x) or x is None for x in v.values()):
            out |= {f"{k}.{kk}": vv for kk, vv in v.items()}
        elif isinstance(v, (dict, list)):
            out[k] = json.dumps(v, separators=(",", ":"))
        elif k not in out:
            out[k] = v
    return out


def quantile(xs: list[float], q: float) -> float:
    """Linear-interpolated quantile that lets +inf through (a trial that never finished)."""
    s = sorted(xs)
    pos = q * (len(s) - 1)
    lo, hi = math.floor(pos), math.ceil(pos)
    if lo == hi or s[lo] == s[hi]:
        return s[lo]
    if math.isinf(s[hi]):
        return math.inf
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


@dataclass(frozen=True)
class CellStats:
    n: int
    success: float  # fraction of trials where every robot reached a target
    median: float  # s to all reached; a trial that did not finish counts as +inf
    q1: float
    q3: float
    collisions: float  # mean per trial, all kinds

    @property
    def iqr(self) -> float:
        return self.q3 - self.q1


def trial_time(r: dict[str, Any]) -> float:
    """s until every robot reached a target; +inf for a trial that never got there."""
    if r.get("all_reached") in (True, "True") and r.get("time_to_all_reached_s") not in (None, ""):
        return float(r["time_to_all_reached_s"])
    return math.inf


def cell_stats(rows: list[dict[str, Any]]) -> CellStats:
    times = [trial_time(r) for r in rows]
    coll = [sum(float(r.get(f"collisions.{k}", 0) or 0) for k in ("robot_robot", "robot_wall", "robot_obstacle"))
            for r in rows]
    return CellStats(len(rows), sum(not math.isinf(t) for t in times) / len(rows), quantile(times, 0.5),
                     quantile(times, 0.25), quantile(times, 0.75), sum(coll) / len(rows))
