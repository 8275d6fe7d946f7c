"""Scale benchmark: 6, 50, 100 and 1000 robots; lockstep speed and real-time latency.

    .venv/bin/python bench/scale.py [--sizes 6,50,100,1000]

Per size: where a 40 ms tick goes (world step, frame encode and decode, one
agent's step), in-process lockstep speed, Zenoh lockstep speed and Zenoh real
time (latency frame -> command p50/p99, missed (tick, robot) answers, late
ticks), agents hosted several per process. docs/benchmarks.md "## Scale"
records one run. Run by hand on an otherwise idle machine; never part of the tests.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import tomllib
from pathlib import Path

from agents.agent import AgentCore
from agents.config import AgentConfig
from agents.messages import Frame
from swarm.run import RunConfig, run
from swarm.sweep import dump_toml
from world.local import run_local
from world.scenario import load_scenario
from world.sim import make_arena

HERE = Path(__file__).resolve().parent
PER_PROCESS = {6: 1, 50: 10, 100: 25, 1000: 250}
SIM_S = {6: 10.0, 50: 10.0, 100: 10.0, 1000: 2.0}  # simulated seconds per lockstep run
REAL_S = {6: 10.0, 50: 10.0, 100: 10.0, 1000: 4.0}


def scenario(n: int, limit: float, d: Path, clock: str) -> Path:
    with (HERE / "scenarios" / f"swarm-{n}.toml").open("rb") as fh:
        data = tomllib.load(fh)
    data["time_limit"] = limit
    data.setdefault("clock", {})["mode"] = clock
    p = d / f"scale-{n}-{clock}.toml"
    p.write_text(dump_toml(data))
    return p


def breakdown(n: int) -> dict[str, float]:
    sc = load_scenario(HERE / "scenarios" / f"swarm-{n}.toml")
    a = make_arena(sc)
    reps = 5 if n >= 1000 else 20
    t = time.perf_counter()
    for _ in range(reps):
        a.step({i: (5.0, 5.0) for i in range(a.n)})
    world = (time.perf_counter() - t) / reps
    t = time.perf_counter()
    for _ in range(reps):
        data = Frame(a.k, a.t, a.poses(), a.target_messages()).encode()
    enc = (time.perf_counter() - t) / reps
    t = time.perf_counter()
    for _ in range(reps):
        f = Frame.decode(data, sc.limits)
    dec = (time.perf_counter() - t) / reps
    agents = [AgentCore(AgentConfig(i, 1, sc.limits, sc.controller)) for i in range(min(n, 50))]
    t = time.perf_counter()
    for x in agents:
        x.on_frame(f)
    agent = (time.perf_counter() - t) / len(agents)
    return {"world_ms": world * 1e3, "encode_ms": enc * 1e3, "decode_ms": dec * 1e3, "agent_ms": agent * 1e3,
            "frame_kb": len(data) / 1024, "agents_ms": agent * n * 1e3}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="6,50,100,1000")
    sizes = [int(x) for x in p.parse_args().sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for n in sizes:
            r: dict[str, object] = {"robots": n, **{k: round(v, 2) for k, v in breakdown(n).items()}}
            s, _ = run_local(load_scenario(scenario(n, SIM_S[n], d, "lockstep")))
            r["local_steps_per_s"] = round(s["steps"] / s["wall_time_s"], 1)
            s = run(RunConfig(scenario(n, SIM_S[n], d, "lockstep"), d / f"z{n}", per_process=PER_PROCESS[n]))
            r["zenoh_steps_per_s"] = round(s["steps"] / s["wall_time_s"], 1)
            s = run(RunConfig(scenario(n, REAL_S[n], d, "realtime"), d / f"r{n}", per_process=PER_PROCESS[n]))
            lat = s["latency_ms"] or {}
            r |= {"rt_steps": s["steps"], "rt_wall_s": s["wall_time_s"], "lat_p50_ms": lat.get("p50"),
                  "lat_p99_ms": lat.get("p99"), "missed_ticks": s["missed_ticks"], "late_ticks": s["late_ticks"],
                  "missed_fraction": round(s["missed_ticks"] / max(1, s["steps"] * n), 3)}
            rows.append(r)
            print(json.dumps(r), flush=True)
    cols = ["robots", "world_ms", "encode_ms", "decode_ms", "agent_ms", "agents_ms", "local_steps_per_s",
            "zenoh_steps_per_s", "lat_p50_ms", "lat_p99_ms", "missed_ticks", "missed_fraction", "late_ticks"]
    print("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r.get(c)) for c in cols) + " |")


if __name__ == "__main__":
    main()
