"""Two sets of `swarm compare` trials, main against a branch, scenario by scenario.

    .venv/bin/python bench/judge.py MAIN.jsonl[,MORE.jsonl] BRANCH.jsonl[,MORE.jsonl]

The table docs/results.md's held-out rounds give (round 9 on).

A trial is worse if it loses success, gains a contact or is more than 0.5 s slower (better the
other way round); medians count a trial not all reached at its end time.
"""
from __future__ import annotations

import json
import statistics
import sys
from typing import Any

Trials = dict[tuple[str, int], dict[str, Any]]
SLOWER = 0.5  # s: a time difference smaller than this is neither better nor worse


def load(paths: str) -> Trials:
    out: Trials = {}
    for p in paths.split(","):
        with open(p) as f:
            for line in f:
                t = json.loads(line)
                out[(t["scenario"], t["seed"])] = t
    return out


def contacts(t: dict[str, Any]) -> tuple[int, int, int]:
    c = t["collisions"]
    return c["robot_robot"], c["robot_wall"], c["robot_obstacle"]


def finish_time(t: dict[str, Any]) -> float:
    return t["time_to_all_reached_s"] if t["all_reached"] else t["sim_time_s"]


def verdict(m: dict[str, Any], b: dict[str, Any]) -> int:
    """+1 better, -1 worse, 0 neither (or both)."""
    worse = (m["all_reached"] and not b["all_reached"]) or sum(contacts(b)) > sum(contacts(m)) or (
        m["all_reached"] and b["all_reached"] and finish_time(b) > finish_time(m) + SLOWER)
    better = (b["all_reached"] and not m["all_reached"]) or sum(contacts(b)) < sum(contacts(m)) or (
        m["all_reached"] and b["all_reached"] and finish_time(b) < finish_time(m) - SLOWER)
    return int(better) - int(worse)


def main() -> None:
    m, b = load(sys.argv[1]), load(sys.argv[2])
    print("| scenario | seeds | trials that differ | main: all reached | median s | contacts r-r / wall / obst"
          " | branch: all reached | median s | contacts r-r / wall / obst | trials better / worse |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for sc in dict.fromkeys(k[0] for k in m):
        ks = sorted(k for k in m if k[0] == sc and k in b)
        if not ks:
            continue
        differ = sum((finish_time(m[k]), m[k]["all_reached"], contacts(m[k]), m[k]["reach_time_s"])
                     != (finish_time(b[k]), b[k]["all_reached"], contacts(b[k]), b[k]["reach_time_s"]) for k in ks)
        v = [verdict(m[k], b[k]) for k in ks]

        def cell(d: Trials, ks: list[tuple[str, int]] = ks) -> str:
            c = " / ".join(str(sum(contacts(d[k])[i] for k in ks)) for i in range(3))
            reached, median = sum(d[k]["all_reached"] for k in ks), statistics.median(finish_time(d[k]) for k in ks)
            return f"{reached}/{len(ks)} | {median:.2f} | {c}"

        print(f"| {sc} | {ks[0][1]}-{ks[-1][1]} | {differ} | {cell(m)} | {cell(b)} | {v.count(1)} / {v.count(-1)} |")


if __name__ == "__main__":
    main()
