"""The world as an I/O-free node: the arena, the overhead camera and the radios.

It puts exactly what the tracker (frames) and the gateway (sensor reports)
put, and takes the wheel commands the gateway would forward. Lockstep: put
step k, wait for each live agent's command for k (or `lockstep_timeout`,
which counts as stop), advance. Real time: `step` ticks, latest command wins,
a command older than `command_timeout` means stop. When the router link goes
(agents/runtime.Link) the run is held; agents it hid get a while to return.
At the end it gathers every process's stats, then announces the end on
keys.END. Clocks, files and the terminal belong to its runner (world/node.py,
world/local.py); `now` is the runner's clock in seconds.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from agents import keys
from agents.const import LOSS_CONFIRM, READY_TIMEOUT, ROUTER_OUTAGE_WAIT
from agents.messages import SEQ_MAX, STAMP_MAX, Frame, RunEnd, SensorReport, Stats, WheelCommand, wheel_top
from agents.runtime import NEVER, Alive, Commands, Drops, Get, Handler, NodeBase, Output, Put, Reports, Token
from world.record import run_summary
from world.scenario import Scenario
from world.sim import Arena, make_arena
from world.survive import Survival

log = logging.getLogger(__name__)

STATS_GATHER = 1.0  # s wall, the end-of-run get for every process's stats
PROGRESS_PERIOD = 1.0  # s wall


@dataclass(frozen=True)
class WorldOptions:
    wait_agents: int | None = None  # agents alive before the first step; default all
    ready_timeout: float = READY_TIMEOUT  # s wall
    allow_missing: bool = False  # run on when expected agents never appeared
    epoch: int = 1  # this run of the world (its start time in ns over Zenoh): frames carry it


class WorldNode(Survival, NodeBase):
    def __init__(self, sc: Scenario, opts: WorldOptions = WorldOptions(),
                 on_step: Callable[[WorldNode, dict[int, tuple[float, float]]], None] | None = None,
                 progress: Callable[[WorldNode, bool], None] | None = None, arena: Arena | None = None) -> None:
        self.sc, self.opts = sc, opts
        self.arena = arena if arena is not None else make_arena(sc)
        self.on_step, self.progress = on_step, progress  # the runner's I/O: checkpoint, terminal
        self.drops = Drops()
        self.want = sc.robots if opts.wait_agents is None else opts.wait_agents
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.latest: dict[int, tuple[WheelCommand, float]] = {}  # robot -> command, time received
        self.applied: set[int] = set()  # robots whose fresh command the last step applied
        self.waiting: set[int] = set()  # lockstep: live robots yet to answer this step
        self.missed = 0  # lockstep commands that timed out
        self.late_ticks = 0
        self.missed_ticks = 0  # real time: (tick, robot) pairs whose command came too late
        self.lost: list[int] = []
        self.sent_at: dict[int, float] = {}  # frame seq -> when it was put (real time: this tick's)
        self.latency: list[float] = []  # s, frame put -> that robot's command received
        # Agents whose tokens vanished while we had no router: an outage, not deaths
        # (every token looks deleted when the router dies, PLATFORM.md).
        self.unheard: set[int] = set()
        self.suspects: dict[int, float] = {}  # robot -> when its token vanished while linked
        self.linked = True
        self.outages: list[dict[str, float]] = []
        self.resumed_at: list[float] = []
        self.agent_stats: dict[str, Stats] = {}
        self.phase = "ready"  # ready, running, held, rejoin, gathering, done
        self.deadline = NEVER  # when the current phase's wait ends
        self.down_at = self.back_at = 0.0
        self.start_at = self.wall0 = 0.0
        self.progress_at = NEVER
        self.end_reason = ""
        self.summary: dict[str, Any] | None = None
        self.path_end_at: float | None = None  # s simulated: every moving target at its path's end
        # Each robot's command and sensors keys, spelled once (keys.py) instead of per message
        self.cmd_keys = [keys.cmd_key(i) for i in range(self.arena.n)]
        self.sensors_keys = [keys.sensors_key(i) for i in range(self.arena.n)]
        # In-process, agents hosted together take a step's reports as one item (world/local.py)
        self.reports_to: Callable[[Reports], None] | None = None

    # --- the node interface -------------------------------------------------------
    def routes(self) -> dict[str, Handler]:
        return {keys.CMD_ALL: self._cmd}

    def watches(self) -> list[str]:
        return [keys.ALIVE_AGENTS]

    def answers(self) -> dict[str, Callable[[], list[Put]]]:
        key = keys.stats_key(keys.ROLE_WORLD, 0)
        return {key: lambda: [Put(key, self.stats().encode())]}

    def start(self, now: float) -> list[Output]:
        self.start_at = now
        self.deadline = now + self.opts.ready_timeout
        return [Token(keys.alive_key(keys.ROLE_WORLD, 0), True), *self._maybe_begin(now)]

    def wake_at(self) -> float:
        first_suspect = min(self.suspects.values(), default=NEVER) + LOSS_CONFIRM
        return min(self.deadline, first_suspect, self.progress_at)

    @property
    def finished(self) -> bool:
        return self.phase == "done"

    def on_alive(self, event: Alive, now: float) -> list[Output]:
        if self.phase == "done":
            return []  # agents leaving once the run is over are not lost
        try:
            _, ident = keys.alive_role_id(event.key)
            robot = int(ident)
        except ValueError:
            self.drops.add(event.key, "malformed liveliness key")
            return []
        self._token_change(robot, event.alive, now)
        if self.phase == "ready":
            return self._maybe_begin(now)
        if self.phase == "rejoin" and not self.unheard:
            return self._rejoined(now)
        if self.phase == "running" and self.sc.clock == "lockstep" and self._all_answered():
            return self._advance(now)
        return []

    def tick(self, now: float) -> list[Output]:
        if now >= self.progress_at and self.progress is not None:
            self.progress_at = now + PROGRESS_PERIOD
            self.progress(self, False)
        if self.suspects:
            self._confirm_losses(now)
        if now < self.deadline:
            return []
        if self.phase == "ready":
            return self._begin(now)
        if self.phase == "running" and self.sc.clock == "lockstep":
            self.missed += len(self.waiting)
            return self._advance(now)
        if self.phase == "running":
            return self._realtime_tick(now)
        if self.phase == "held":
            return self._router_back(now)  # it never came back: count who is missing and go on
        if self.phase == "rejoin":
            return self._rejoined(now)
        if self.phase == "gathering":
            return self.on_reply_done(keys.STATS_ALL, now)
        return []

    def on_reply(self, selector: str, key: str, payload: bytes, now: float) -> None:
        msg = self.drops.decode(key, payload, Stats.decode, None)
        if msg is not None:
            # Named by the key the router let it answer on, not by what the payload says.
            self.agent_stats[keys.stats_process(key)] = msg

    def on_reply_done(self, selector: str, now: float) -> list[Output]:
        if self.phase != "gathering":
            return []
        self.phase, self.deadline = "done", NEVER
        self.summary = self.make_summary(now - self.wall0)
        return [Put(keys.END, RunEnd(self.end_reason, self.arena.t).encode()),
                Token(keys.alive_key(keys.ROLE_WORLD, 0), False)]

    def stop(self, now: float) -> list[Output]:
        if self.summary is None:  # stopped by a signal: a summary without the others' stats
            self._confirm_losses(now, final=True)
            self.end_reason = self.end_reason or "stopped"
            self.summary = self.make_summary(now - self.wall0)
        return [Token(keys.alive_key(keys.ROLE_WORLD, 0), False)]

    # --- starting -----------------------------------------------------------------
    def _maybe_begin(self, now: float) -> list[Output]:
        return self._begin(now) if len(self.alive) >= self.want else []

    def _begin(self, now: float) -> list[Output]:
        missing = self.want - len(self.alive)
        if missing > 0:
            log.warning("only %d of %d agents alive after %.0f s%s", len(self.alive), self.want,
                        self.opts.ready_timeout, "; starting anyway" if self.opts.allow_missing else "")
            if not self.opts.allow_missing:
                self.end_reason = "expected agents never appeared"
                return self._end(now)
        self.phase = "running"
        self.wall0 = now
        if self.progress is not None:
            self.progress_at = now + PROGRESS_PERIOD
        return self._next(now)

    # --- stepping -----------------------------------------------------------------
    def _cmd(self, key: str, payload: bytes, now: float) -> list[Output]:
        cmd = self.drops.decode(key, payload, WheelCommand.decode, self.sc.limits)
        if cmd is None:
            return []
        if (self.cmd_keys[cmd.robot] if cmd.robot < len(self.cmd_keys) else keys.cmd_key(cmd.robot)) != key:
            self.drops.add(key, f"command for robot {cmd.robot} on the wrong key")
            return []
        self.latest[cmd.robot] = (cmd, now)
        if cmd.seq == self.arena.k:
            self.waiting.discard(cmd.robot)
        sent = self.sent_at.get(cmd.seq)
        if sent is not None:
            self.latency.append(now - sent)
        if self.phase == "running" and self.sc.clock == "lockstep" and self._all_answered():
            return self._advance(now)
        return []

    def takes_whole(self, c: Commands) -> bool:
        """Whether taking a group's commands at once (`take_commands`) is what `_cmd` one by
        one would do: none dropped, each robot once, and no lockstep step falling due
        before the last of them."""
        n, k, top = min(len(self.cmd_keys), self.sc.limits.robots), self.arena.k, wheel_top(self.sc.limits)
        if not (0 <= c.seq <= SEQ_MAX and all(0 <= r < n for r in c.robots) and len(set(c.robots)) == len(c.robots)
                and all(abs(x) <= top for x in c.left) and all(abs(x) <= top for x in c.right)
                and all(self.cmd_keys[r] == key for r, key in zip(c.robots, c.keys, strict=True))):
            return False  # as WheelCommand.decode bounds them (agents/messages/robot.py)
        if self.phase != "running" or self.sc.clock != "lockstep":
            return True
        left = self.waiting.difference(c.robots) if c.seq == k else self.waiting
        return bool(left) or (c.seq == k and c.robots[-1] in self.waiting)

    def take_commands(self, c: Commands, now: float) -> list[Output]:
        """`_cmd` for each of a group's commands, when `takes_whole` holds."""
        latest, seq = self.latest, c.seq
        for robot, left, right in zip(c.robots, c.left, c.right, strict=True):
            latest[robot] = (WheelCommand(robot, seq, left, right), now)
        if seq == self.arena.k:
            self.waiting.difference_update(c.robots)
        sent = self.sent_at.get(seq)
        if sent is not None:
            self.latency += [now - sent] * len(c.robots)
        if self.phase == "running" and self.sc.clock == "lockstep" and self._all_answered():
            return self._advance(now)
        return []

    def _answered(self, robot: int, k: int) -> bool:
        got = self.latest.get(robot)
        return got is not None and got[0].seq == k

    def _all_answered(self) -> bool:
        return not self.waiting

    def _advance(self, now: float) -> list[Output]:
        """Lockstep: apply the commands for this step, then on to the next."""
        k = self.arena.k
        cmds = {i: (c.left, c.right) for i, (c, _) in self.latest.items() if c.seq == k and i in self.alive}
        self._step(cmds)
        return self._stepped(now)

    def _stepped(self, now: float) -> list[Output]:
        """Lockstep, after a step: a world whose bodies answer over a radio waits for them here."""
        return self._next(now)

    def _realtime_tick(self, now: float) -> list[Output]:
        tick = self.deadline
        if now - tick > self.sc.step:
            self.late_ticks += 1
        k = self.arena.k
        self.missed_ticks += sum(not self._answered(i, k) for i in self.alive)
        since = now - self.sc.command_timeout
        self._step({i: (c.left, c.right) for i, (c, at) in self.latest.items() if at >= since})
        return self._next(now, tick)  # the next tick is one step after this one

    def _step(self, cmds: dict[int, tuple[float, float]]) -> None:
        self.applied = set(cmds)
        self.arena.step(cmds)
        moving = [m for m in self.arena.targets if m.moves]
        if self.path_end_at is None and moving and all(m.started is not None and not m.moving for m in moving):
            self.path_end_at = self.arena.t
        if self.on_step is not None:
            self.on_step(self, cmds)

    def _next(self, now: float, tick: float | None = None) -> list[Output]:
        """Put the next step (sensors, then the frame), or end the run."""
        self._confirm_losses(now)
        if self._over():
            self.end_reason = ("time limit" if self.arena.t >= self.sc.time_limit - 1e-9
                               else "target path end" if self.sc.until == "target-path-end" else "all reached")
            return self._end(now)
        if not self.linked:
            self.phase, self.down_at, self.deadline = "held", now, now + ROUTER_OUTAGE_WAIT
            log.warning("router lost at t=%.2f s; holding the run", self.arena.t)
            return []
        k = self.arena.k
        puts = self._step_puts(k)
        self.sent_at = {k: now}  # only this step's answers count towards latency
        self.waiting = {i for i in self.alive if not self._answered(i, k)}
        if self.sc.clock == "lockstep":
            self.deadline = now + self.sc.lockstep_timeout
        else:
            self.deadline = (now if tick is None else tick) + self.sc.step
        return puts

    def _step_puts(self, k: int) -> list[Output]:
        """What step k puts: the radios' sensor reports, then the camera's frame. The reflex
        runs only on a fresh command (agents/messages.py), as in the body."""
        a, latest, applied = self.arena, self.latest, self.applied
        frame = Put(keys.FRAME, Frame(k, a.t, a.poses(), a.target_messages(), self.opts.epoch).encode())
        if self.reports_to is not None and 0.0 <= a.t <= STAMP_MAX and a.n <= self.sc.limits.robots:
            bits = a.sensors.tolist()
            seqs = [got[0].seq if (got := latest.get(i)) else 0 for i in range(len(bits))]
            reflex = [b != 0 and i in applied for i, b in enumerate(bits)]
            return [Reports(self.sensors_keys, bits, reflex, seqs, a.t, self.reports_to), frame]
        puts: list[Output] = []
        for i, (key, bits) in enumerate(zip(self.sensors_keys, a.sensors.tolist(), strict=True)):
            got = latest.get(i)
            r = SensorReport(i, bits, bits != 0 and i in applied, got[0].seq if got else 0, a.t)
            puts.append(Put(key, r.encode(), r))
        return [*puts, frame]

    def _over(self) -> bool:
        if self.arena.t >= self.sc.time_limit - 1e-9:
            return True
        if self.sc.until == "target-path-end":
            return self.path_end_at is not None and self.arena.t >= self.path_end_at + self.sc.hold - 1e-9
        return self._done()

    def _done(self) -> bool:
        """Every robot whose agent is (or was never yet) alive has reached a target."""
        arena = self.arena
        lost = set(self.lost) - self.alive
        return all(arena.reach_time[i] is not None for i in range(arena.n) if i not in lost)

    def _end(self, now: float) -> list[Output]:
        self._confirm_losses(now, final=True)
        self.phase, self.deadline = "gathering", now + STATS_GATHER + 1.0
        if self.progress is not None:
            self.progress(self, True)
        return [Get(keys.STATS_ALL, STATS_GATHER)]

    # --- the record ---------------------------------------------------------------
    def stats(self) -> Stats:
        return Stats(f"{keys.ROLE_WORLD}/0", dict(self.drops.counts),
                     {"steps": float(self.arena.k), "missed_commands": float(self.missed)})

    def make_summary(self, wall: float) -> dict[str, Any]:
        return run_summary(self, wall)
