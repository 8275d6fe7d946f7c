"""`swarm status`: what the bus says about a site `swarm up` started.

It reads the run dir's state.json, joins the bus as the read-only operator,
lists live tokens, listens about a second for a frame and fetches every
process's counters. A process's counters are filed under the stats key it
answered on (the router lets each user answer only on its own), never under
the name the payload gives.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from pathlib import Path
from typing import Any

from agents import keys
from agents.bus import fetch, session_for
from agents.config import ZenohConfig
from agents.messages import Frame, Stats
from swarm import secure
from swarm.supervise import STATE, read_state

STATUS_LISTEN = 1.0  # s wall, how long `swarm status` listens for a frame and answers


def survey(state: dict[str, Any], listen: float = STATUS_LISTEN) -> dict[str, Any]:
    """What the bus says: live tokens, each robot's pose age, every process's counters."""
    user, password = "", ""
    if state.get("operator"):
        user = state["operator"][0]
        password = secure.password_for(state["operator"][1], user)
    cfg = ZenohConfig(mode="client", connect=(state["connect"],), user=user, password=password)
    frames: list[tuple[float, bytes]] = []
    with session_for(cfg) as s:
        sub = s.declare_subscriber(keys.FRAME, lambda smp: frames.append((time.monotonic(),
                                                                          smp.payload.to_bytes())))
        tokens = sorted(str(r.ok.key_expr) for r in s.liveliness().get(keys.ALIVE_ALL, timeout=listen)
                        if r.ok is not None)
        stats: dict[str, dict[str, Any]] = {}
        for key, payload in fetch(s, keys.STATS_ALL, listen):
            with contextlib.suppress(ValueError):
                msg = Stats.decode(payload)
                stats[keys.stats_process(key)] = {"dropped": sum(msg.dropped.values()), **msg.figures}
        deadline = time.monotonic() + listen
        while not frames and time.monotonic() < deadline:
            time.sleep(0.02)
        sub.undeclare()
    robots: dict[str, dict[str, Any]] = {}
    frame_age = None
    if frames:
        at, payload = frames[-1]
        frame = Frame.decode(payload)
        frame_age = round(time.monotonic() - at, 3)
        for p in frame.poses:
            name = f"{keys.ROLE_AGENT}/{p.robot}"
            robots[str(p.robot)] = {
                "agent_alive": keys.alive_key(keys.ROLE_AGENT, p.robot) in tokens,
                "pose_age_s": round(frame.stamp - p.stamp, 3),
                "link": _link(name in stats, stats.get(name, {})),
            }
    return {"tokens": tokens, "frame_age_s": frame_age, "robots": robots, "stats": stats}


def _link(heard: bool, st: dict[str, Any]) -> str:
    if not heard:
        return "silent"
    bad = [f"{k} {int(st[k])}" for k in ("dropped", "stale_frames", "claims_rejected") if st.get(k)]
    return "ok" if not bad else "ok, " + ", ".join(bad)


def status(run_dir: Path, as_json: bool = False) -> int:
    state = read_state(run_dir)
    if state is None:
        print(f"swarm status: nothing up in {run_dir} (no {STATE})", file=sys.stderr)
        return 1
    try:
        bus = survey(state)
        reachable = True
    except Exception as exc:  # zenoh raises its own ZError when the router is gone
        bus, reachable = {"error": str(exc), "tokens": [], "robots": {}, "stats": {}, "frame_age_s": None}, False
    report = {"run_dir": str(run_dir), "site": state["site"], "supervisor": state["supervisor"],
              "router": {"endpoint": state["connect"], "reachable": reachable},
              "processes": state["processes"], **bus}
    if as_json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"site {state['site']}: supervisor pid {state['supervisor']}, router {state['connect']} "
          f"{'reachable' if reachable else 'NOT reachable: ' + bus.get('error', '')}")
    print(f"{'process':<12} {'pid':>8} {'restarts':>8}  alive")
    for name, p in state["processes"].items():
        role, _, ident = name.partition("/")
        alive = reachable if name == "router" else keys.alive_key(role, ident or "0") in bus["tokens"]
        wait = " (restart pending)" if p["waiting"] else ""
        print(f"{name:<12} {p['pid']:>8} {p['restarts']:>8}  {'yes' if alive else 'no'}{wait}")
    if bus["robots"]:
        print(f"last frame {bus['frame_age_s']:.2f} s ago")
        print(f"{'robot':<6} {'agent':<6} {'pose age':>9}  link")
        for rid, r in sorted(bus["robots"].items(), key=lambda kv: int(kv[0])):
            print(f"{rid:<6} {'alive' if r['agent_alive'] else 'gone':<6} {r['pose_age_s']:>8.2f}s  {r['link']}")
    elif reachable:
        print("no frame heard: is the pose source up?")
    return 0
