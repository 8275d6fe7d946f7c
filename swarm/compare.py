"""`swarm compare`: the paper's controller against the improved one on the five
paper scenarios, many seeds each, written to docs/results.md.

Trials run in-process (world.local: the same agents and world, same trajectory
as over Zenoh for a seed) in parallel across the cores.
"""

from __future__ import annotations

import dataclasses
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.progress import Progress
from world.local import run_local
from world.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = [
    ("paper-1-one-target", 145.0),
    ("paper-2-one-target-obstacles", 160.0),
    ("paper-3-two-targets", 155.0),
    ("paper-4-two-targets-obstacles", 170.0),
    ("paper-5-moving-target", None),
]  # with the time the paper reports for all robots reached (s), Sect. 5.2
CONTROLLERS = ("paper", "improved")


@dataclass(frozen=True)
class CompareConfig:
    seeds: int = 20
    out: Path = ROOT / "docs" / "results.md"
    pictures: Path | None = ROOT / "docs" / "img"
    workers: int = 2


def trial(args: tuple[str, str, int, Path | None]) -> dict[str, Any]:
    name, controller, seed, picture_dir = args
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml", seed=seed)
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, name=controller))
    out = picture_dir / f"{name}-{controller}" if picture_dir is not None else None
    summary, _ = run_local(sc, out)
    return summary


def _ratio(s: dict[str, Any]) -> float:
    """Mean over robots of path length over straight-line distance to the target's edge."""
    r = [p / d for p, d in zip(s["path_length_cm"], s["straight_line_cm"], strict=True) if d > 1.0]
    return statistics.fmean(r) if r else float("nan")


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def table(results: dict[tuple[str, str], list[dict[str, Any]]], seeds: int) -> str:
    lines = [
        "| scenario | controller | success | median s | worst s | median / bound | bound s (median) "
        "| paper s | collisions r-r / wall / obst | path / straight |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, paper_time in SCENARIOS:
        for ctrl in CONTROLLERS:
            runs = results[(name, ctrl)]
            done = [s["time_to_all_reached_s"] for s in runs if s["all_reached"]]
            ratios = [s["time_to_all_reached_s"] / s["lower_bound_s"] for s in runs if s["all_reached"]]
            coll = [sum(s["collisions"][k] for s in runs) for k in ("robot_robot", "robot_wall", "robot_obstacle")]
            lines.append(
                f"| {name} | {ctrl} | {len(done)}/{len(runs)} | {_fmt(statistics.median(done) if done else None)} "
                f"| {_fmt(max(done) if done else None)} | {_fmt(statistics.median(ratios) if ratios else None, 2)} "
                f"| {_fmt(statistics.median(s['lower_bound_s'] for s in runs))} | {_fmt(paper_time, 0)} "
                f"| {coll[0]} / {coll[1]} / {coll[2]} | {_fmt(statistics.median(_ratio(s) for s in runs), 2)} |")
    return "\n".join(lines)


def tracking(results: dict[tuple[str, str], list[dict[str, Any]]]) -> str:
    lines = ["| controller | mean distance cm | max distance cm | time inside |", "|---|---|---|---|"]
    for ctrl in CONTROLLERS:
        runs = [s for s in results[("paper-5-moving-target", ctrl)] if "tracking" in s]
        if not runs:
            continue
        mean = statistics.median(statistics.fmean(s["tracking"]["mean_distance_cm"]) for s in runs)
        worst = statistics.median(max(s["tracking"]["max_distance_cm"]) for s in runs)
        inside = statistics.median(statistics.fmean(s["tracking"]["inside_fraction"]) for s in runs)
        lines.append(f"| {ctrl} | {mean:.1f} | {worst:.1f} | {100 * inside:.0f} % |")
    return "\n".join(lines)


def run(cfg: CompareConfig) -> str:
    jobs = []
    for name, _ in SCENARIOS:
        for ctrl in CONTROLLERS:
            for seed in range(1, cfg.seeds + 1):
                jobs.append((name, ctrl, seed, cfg.pictures if seed == 1 else None))
    results: dict[tuple[str, str], list[dict[str, Any]]] = {(n, c): [] for n, _ in SCENARIOS for c in CONTROLLERS}
    bar = Progress(len(jobs), "trials", "compare")
    with ProcessPoolExecutor(cfg.workers) as pool:
        for i, ((name, ctrl, _, _), summary) in enumerate(zip(jobs, pool.map(trial, jobs), strict=True)):
            results[(name, ctrl)].append(summary)
            bar.update(i + 1)
    bar.close()
    failed = {k: [s["seed"] for s in v if not s["all_reached"]] for k, v in results.items()}
    body = RESULTS.format(
        seeds=cfg.seeds, table=table(results, cfg.seeds), tracking=tracking(results),
        failed="\n".join(f"- {n} / {c}: seeds {', '.join(map(str, f))}" for (n, c), f in failed.items() if f)
        or "- none",
    )
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    cfg.out.write_text(body)
    return body


RESULTS = """# Results: the paper's controller against the improved one

Produced by `swarm compare --seeds {seeds}` (in-process lockstep trials: the same
agent and world code as the Zenoh runs, which give the same trajectory for a
seed; see tests/test_local.py). Seeds 1..{seeds} for each of the five shipped
scenarios, six robots, 200 x 150 cm, paper parameters (c1 = c2 = 1.5, w = 0.5,
H = 40 ms, vmax = 9.4 cm/s). Times are simulated seconds until every robot's
centre has been inside a target area.

- *bound*: the straight-line lower bound, max over robots of the distance from
  its start to the nearest target's edge over vmax (ignores obstacles, turning
  and other robots, so no controller reaches it).
- *paper s*: the time the paper reports for its real robots (Sect. 5.2); the
  moving-target experiment gives no total.
- *path / straight*: median over trials of the mean over robots of path
  length over straight-line distance.

{table}

Moving target (paper-5), after it started moving, medians over trials of the
robots' mean:

{tracking}

Trials that did not finish within the time limit:

{failed}

How to read it: both controllers use the paper's parameters, sensors and speed
limit. The improved one knows less (distances, not target positions) and uses
it better: it places targets from ranges, leads the moving target, gives way
to robots before their sensors fire and picks a free spot in the area. The
straight-line bound ignores obstacles and other robots, so the ratio to it is
largest with obstacles. Our reading of the paper's controller already runs
several times faster than the paper's reported times: those were real P-2
robots with camera and radio latency, ours a simulation of them.

Pictures of seed 1 of each: `docs/img/<scenario>-<controller>/trajectories.png`
and `snapshots.png`. What each controller knows and does: docs/algorithm.md.
"""


def main(cfg: CompareConfig) -> int:
    print(run(cfg))
    return 0
