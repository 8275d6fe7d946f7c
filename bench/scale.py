"""Scale benchmark: 6 to 10000 robots, each figure a ratio to the numpy reference.

    .venv/bin/python bench/scale.py [--sizes 6,50,100,1000,5000,10000] [--zenoh-max 1000] [--split]
    (--split: CPU per step by part, the controllers one by one and stepped together;
     --parts: CPU per step of the in-process run itself by where it goes)
    .venv/bin/python bench/scale.py --flood shared|per-agent --sizes 1000,5000

Per size, in this run: the reference (bench/reference.py at the same n, steps
per CPU-second for in-process figures, per wall second for Zenoh ones); the
in-process lockstep run (world/local.py) in a child process of its own, capped
at MEM_CAP of address space: steady steps per CPU-second (after the first
steps, whose claim flood is reported apart), the first steps' cost and the
child's peak memory; up to --zenoh-max robots, Zenoh lockstep (simulated steps
per wall second) and Zenoh real time (latency frame -> command p50/p99, missed
(tick, robot) answers, late ticks), agents hosted several per process.
docs/benchmarks.md "## Scale" records one run. Run by hand, with `nice`; never
part of the tests.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

from reference import rate  # bench/ is on the path when this file runs

from agents import keys
from agents.agent import AgentCore, Outbox, shared_sight
from agents.config import AgentConfig
from agents.controllers import Observation, PaperController
from agents.messages import Frame
from agents.runtime import calm_gc
from agents.sight import FrameView
from agents.vecpaper import PaperBatch
from swarm.run import RunConfig, run
from swarm.sweep import dump_toml
from world.local import run_local, swarm_bus, swarm_nodes
from world.scenario import load_scenario
from world.sim import make_arena

HERE = Path(__file__).resolve().parent

PER_PROCESS = {6: 1, 50: 10, 100: 25, 1000: 250}
LOCAL_STEPS = {6: 500, 50: 200, 100: 100, 1000: 50, 5000: 25, 10000: 25}  # in-process steps timed
SIM_S = {6: 10.0, 50: 10.0, 100: 10.0, 1000: 2.0}  # simulated seconds per Zenoh lockstep run
REAL_S = {6: 10.0, 50: 10.0, 100: 10.0, 1000: 4.0}
WARM = 2  # steps left out of the steady rate: the first claims reach every agent at step 1
MEM_CAP = 6 << 30  # bytes of address space for an in-process child; beyond it the size "stops"


def scenario(n: int, limit: float, d: Path, clock: str) -> Path:
    with (HERE / "scenarios" / f"swarm-{n}.toml").open("rb") as fh:
        data = tomllib.load(fh)
    data["time_limit"] = max(1.0, limit)
    data.setdefault("clock", {})["mode"] = clock
    p = d / f"scale-{n}-{clock}.toml"
    p.write_text(dump_toml(data))
    return p


def local(n: int) -> dict[str, Any]:
    """In this process: one in-process run of LOCAL_STEPS[n] steps (world/local.py's run_local
    without its summary's extras), timed per step of the arena. Timed by the world's
    `on_step`, not a tap: a tap hears every put, so a batched step would encode its
    reports and commands for it."""
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(scenario(n, LOCAL_STEPS[n] * 0.04, Path(tmp), "lockstep"))
    marks: list[float] = []
    t0 = time.process_time()
    world, agents = swarm_nodes(sc)
    world.on_step = lambda _w, _c: marks.append(time.process_time())
    with calm_gc(n):
        marks.append(time.process_time())
        swarm_bus(world, agents).run()  # marks: the run's start (step 0's frame), then each step's end
    assert world.summary is not None
    steady = (len(marks) - 1 - WARM) / (marks[-1] - marks[WARM])
    # The least CPU one steady step took: the figure a loaded machine disturbs least
    best = min(b - a for a, b in zip(marks[WARM:], marks[WARM + 1:], strict=False))
    return {"local_steps_per_cpu_s": round(steady, 1), "best_step_ms": round(best * 1e3, 3),
            "first_steps_s": round(marks[WARM] - marks[0], 3),
            "setup_s": round(marks[0] - t0, 3), "steps": world.summary["steps"],
            "peak_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)}


def local_child(n: int) -> dict[str, Any]:
    """`local` in a child process (its own peak memory), with its address space capped."""
    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEM_CAP, MEM_CAP))

    p = subprocess.run([sys.executable, __file__, "--local", str(n)], capture_output=True, text=True,
                       preexec_fn=cap, check=False)
    if p.returncode != 0:
        tail = (p.stderr.strip().splitlines() or ["?"])[-1]
        return {"local_stopped": f"exit {p.returncode}: {tail[:120]}"}
    out: dict[str, Any] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def split(n: int, steps: int = 10, together: bool = False) -> dict[str, float]:
    """CPU ms per step by part, the agents driven as world/local.py does without the
    per-robot sensor and command messages: frame build, encode + decode, agents, world.
    `together`: the agents' controllers stepped as one batch (agents/vecpaper.py)."""
    sc = load_scenario(HERE / "scenarios" / f"swarm-{n}.toml")
    arena = make_arena(sc)
    cfgs = [AgentConfig(i, sc.seed, sc.limits, sc.controller) for i in range(n)]
    sight = shared_sight(cfgs[0])
    agents = [AgentCore(c, sight=sight) for c in cfgs]
    batch = PaperBatch([a.controller for a in agents]) if together else None  # type: ignore[misc]
    tot = dict.fromkeys(("frame_ms", "codec_ms", "agents_ms", "claims_ms", "world_ms"), 0.0)
    for k in range(WARM + steps):
        t = [time.process_time()]
        frame = Frame(arena.k, arena.t, arena.poses(), arena.target_messages())
        t.append(time.process_time())
        frame = Frame.decode(frame.encode(), sc.limits)
        t.append(time.process_time())
        if batch is None:
            outs = [a.on_frame(frame) for a in agents]
        else:
            seen = [a.observe(frame) for a in agents]
            rows = [i for i, o in enumerate(seen) if isinstance(o, Observation)]
            decided = dict(zip(rows, batch.step(rows, [seen[i] for i in rows]), strict=True))  # type: ignore[misc]
            outs = [o if isinstance(o, Outbox) else a.act(frame, decided[i])
                    for i, (a, o) in enumerate(zip(agents, seen, strict=True))]
        t.append(time.process_time())
        for o in outs:
            if o.claim is not None:
                for a in agents:
                    a.on_gbest(o.claim)
        t.append(time.process_time())
        arena.step({o.command.robot: (o.command.left, o.command.right) for o in outs})
        t.append(time.process_time())
        if k >= WARM:
            for i, name in enumerate(tot):
                tot[name] += (t[i + 1] - t[i]) * 1e3 / steps
    return {k: round(v, 2) for k, v in tot.items()}


def parts(n: int) -> dict[str, float]:
    """CPU ms per step of an in-process run (world/local.py, LOCAL_STEPS[n] steps, set-up
    and first steps included) by where it goes, each part timed by wrapping its calls
    (so a little high): the hosted agents' answers to frames (of which the controllers'
    batch, of which its arrays; the group's claim intake, observations and plans), agents
    alone (of which their controllers; `act` and `answer`), the frame view's neighbour
    query, each agent's sensor report, the world's commands (of which its `_advance`:
    its step and puts)."""
    import agents.node
    import agents.together
    import agents.vecpaper
    import world.core
    import world.sim

    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(scenario(n, LOCAL_STEPS[n] * 0.04, Path(tmp), "lockstep"))
    spent: dict[str, float] = {}
    where = [(agents.together.StepGroup, "_answer_all", "group_answer_ms"),
             (agents.vecpaper.PaperBatch, "step", "batch_step_ms"),
             (agents.vecpaper.PaperBatch, "_draw_and_finish", "batch_arrays_ms"),
             (agents.node.AgentNode, "_sensors", "sensors_ms"), (AgentCore, "on_frame", "alone_frame_ms"),
             (world.sim.Arena, "step", "arena_step_ms"), (world.core.WorldNode, "_step_puts", "world_puts_ms"),
             (PaperController, "step", "controllers_alone_ms"), (FrameView, "_neighbours", "neighbours_ms"),
             (agents.together.StepGroup, "_accept", "group_accept_ms"),
             (agents.together.StepGroup, "_observe", "group_observe_ms"),
             (agents.together.StepGroup, "_plan_plain", "group_plan_ms"),
             (AgentCore, "act", "act_ms"), (agents.node.AgentNode, "answer", "answer_ms"),
             (world.core.WorldNode, "_cmd", "world_cmd_ms"), (world.core.WorldNode, "_advance", "world_advance_ms")]

    def timed(f: Any, label: str) -> Any:
        def g(*a: Any) -> Any:
            t = time.process_time()
            try:
                return f(*a)
            finally:
                spent[label] = spent.get(label, 0.0) + time.process_time() - t
        return g

    keep = [(cls, name, getattr(cls, name)) for cls, name, _ in where]
    for (cls, name, label), (_, _, f) in zip(where, keep, strict=True):
        setattr(cls, name, timed(f, label))
    try:
        t0 = time.process_time()
        s, _ = run_local(sc)
        total = time.process_time() - t0
    finally:
        for cls, name, f in keep:
            setattr(cls, name, f)
    return {"total_ms": round(total * 1e3 / s["steps"], 2),
            **{k: round(v * 1e3 / s["steps"], 2) for k, v in spent.items()}}


def flood(n: int, shared: bool) -> dict[str, float]:
    """CPU s of the first claims as the hosted agent nodes handle them: every claim of
    step 0 fanned out to each node subscribed to claims, then frame 1 (its
    controller steps included, the same with and without the shared inbox)."""
    import agents.host

    sc = load_scenario(HERE / "scenarios" / f"swarm-{n}.toml")
    arena = make_arena(sc)
    cfgs = [AgentConfig(i, sc.seed, sc.limits, sc.controller, sharing=sc.sharing) for i in range(n)]
    keep = agents.host.shares_claims
    if not shared:
        agents.host.shares_claims = lambda cfgs: False
    try:
        nodes = agents.host.hosted(cfgs)
    finally:
        agents.host.shares_claims = keep
    subscribed = [n.routes()[keys.GBEST_ALL] for n in nodes if keys.GBEST_ALL in n.routes()]
    out = dict.fromkeys(("hear_s", "frame1_s"), 0.0)
    for k in range(2):
        payload = Frame(arena.k, arena.t, arena.poses(), arena.target_messages()).encode()
        t0 = time.process_time()
        puts = [p for node in nodes for p in node.routes()[keys.FRAME](keys.FRAME, payload, arena.t)]
        t1 = time.process_time()
        claims = [p for p in puts if getattr(p, "key", "").startswith(keys.GBEST_ALL[:-1])]
        for p in claims:
            for h in subscribed:
                h(p.key, p.payload, arena.t)
        t2 = time.process_time()
        if k == 0:
            out["hear_s"], out["claims"] = round(t2 - t1, 3), len(claims)
        else:
            out["frame1_s"] = round(t1 - t0, 3)
        arena.step({nd.robot: (0.0, 0.0) for nd in nodes})
    return out


def zenoh(n: int, d: Path) -> dict[str, Any]:
    s = run(RunConfig(scenario(n, SIM_S[n], d, "lockstep"), d / f"z{n}", per_process=PER_PROCESS[n]))
    r: dict[str, Any] = {"zenoh_steps_per_s": round(s["steps"] / s["wall_time_s"], 1)}
    s = run(RunConfig(scenario(n, REAL_S[n], d, "realtime"), d / f"r{n}", per_process=PER_PROCESS[n]))
    lat = s["latency_ms"] or {}
    return r | {"lat_p50_ms": lat.get("p50"), "lat_p99_ms": lat.get("p99"), "missed_ticks": s["missed_ticks"],
                "late_ticks": f"{s['late_ticks']} / {s['steps']}",
                "missed_fraction": round(s["missed_ticks"] / max(1, s["steps"] * n), 4)}


COLS = ["robots", "ref_steps_per_cpu_s", "local_steps_per_cpu_s", "local_ratio", "best_step_ms", "first_steps_s",
        "peak_mb",
        "ref_steps_per_wall_s", "zenoh_steps_per_s", "zenoh_ratio", "lat_p50_ms", "lat_p99_ms", "missed_fraction",
        "late_ticks"]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="6,50,100,1000,5000,10000")
    p.add_argument("--zenoh-max", type=int, default=1000, help="largest size also run over Zenoh")
    p.add_argument("--local", type=int, help=argparse.SUPPRESS)  # the child's job
    p.add_argument("--split", action="store_true", help="only where a step's CPU goes, per size")
    p.add_argument("--flood", choices=("shared", "per-agent"), help="only the first claims' cost, per size")
    p.add_argument("--parts", action="store_true", help="only where an in-process step's CPU goes, per size")
    a = p.parse_args()
    if a.parts:
        for n in [int(x) for x in a.sizes.split(",")]:
            with calm_gc(n):
                print(json.dumps({"robots": n, **parts(n)}), flush=True)
        return
    if a.local:
        print(json.dumps(local(a.local)))
        return
    if a.flood:
        for n in [int(x) for x in a.sizes.split(",")]:
            print(json.dumps({"robots": n, "inbox": a.flood, **flood(n, a.flood == "shared")}), flush=True)
        return
    if a.split:
        for n in [int(x) for x in a.sizes.split(",")]:
            for together in (False, True):
                with calm_gc(n):  # as in-process runs and hosts step
                    got = split(n, 20, together=together)
                print(json.dumps({"robots": n, "together": together, **got}), flush=True)
        return
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(x) for x in a.sizes.split(",")]:
            ref, ref_wall = rate(n)
            r: dict[str, Any] = {"robots": n, "ref_steps_per_cpu_s": round(ref, 1),
                                 "ref_steps_per_wall_s": round(ref_wall, 1), **local_child(n)}
            if "local_steps_per_cpu_s" in r:
                r["local_ratio"] = round(r["local_steps_per_cpu_s"] / ref, 4)
            if n <= a.zenoh_max and n in PER_PROCESS:
                r |= zenoh(n, Path(tmp))
                r["zenoh_ratio"] = round(r["zenoh_steps_per_s"] / ref_wall, 4)
            rows.append(r)
            print(json.dumps(r), flush=True)
    print("| " + " | ".join(COLS) + " |\n|" + "---|" * len(COLS))
    for r in rows:
        print("| " + " | ".join(str(r.get(c, r.get("local_stopped", "-") if c == "local_steps_per_cpu_s" else "-"))
                                for c in COLS) + " |")


if __name__ == "__main__":
    main()
