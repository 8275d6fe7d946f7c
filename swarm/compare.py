"""`swarm compare`: controllers against each other on scenarios, many seeds each.

By default the paper's and the improved controller on the five paper
scenarios; `--suite scenarios/bench` adds the benchmark suite, `--controllers`
any registry names (agents/registry.py, user controllers included). Writes
results.md (the table) and trials.jsonl (every summary) to an output folder,
out/compare unless told otherwise (`--out docs/results.md` replaces the
shipped one). Trials run in-process (world.local: the same agents and world,
the same trajectory as over Zenoh for a seed) in parallel across the cores.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from swarm.compare_report import Results, load_trials, render
from swarm.progress import Progress
from world.local import run_local
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
PAPER = tuple(ROOT / "scenarios" / f"{n}.toml" for n in (
    "paper-1-one-target", "paper-2-one-target-obstacles", "paper-3-two-targets",
    "paper-4-two-targets-obstacles", "paper-5-moving-target"))
CONTROLLERS = ("paper", "improved")


@dataclass(frozen=True)
class CompareConfig:
    seeds: int = 20
    out: Path = Path("out") / "compare" / "results.md"
    pictures: Path | None = None  # seed 1 of each scenario and controller drawn here
    workers: int = 2
    scenarios: tuple[Path, ...] = PAPER
    controllers: tuple[str, ...] = CONTROLLERS
    first_seed: int = 1


def suite(folder: Path) -> tuple[Path, ...]:
    """Every scenario of a benchmark folder, in name order."""
    found = tuple(sorted(folder.glob("*.toml")))
    if not found:
        raise ValueError(f"{folder}: no scenarios (*.toml) in it")
    return found


def trial(args: tuple[Path, str, int, Path | None]) -> dict[str, Any]:
    path, controller, seed, picture_dir = args
    sc = load_scenario(path, seed=seed)
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name=controller))
    out = picture_dir / f"{sc.name}-{controller.replace(':', '-').replace('/', '-')}" if picture_dir else None
    summary, _ = run_local(sc, out)
    return summary | {"controller": controller}


def run(cfg: CompareConfig) -> str:
    seeds = range(cfg.first_seed, cfg.first_seed + cfg.seeds)
    jobs = [(p, c, s, cfg.pictures if s == cfg.first_seed else None)
            for p in cfg.scenarios for c in cfg.controllers for s in seeds]
    names = [load_scenario(p).name for p in cfg.scenarios]  # fails early on a bad file
    results: Results = {(n, c): [] for n in names for c in cfg.controllers}
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    trials = cfg.out.with_name("trials.jsonl")
    bar = Progress(len(jobs), "trials", "compare")
    with ProcessPoolExecutor(cfg.workers) as pool, trials.open("w") as log:
        for i, summary in enumerate(pool.map(trial, jobs)):
            results[(summary["scenario"], summary["controller"])].append(summary)
            log.write(json.dumps(summary) + "\n")
            log.flush()  # a long run's finished trials survive an interrupt
            bar.update(i + 1)
    bar.close()
    command = " ".join(["swarm compare", *sys.argv[2:]]) if sys.argv[1:2] == ["compare"] else "swarm compare"
    body = render(results, names, cfg.controllers, f"{cfg.first_seed}..{cfg.first_seed + cfg.seeds - 1}", command)
    cfg.out.write_text(body)
    print(f"wrote {cfg.out} and {trials}", file=sys.stderr)
    return body


def render_saved(trials: list[Path], out: Path) -> int:
    """`swarm compare --from`: the table of earlier runs' trials, merged."""
    results, names, controllers = load_trials(trials)
    per_row = {tuple(sorted(s["seed"] for s in runs)) for runs in results.values()}
    seeds = ", ".join(map(str, sorted({s for row in per_row for s in row})))
    if len(per_row) > 1:  # merged runs of different seeds: say so, not "every seed for every row"
        seeds = f"{seeds} (not every row ran every seed: the success column counts each row's trials)"
    command = "swarm compare " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["compare"] else "swarm compare --from"
    body = render(results, names, controllers, seeds, command)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(body)
    print(body)
    return 0


def main(cfg: CompareConfig) -> int:
    print(run(cfg))
    return 0
