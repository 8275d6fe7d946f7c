"""The world process: the arena, the overhead camera and the radios in one.

It publishes exactly what the tracker (frames) and the gateway (sensor
reports) publish, and consumes the wheel commands the gateway would forward.
Lockstep: publish step k, wait for each live agent's command for k (or a
timeout, which counts as stop), advance. Real time: 40 ms ticks on the wall
clock, latest command wins, a command older than the timeout means stop.
"""

from __future__ import annotations

import logging
import os
import pickle
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from agents import keys
from agents.bus import Drops, Inbox, Stop, fetch, session_for
from agents.config import ZenohConfig
from agents.const import LOSS_CONFIRM, READY_TIMEOUT, REJOIN_WAIT, ROUTER_OUTAGE_WAIT
from agents.messages import Frame, SensorReport, Stats, WheelCommand
from swarm.progress import Progress
from world.plot import write_run
from world.scenario import Scenario
from world.sim import make_arena

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorldConfig:
    scenario: Scenario
    zenoh: ZenohConfig
    out: Path | None = None
    wait_agents: int | None = None  # agents that must be alive before the first step; default all
    ready_timeout: float = READY_TIMEOUT  # s wall
    progress: bool = True
    # Saved every CHECKPOINT_STEPS and resumed from on start, so a restarted world
    # (swarm up restarts a crashed one) carries on with the same run.
    checkpoint: Path | None = None


CHECKPOINT_STEPS = 25  # steps between checkpoints: at most 1 s simulated is redone after a crash


class WorldNode:
    def __init__(self, cfg: WorldConfig) -> None:
        self.cfg = cfg
        sc = cfg.scenario
        self.arena = make_arena(sc)
        self.drops = Drops()
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.latest: dict[int, tuple[WheelCommand, float]] = {}  # robot -> command, wall time received
        self.missed = 0  # lockstep commands that timed out, and real-time ticks run late
        self.late_ticks = 0
        self.lost: list[int] = []
        self.sent_at: dict[int, float] = {}  # real time: frame seq -> wall time it was published
        self.latency: list[float] = []  # s, frame published -> that robot's command received
        self.bar: Progress | None = None
        self.missed_ticks = 0  # real time: (tick, robot) pairs whose command came too late
        # Agents whose tokens vanished while we had no router: an outage, not deaths
        # (every token looks deleted when the router dies, PLATFORM.md).
        self.unheard: set[int] = set()
        self.suspects: dict[int, float] = {}  # robot -> wall time its token vanished while linked
        self.outages: list[dict[str, float]] = []
        self.resumed_at: list[float] = []
        self.session: zenoh.Session | None = None

    # --- inbox --------------------------------------------------------------------
    def _drain(self, inbox: Inbox, timeout: float) -> bool:
        item = inbox.get(timeout)
        if item is None:
            return False
        key, payload, kind = item
        if kind == "alive":
            try:
                _, ident = keys.alive_role_id(key)
                robot = int(ident)
            except ValueError:
                self.drops.add(key, "malformed liveliness key")
                return True
            if payload == b"1":
                self.alive.add(robot)
                self.ever_alive.add(robot)
                self.unheard.discard(robot)
                self.suspects.pop(robot, None)
            elif robot in self.alive and not self._linked():
                self.alive.discard(robot)
                self.unheard.add(robot)
            elif robot in self.alive:
                # Its robot stops now; whether the agent died or the router did is known
                # only once the link's fate has reached us too (see _confirm_losses).
                self.alive.discard(robot)
                self.suspects[robot] = time.monotonic()
            return True
        cmd = self.drops.decode(key, payload, WheelCommand.decode, self.cfg.scenario.limits)
        if cmd is not None:
            if keys.cmd_key(cmd.robot) != key:
                self.drops.add(key, f"command for robot {cmd.robot} on the wrong key")
            else:
                now = time.monotonic()
                self.latest[cmd.robot] = (cmd, now)
                sent = self.sent_at.get(cmd.seq)
                if sent is not None:
                    self.latency.append(now - sent)
        return True

    # --- the loop -----------------------------------------------------------------
    def run(self, stop: Stop) -> dict[str, Any]:
        self._resume()
        cfg, sc, arena = self.cfg, self.cfg.scenario, self.arena
        wall0 = time.monotonic()
        with session_for(cfg.zenoh) as s:
            self.session = s
            inbox = Inbox()
            inbox.subscribe(s, keys.CMD_ALL, WheelCommand.KIND)
            inbox.liveliness(s, keys.ALIVE_AGENTS, "alive")
            stats_q = s.declare_queryable(keys.stats_key(keys.ROLE_WORLD, 0),
                                          lambda q: q.reply(keys.stats_key(keys.ROLE_WORLD, 0), self._stats().encode()))
            token = s.liveliness().declare_token(keys.alive_key(keys.ROLE_WORLD, 0))
            frame_pub = s.declare_publisher(keys.FRAME, congestion_control=zenoh.CongestionControl.BLOCK)
            sensor_pubs = [s.declare_publisher(keys.sensors_key(i), congestion_control=zenoh.CongestionControl.BLOCK)
                           for i in range(sc.robots)]
            want = sc.robots if cfg.wait_agents is None else cfg.wait_agents
            deadline = time.monotonic() + cfg.ready_timeout
            while len(self.alive) < want and time.monotonic() < deadline and not stop:
                self._drain(inbox, 0.05)
            if len(self.alive) < want:
                log.warning("only %d of %d agents alive after %.0f s; starting anyway",
                            len(self.alive), want, cfg.ready_timeout)
            wall0 = time.monotonic()
            last_progress = 0.0
            tick = wall0
            while not stop and arena.t < sc.time_limit - 1e-9 and not self._done():
                self._confirm_losses()
                if not self._linked():
                    self._wait_for_router(inbox, stop)
                    tick = time.monotonic()
                k = arena.k
                for i in range(sc.robots):
                    sensor_pubs[i].put(SensorReport(i, int(arena.sensors[i]), bool(arena.sensors[i]),
                                                    self._applied(i), arena.t).encode())
                if sc.clock == "lockstep":
                    frame_pub.put(Frame(k, arena.t, arena.poses(), arena.target_messages()).encode())
                    commands = self._collect_lockstep(inbox, k, stop)
                else:
                    self.sent_at = {k: time.monotonic()}  # only this tick's answers count as on time
                    frame_pub.put(Frame(k, arena.t, arena.poses(), arena.target_messages()).encode())
                    tick += sc.step
                    while (left := tick - time.monotonic()) > 0:
                        self._drain(inbox, left)
                    if time.monotonic() - tick > sc.step:
                        self.late_ticks += 1
                    self.missed_ticks += sum(not self._answered(i, k) for i in self.alive)
                    commands = self._fresh(time.monotonic() - sc.command_timeout)
                arena.step(commands)
                if cfg.checkpoint is not None and arena.k % CHECKPOINT_STEPS == 0:
                    self._save()
                if cfg.progress and time.monotonic() - last_progress > 1.0:
                    last_progress = time.monotonic()
                    self._progress()
            self._confirm_losses(final=True)
            wall = time.monotonic() - wall0
            if cfg.progress:
                self._progress(final=True)
            agent_stats = self._gather_stats(s)
            token.undeclare()
            stats_q.undeclare()
        summary = self.summary(wall, agent_stats)
        if cfg.out is not None:
            self._write(summary)
        if cfg.checkpoint is not None and not stop:
            cfg.checkpoint.unlink(missing_ok=True)  # the run is over: the next world starts afresh
        return summary

    # --- surviving faults ---------------------------------------------------------
    def _linked(self) -> bool:
        """Whether we still reach a router (or, as a peer, anybody)."""
        if self.session is None:
            return True
        info = self.session.info
        return bool(list(info.routers_zid())) or (self.cfg.zenoh.mode == "peer" and bool(list(info.peers_zid())))

    def _confirm_losses(self, final: bool = False) -> None:
        """A token that vanished while the router link still looked up is a lost agent
        once LOSS_CONFIRM has passed with the link up; if the link went meanwhile, it was
        the router dying (every token vanishes then) and the agent may come back."""
        now = time.monotonic()
        for robot, at in list(self.suspects.items()):
            if not self._linked():
                self.unheard.add(robot)
            elif final or now - at >= LOSS_CONFIRM:
                self.lost.append(robot)
                log.warning("agent %d lost at t=%.2f s; its robot stops", robot, self.arena.t)
            else:
                continue
            del self.suspects[robot]

    def _wait_for_router(self, inbox: Inbox, stop: Stop) -> None:
        """Hold the run while the router is away, then give the agents it hid a moment
        to come back; those that do not are lost."""
        t0 = time.monotonic()
        log.warning("router lost at t=%.2f s; holding the run", self.arena.t)
        deadline = t0 + ROUTER_OUTAGE_WAIT
        while not self._linked() and time.monotonic() < deadline and not stop:
            self._drain(inbox, 0.02)
        back = time.monotonic()
        deadline = back + REJOIN_WAIT
        while self.unheard and time.monotonic() < deadline and not stop:
            self._drain(inbox, 0.02)
        for robot in sorted(self.unheard):
            self.lost.append(robot)
            log.warning("agent %d did not come back after the router did; its robot stops", robot)
        self.unheard.clear()
        self.outages.append({"at_s": round(self.arena.t, 3), "router_down_s": round(back - t0, 3),
                             "rejoined_s": round(time.monotonic() - t0, 3)})
        log.info("router back after %.2f s, agents after %.2f s", back - t0, time.monotonic() - t0)

    def _save(self) -> None:
        assert self.cfg.checkpoint is not None
        tmp = self.cfg.checkpoint.with_suffix(".tmp")
        state = {"scenario": (self.cfg.scenario.name, self.cfg.scenario.seed), "arena": self.arena,
                 "missed": self.missed, "lost": self.lost, "outages": self.outages, "resumed_at": self.resumed_at}
        tmp.write_bytes(pickle.dumps(state))
        os.replace(tmp, self.cfg.checkpoint)  # atomic: a crash mid-write leaves the previous one

    def _resume(self) -> None:
        ck = self.cfg.checkpoint
        if ck is None or not ck.exists():
            return
        # Our own file, written by this same program: pickle is safe here.
        state = pickle.loads(ck.read_bytes())
        if state.get("scenario") != (self.cfg.scenario.name, self.cfg.scenario.seed):
            log.warning("checkpoint %s is for another scenario; starting afresh", ck)
            return
        self.arena = state["arena"]
        self.missed, self.lost, self.outages = state["missed"], state["lost"], state["outages"]
        self.resumed_at = [*state["resumed_at"], round(self.arena.t, 3)]
        log.warning("resumed from %s at t=%.2f s (step %d)", ck, self.arena.t, self.arena.k)

    def _collect_lockstep(self, inbox: Inbox, k: int, stop: Stop) -> dict[int, tuple[float, float]]:
        deadline = time.monotonic() + self.cfg.scenario.lockstep_timeout
        while not stop:
            pending = [i for i in self.alive if not self._answered(i, k)]
            if not pending:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                self.missed += len(pending)
                break
            self._drain(inbox, left)
        return {i: (c.left, c.right) for i, (c, _) in self.latest.items() if c.seq == k and i in self.alive}

    def _answered(self, robot: int, k: int) -> bool:
        got = self.latest.get(robot)
        return got is not None and got[0].seq == k

    def _fresh(self, since: float) -> dict[int, tuple[float, float]]:
        return {i: (c.left, c.right) for i, (c, at) in self.latest.items() if at >= since}

    def _applied(self, robot: int) -> int:
        got = self.latest.get(robot)
        return got[0].seq if got else 0

    def _done(self) -> bool:
        """Every robot whose agent is (or was never yet) alive has reached a target."""
        arena = self.arena
        lost = set(self.lost) - self.alive
        return all(arena.reach_time[i] is not None for i in range(arena.n) if i not in lost)

    def _progress(self, final: bool = False) -> None:
        a = self.arena
        if self.bar is None:  # a bar on a terminal, whole lines in a log file
            self.bar = Progress(a.sc.time_limit, "s simulated")
        reached = sum(t is not None for t in a.reach_time)
        note = f"reached {reached}/{a.n}  alive {len(self.alive)}"
        if final:
            self.bar.close(note, round(a.t, 2))
        else:
            self.bar.update(round(a.t, 2), note)

    def _stats(self) -> Stats:
        return Stats(f"{keys.ROLE_WORLD}/0", dict(self.drops.counts),
                     {"steps": self.arena.k, "missed_commands": self.missed})

    def _gather_stats(self, s: zenoh.Session) -> dict[str, Stats]:
        out: dict[str, Stats] = {}
        for key, payload in fetch(s, keys.STATS_ALL, 1.0):
            msg = self.drops.decode(key, payload, Stats.decode, None)
            if msg is not None:
                out[keys.stats_process(key)] = msg  # the key the router let it answer on, not its say-so
        return out

    # --- the record ---------------------------------------------------------------
    def summary(self, wall: float, agent_stats: dict[str, Stats]) -> dict[str, Any]:
        dropped = {name: st.dropped for name, st in sorted(agent_stats.items())}
        dropped[f"{keys.ROLE_WORLD}/0"] = dict(self.drops.counts)
        return self.arena.record(wall, dropped) | {
            "missed_commands": self.missed,
            "late_ticks": self.late_ticks,
            "missed_ticks": self.missed_ticks,
            "latency_ms": _percentiles(self.latency),
            "lost_agents": sorted(set(self.lost)),
            "router_outages": self.outages,
            "resumed_at_s": self.resumed_at,
            "gbest": _edge_totals(agent_stats),
        }

    def _write(self, summary: dict[str, Any]) -> None:
        assert self.cfg.out is not None
        write_run(self.cfg.out, self.arena, summary)


def _edge_totals(agent_stats: dict[str, Stats]) -> dict[str, float]:
    """The agents' gBest edge counters summed, keyed as in the in-process mode's summary."""
    out: dict[str, float] = {}
    for st in agent_stats.values():
        for k, v in st.figures.items():
            if k.startswith("gbest_") and k != "gbest_at_join":
                out[k] = out.get(k, 0) + (v if k.endswith("_s") else int(v))  # counts travel as floats
    return out


def _percentiles(xs: list[float]) -> dict[str, float] | None:
    if not xs:
        return None
    a = np.array(xs) * 1000.0
    return {"p50": round(float(np.percentile(a, 50)), 3), "p99": round(float(np.percentile(a, 99)), 3),
            "max": round(float(a.max()), 3), "n": len(xs)}


def main(cfg: WorldConfig) -> int:
    summary = WorldNode(cfg).run(Stop().install())
    return 0 if summary["steps"] > 0 else 1
