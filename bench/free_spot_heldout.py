"""Held-out check of ctrl6's free_spot change (commit 5fc5948, reverted), improved controller,
in-process lockstep; docs/results.md, round 6.

Run in a tree at 5fc5948. Every trial runs with agents.improved.free_spot wrapped: each call
also computes main d44bbc2's answer (the SAFE_GAP pass only, else the centre; copied below).
free_spot is pure and a trial deterministic per seed, so a trial where the two never differ is
main's trial to the bit. At the first call where they differ the process forks: the child goes
on as main, the parent waits for it (never two at once), then goes on as the branch; the prefix
is run once. The trials match `swarm compare` on each tree (paper-5 seed 24, both sides).

    python bench/free_spot_heldout.py run OUT.jsonl JOBS.txt   # JOBS: "scenario.toml seed" a line
    python bench/free_spot_heldout.py table OUT.jsonl
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import statistics
import sys
import tempfile
from collections import defaultdict, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path


def main_free_spot(centre, radius, p, others):  # main d44bbc2's agents.improved.free_spot
    from agents.improved import SAFE_GAP
    best = None
    for ring in (0.0, 0.25, 0.5, 0.75, 1.0):
        r = ring * radius
        n = 1 if ring == 0 else 6 + int(ring * 18)
        for k in range(n):
            a = 2 * math.pi * k / n
            q = (centre[0] + r * math.cos(a), centre[1] + r * math.sin(a))
            if all(math.hypot(q[0] - o.x, q[1] - o.y) >= SAFE_GAP for o in others):
                cost = math.hypot(q[0] - p[0], q[1] - p[1])
                if best is None or cost < best[0]:
                    best = (cost, q)
    return centre if best is None else best[1]


BRANCH = None
COUNT = {"calls": 0, "differ": 0, "first": None}
STATE = {"child": False, "forked": False}


def job(args):
    mode, path, seed = args
    global BRANCH
    import msgspec

    import agents.improved as imp
    from world.local import run_local
    from world.scenario import load_scenario
    if BRANCH is None:
        BRANCH = imp.free_spot
    COUNT.update(calls=0, differ=0, first=None)
    STATE.update(child=False, forked=False)
    side_file = Path(tempfile.gettempdir()) / f"free-spot-{os.getpid()}-{Path(path).stem}-{seed}.json"

    def wrapped(centre, radius, p, others):
        # At the first call where the branch's answer differs from main's, fork: the child
        # goes on as main (main's answer now and after), the parent waits for it, then goes
        # on as the branch. The shared prefix is run once; two processes never run at once.
        a = BRANCH(centre, radius, p, others)
        m = main_free_spot(centre, radius, p, others)
        COUNT["calls"] += 1
        if a != m:
            COUNT["differ"] += 1
            if COUNT["first"] is None:
                COUNT["first"] = COUNT["calls"]
                pid = os.fork()
                if pid == 0:
                    STATE["child"] = True
                    imp.free_spot = main_free_spot
                    return m
                os.waitpid(pid, 0)
                STATE["forked"] = True
        return a

    imp.free_spot = wrapped if mode == "branch" else main_free_spot
    sc = load_scenario(Path(path), seed=seed)
    sc = dataclasses.replace(sc, controller=msgspec.structs.replace(sc.controller, name="improved"))
    try:
        summary, _ = run_local(sc, None)
    except BaseException:
        if STATE["child"]:
            os._exit(1)
        raise
    keep = ("scenario", "seed", "all_reached", "time_to_all_reached_s", "collisions", "sim_time_s",
            "wall_time_s", "end")
    r = {k: summary[k] for k in keep} | {"free_spot_calls": COUNT["calls"], "first_differ_call": COUNT["first"]}
    if STATE["child"]:
        side_file.write_text(json.dumps(r | {"side": "main", "differ": None}))
        os._exit(0)
    out = [r | {"side": mode, "differ": COUNT["differ"]}]
    if STATE["forked"]:
        out.append(json.loads(side_file.read_text()))
        side_file.unlink()
    return out


def run(out: Path, jobs: Path) -> None:
    """Trials already in OUT are skipped."""
    skip = {(json.loads(x)["scenario"], json.loads(x)["seed"]) for x in out.open()} if out.exists() else set()
    pending = deque(("branch", p, int(s)) for p, s in (line.split() for line in jobs.read_text().splitlines())
                    if (Path(p).stem, int(s)) not in skip)
    running = {}
    with ProcessPoolExecutor(2) as pool, out.open("a") as log:
        while pending or running:
            while pending and len(running) < 2:
                j = pending.popleft()
                running[pool.submit(job, j)] = j
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                running.pop(f)
                for r in f.result():
                    log.write(json.dumps(r) + "\n")
                    log.flush()
                    print(r["side"], r["scenario"], r["seed"], r["all_reached"], r["time_to_all_reached_s"],
                          r["collisions"], "differ", r["differ"], "first", r["first_differ_call"],
                          "calls", r["free_spot_calls"], "wall", r["wall_time_s"], flush=True)


def reached_time(r: dict) -> float:
    return r["time_to_all_reached_s"] if r["all_reached"] else r["sim_time_s"]


def cell(rs: list[dict]) -> str:
    ok = sum(r["all_reached"] for r in rs)
    med = statistics.median(reached_time(r) for r in rs)
    c = [sum(r["collisions"][k] for r in rs) for k in ("robot_robot", "robot_wall", "robot_obstacle")]
    return f"{ok}/{len(rs)} | {med:.2f} | {c[0]} / {c[1]} / {c[2]}"


def worse(x: dict, y: dict) -> bool:
    """Trial y worse than x: loses success, gains a contact, or is more than 0.5 s slower."""
    return ((x["all_reached"] and not y["all_reached"])
            or sum(y["collisions"].values()) > sum(x["collisions"].values())
            or (x["all_reached"] and y["all_reached"] and reached_time(y) > reached_time(x) + 0.5))


def table(trials: Path) -> None:
    rows = [json.loads(line) for line in trials.open()]
    br = {(r["scenario"], r["seed"]): r for r in rows if r["side"] == "branch"}
    mn = {(r["scenario"], r["seed"]): r for r in rows if r["side"] == "main"}
    seeds: dict[str, list[int]] = defaultdict(list)
    for name, seed in br:
        seeds[name].append(seed)
    print("| scenario | seeds | trials that differ | main: all reached | median s | contacts r-r / wall / obst "
          "| branch: all reached | median s | contacts r-r / wall / obst | trials better / worse |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in sorted(seeds, key=lambda n: (not n.startswith("paper"), n)):
        ss = sorted(seeds[name])
        b = [br[(name, s)] for s in ss]
        m = [mn.get((name, s), br[(name, s)]) for s in ss]  # no difference: main's trial is the branch's
        differ = sum((name, s) in mn for s in ss)
        n_worse = sum(worse(x, y) for x, y in zip(m, b, strict=True))
        n_better = sum(worse(y, x) and not worse(x, y) for x, y in zip(m, b, strict=True))
        span = f"{ss[0]}-{ss[-1]}" if ss == list(range(ss[0], ss[-1] + 1)) else ", ".join(map(str, ss))
        print(f"| {name} | {span} | {differ} | {cell(m)} | {cell(b)} | {n_better} / {n_worse} |")
    for (name, s), x in sorted(mn.items()):
        y = br[(name, s)]
        if worse(x, y) or worse(y, x):
            print(f"- {name} seed {s}: main {reached_time(x) if x['all_reached'] else 'not all reached'}, "
                  f"branch {reached_time(y) if y['all_reached'] else 'not all reached'} "
                  f"(contacts {sum(x['collisions'].values())} -> {sum(y['collisions'].values())})")


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        table(Path(sys.argv[2]))
