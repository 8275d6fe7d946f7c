"""The tables `swarm compare` writes: pure functions of the trials' summaries."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

Results = dict[tuple[str, str], list[dict[str, Any]]]  # (scenario, controller) -> summaries
PAPER_TIMES = {"paper-1-one-target": 145.0, "paper-2-one-target-obstacles": 160.0,
               "paper-3-two-targets": 155.0, "paper-4-two-targets-obstacles": 170.0}  # s, Sect. 5.2
EXPLORING = ("trap-", "maze-", "deadend-")  # scenario names whose goal allows 2.5x the bound
RATIO_GOAL, EXPLORING_GOAL = 1.5, 2.5


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def _path_ratio(s: dict[str, Any]) -> float:
    """Mean over robots of path length over straight-line distance to the target's edge."""
    r = [p / d for p, d in zip(s["path_length_cm"], s["straight_line_cm"], strict=True) if d > 1.0]
    return statistics.fmean(r) if r else 1.0


def figures(runs: list[dict[str, Any]]) -> dict[str, Any]:
    done = [s for s in runs if s["all_reached"]]
    times = [s["time_to_all_reached_s"] for s in done]
    ratios = [s["time_to_all_reached_s"] / s["lower_bound_s"] for s in done if s.get("lower_bound_s")]
    coll = [sum(s["collisions"][k] for s in runs) for k in ("robot_robot", "robot_wall", "robot_obstacle")]
    bounds = [s["lower_bound_s"] for s in runs if s.get("lower_bound_s") is not None]
    straight = [s.get("straight_bound_s", s["lower_bound_s"]) for s in runs]
    return {"n": len(runs), "done": len(done), "median": _median(times), "worst": max(times) if times else None,
            "ratio": _median(ratios), "bound": _median(bounds), "straight": _median([x for x in straight if x]),
            "collisions": coll, "path": _median([_path_ratio(s) for s in runs]),
            "failed": [s["seed"] for s in runs if not s["all_reached"]]}


def table(results: Results, names: list[str], controllers: tuple[str, ...]) -> str:
    lines = ["| scenario | controller | success | median s | worst s | median / bound | bound s | straight s "
             "| paper s | collisions r-r / wall / obst | path / straight |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        for ctrl in controllers:
            f = figures(results[(name, ctrl)])
            c = f["collisions"]
            lines.append(f"| {name} | {ctrl} | {f['done']}/{f['n']} | {_fmt(f['median'])} | {_fmt(f['worst'])} "
                         f"| {_fmt(f['ratio'], 2)} | {_fmt(f['bound'])} | {_fmt(f['straight'])} "
                         f"| {_fmt(PAPER_TIMES.get(name), 0)} | {c[0]} / {c[1]} / {c[2]} | {_fmt(f['path'], 2)} |")
    return "\n".join(lines)


def tracking(results: Results, names: list[str], controllers: tuple[str, ...]) -> str:
    lines = ["| scenario | controller | mean distance cm | max distance cm | time inside |", "|---|---|---|---|---|"]
    for name in names:
        for ctrl in controllers:
            runs = [s for s in results[(name, ctrl)] if "tracking" in s]
            if not runs:
                continue
            mean = statistics.median(statistics.fmean(s["tracking"]["mean_distance_cm"]) for s in runs)
            worst = statistics.median(max(s["tracking"]["max_distance_cm"]) for s in runs)
            inside = statistics.median(statistics.fmean(s["tracking"]["inside_fraction"]) for s in runs)
            lines.append(f"| {name} | {ctrl} | {mean:.1f} | {worst:.1f} | {100 * inside:.0f} % |")
    return "\n".join(lines) if len(lines) > 2 else "(no moving target)"


def goals(results: Results, names: list[str], controller: str = "improved", reference: str = "paper") -> list[str]:
    """Issue 11's goals for one controller, per scenario: what is met and what is not."""
    out = []
    for name in names:
        if (name, controller) not in results:
            continue
        f = figures(results[(name, controller)])
        misses = []
        if f["done"] < f["n"]:
            seeds = ", ".join(map(str, f["failed"]))
            misses.append(f"{f['n'] - f['done']}/{f['n']} trials not all reached (seeds {seeds})")
        if sum(f["collisions"]):
            misses.append("collisions r-r / wall / obst {} / {} / {}".format(*f["collisions"]))
        limit = EXPLORING_GOAL if name.startswith(EXPLORING) else RATIO_GOAL
        if f["ratio"] is not None and f["ratio"] > limit:
            misses.append(f"median {f['ratio']:.2f}x the bound (goal {limit}x)")
        if (name, reference) in results:
            ref = figures(results[(name, reference)])
            if ref["done"] == ref["n"] and f["median"] is not None and ref["median"] is not None \
                    and f["median"] > ref["median"]:
                misses.append(f"median {f['median']:.1f} s slower than {reference}'s {ref['median']:.1f} s")
        paper = PAPER_TIMES.get(name)
        if paper is not None and f["median"] is not None and f["median"] >= paper:
            misses.append(f"not faster than the paper's {paper:.0f} s")
        out.append(f"- {name}: " + ("met" if not misses else "; ".join(misses)))
    return out


def render(results: Results, names: list[str], controllers: tuple[str, ...], seeds: str, command: str) -> str:
    failed = [f"- {n} / {c}: seeds {', '.join(map(str, figures(v)['failed']))}"
              for (n, c), v in results.items() if figures(v)["failed"]]
    parts = [
        "# Results: controllers compared", "",
        "Produced by", "", f"    {command}", "",
        "in-process lockstep trials (the same agent and world code as the Zenoh runs),",
        f"seeds {seeds}, for each scenario and controller. Times are simulated seconds until",
        "every robot's centre has been inside a target area.", "",
        "- *bound*: the obstacle-aware lower bound (world/bound.py): the slowest robot's shortest",
        "  collision-free path into its nearest target area at v_max; *straight*: the same ignoring",
        "  obstacles. Both ignore turning and other robots, so no controller reaches them.",
        "- *paper s*: the time the paper reports for its real robots (Sect. 5.2).",
        "- *path / straight*: median over trials of the mean over robots of path length over the",
        "  straight-line distance.", "",
        table(results, names, controllers), "",
        "Moving targets, after they started moving, medians over trials of the robots' mean:", "",
        tracking(results, names, controllers), "",
        "Trials that did not finish within the time limit:", "",
        "\n".join(failed) or "- none", "",
    ]
    if "improved" in controllers:
        parts += ["Issue 11's goals for the improved controller, per scenario:", "",
                  "\n".join(goals(results, names)), ""]
    return "\n".join(parts)


def load_trials(paths: list[Path]) -> tuple[Results, list[str], tuple[str, ...]]:
    """Summaries from trials.jsonl files (later files win for a repeated trial)."""
    seen: dict[tuple[str, str, int], dict[str, Any]] = {}
    for p in paths:
        for line in p.read_text().splitlines():
            s = json.loads(line)
            seen[(s["scenario"], s["controller"], s["seed"])] = s
    names = sorted(dict.fromkeys(k[0] for k in seen), key=lambda n: (not n.startswith("paper-"), n))
    controllers = tuple(dict.fromkeys(k[1] for k in seen))
    results: Results = {(n, c): [] for n in names for c in controllers}
    for (n, c, _), s in sorted(seen.items()):
        results[(n, c)].append(s)
    return results, names, controllers
