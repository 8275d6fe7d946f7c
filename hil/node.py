"""The world node with hardware in the loop: world/core.py's node over firmware bodies and a radio.

The same I/O-free node and the same Zenoh runner as the simulated world; what
changes is behind the arena's body seam (hil/link.py: the radio model and the
firmware in simavr) and what the node publishes: no sensor reports (the real
gateway publishes the firmware's), and with `--camera` a rendered image on
keys.CAMERA instead of the frame (the real tracker publishes that).

Lockstep adds gates to the world core's cycle (docs/hil.md):
  tracking  (--camera) until the tracker's frame of step k is in;
  running   the world core's wait for every live agent's command k;
  forwarding until the gateway has written each of them on the serial line;
  (step: faults, on the air at t_k, every firmware over H, status frames up)
  reporting until the gateway has published every status frame written to it;
  barrier   one get round trip to the agents, so frame k + 1 cannot overtake a report;
  paced     while the gateway is gone, until H of wall time has passed since frame k.
Each gate waits at most the scenario's lockstep_timeout and counts a miss.
Real time has no gates: each tick the frames the gateway wrote go on the air.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from agents import keys
from agents.messages import Frame, SensorReport, Stats, WheelCommand
from agents.runtime import Alive, Get, Handler, Output, Put
from hil.link import RadioBodies
from world.core import STATS_GATHER, WorldNode, WorldOptions
from world.record import run_summary
from world.scenario import Scenario

if TYPE_CHECKING:
    from collections.abc import Callable

    from hil.camera import Camera

POLL = 0.001  # s wall between looks at the serial line while a step waits for the gateway
GATEWAY_STATS = keys.stats_key(keys.ROLE_GATEWAY, 0)
AGENT_STATS = keys.stats_key(keys.ROLE_AGENT, "*")
GATEWAY_ALIVE = keys.alive_key(keys.ROLE_GATEWAY, 0)
TRACKER_ALIVE = keys.alive_key(keys.ROLE_TRACKER, 0)
GATHER_MORE = 3.0  # s wall: how long the end waits for the gateway's stats to cover the run


class HilWorldNode(WorldNode):
    def __init__(self, sc: Scenario, opts: WorldOptions, link: RadioBodies, camera: Camera | None = None,
                 progress: Callable[[WorldNode, bool], None] | None = None) -> None:
        super().__init__(sc, opts, progress=progress)
        self.link, self.camera = link, camera
        self.arena.bodies = link
        self.lockstep = sc.clock == "lockstep"
        self.gateway_alive = self.tracker_alive = self.gateway_linked = False
        self.reports = [0] * self.arena.n  # SensorReports the gateway published, per robot
        self.before = [0] * self.arena.n  # reports before this step's
        self.reports_at_link = 0  # reports published before this gateway opened its port
        self.count = {"frames_missing": 0, "reports_missing": 0}
        self.poll_at = 0.0  # wall s: the next look at the serial line or the gateway's link
        self.gather_until = 0.0
        self.gateway_outages: list[list[float | None]] = []  # [down s, back s] simulated

    # --- the node interface -------------------------------------------------------
    def routes(self) -> dict[str, Handler]:
        out = super().routes() | {keys.SENSORS_ALL: self._sensor}
        return out | ({keys.FRAME: self._tracked} if self.camera is not None else {})

    def watches(self) -> list[str]:
        return [*super().watches(), GATEWAY_ALIVE, *([TRACKER_ALIVE] if self.camera is not None else [])]

    def wake_at(self) -> float:
        polling = self.phase == "forwarding" or self._polling_link() or self._relinking()
        return min(super().wake_at(), self.poll_at) if polling else super().wake_at()

    def on_alive(self, event: Alive, now: float) -> list[Output]:
        if event.key == TRACKER_ALIVE:
            self.tracker_alive = event.alive
            return self._maybe_begin(now) if self.phase == "ready" else []
        if event.key != GATEWAY_ALIVE:
            return super().on_alive(event, now)
        self.gateway_alive, self.gateway_linked = event.alive, False
        self._resync()
        if self.phase == "ready":
            return self._maybe_begin(now)
        if not event.alive:
            self.gateway_outages.append([self.arena.t, None])
        elif self.gateway_outages and self.gateway_outages[-1][1] is None:
            self.gateway_outages[-1][1] = self.arena.t
        if not event.alive and self.phase == "forwarding":
            return super()._advance(now)  # nobody will write them now
        if not event.alive and self.phase == "reporting":
            return self._reported(now)
        return []

    def tick(self, now: float) -> list[Output]:
        if (self._polling_link() or self._relinking()) and now >= self.poll_at:
            self.poll_at = now + 0.1
            return [Get(GATEWAY_STATS, 0.5), *super().tick(now)]  # has it opened the coordinator yet?
        if self.phase == "forwarding":
            if self.link.forwarded(self.arena.k, self._to_forward()):
                return super()._advance(now)
            if now >= self.deadline:
                self.count["frames_missing"] += 1
                return super()._advance(now)
            self.poll_at = now + POLL
            return []
        if now < self.deadline:
            return super().tick(now)
        if self.phase == "tracking":
            self._score(None)
            return self._tracking_done(now)
        if self.phase == "reporting":
            self.count["reports_missing"] += 1
            self._resync()  # what never came will not: wait only for later reports
            return self._reported(now)
        if self.phase == "paced":
            return self._paced_next(now)
        if self.phase == "regather":
            self.phase, self.deadline = "gathering", now + STATS_GATHER + 1.0
            return [Get(keys.STATS_ALL, STATS_GATHER)]
        return super().tick(now)

    def on_reply(self, selector: str, key: str, payload: bytes, now: float) -> None:
        if selector == GATEWAY_STATS:
            st = self.drops.decode(key, payload, Stats.decode, None)
            if st is not None and st.figures.get("link_up") == 1.0 and not self.gateway_linked:
                self.gateway_linked = self.link.gateway_up = True
                self.reports_at_link = sum(self.reports)  # a restarted gateway counts from 0
                self._resync()
        elif selector != AGENT_STATS:  # the barrier's replies are only a round trip
            super().on_reply(selector, key, payload, now)

    def on_reply_done(self, selector: str, now: float) -> list[Output]:
        if selector == GATEWAY_STATS:
            return self._maybe_begin(now) if self.phase == "ready" else []
        if selector == AGENT_STATS:
            if self.phase != "barrier":
                return []
            return self._paced_next(now)
        if self.phase == "gathering" and self.gateway_alive and now < self.gather_until:
            gw = self.agent_stats.get(f"{keys.ROLE_GATEWAY}/0")
            # The gateway refreshes its stats every STATS_PERIOD of wall time; a run can be shorter.
            if gw is None or gw.figures.get("reports", 0) < sum(self.reports) - self.reports_at_link:
                self.phase, self.deadline = "regather", now + 0.2
                return []
        return super().on_reply_done(selector, now)

    # --- the gates ------------------------------------------------------------------
    def _polling_link(self) -> bool:
        return self.phase == "ready" and self._others_ready() and not self.gateway_linked

    def _relinking(self) -> bool:
        """A gateway back during the run: until its stats say its port is open, the status
        frames we write may go to its handshake, so none is waited for, nor any command."""
        return self.phase != "ready" and self.gateway_alive and not self.gateway_linked

    def _gateway_ready(self) -> bool:
        return self.gateway_alive and self.gateway_linked

    def _resync(self) -> None:
        """Wait for no report written before now: the gateway missed it (restart, noise)."""
        self.link.gateway_up = self._gateway_ready()
        self.link.expected = list(self.reports)
        self.link.written_at = [[] for _ in self.reports]

    def _others_ready(self) -> bool:
        return self.gateway_alive and (self.camera is None or self.tracker_alive)

    def _maybe_begin(self, now: float) -> list[Output]:
        if not (self._others_ready() and self.gateway_linked):
            return []
        return super()._maybe_begin(now)

    def _begin(self, now: float) -> list[Output]:
        self.link.frame_at = now
        return super()._begin(now)

    def _to_forward(self) -> dict[int, WheelCommand]:
        k = self.arena.k
        return {i: c for i, (c, _) in self.latest.items() if c.seq == k and i in self.alive}

    def _advance(self, now: float) -> list[Output]:
        if self.lockstep and self._gateway_ready() and not self.link.forwarded(self.arena.k, self._to_forward()):
            self.phase, self.deadline, self.poll_at = "forwarding", now + self.sc.lockstep_timeout, now + POLL
            return []
        return super()._advance(now)

    def _realtime_tick(self, now: float) -> list[Output]:
        self.link.drain()
        return super()._realtime_tick(now)

    def _stepped(self, now: float) -> list[Output]:
        self.phase = "running"
        if self._gateway_ready() and any(r < e for r, e in zip(self.reports, self.link.expected, strict=True)):
            self.phase, self.deadline = "reporting", now + self.sc.lockstep_timeout
            return []
        return self._reported(now)

    def _sensor(self, key: str, payload: bytes, now: float) -> list[Output]:
        rep = self.drops.decode(key, payload, SensorReport.decode, self.sc.limits)
        if rep is None or keys.sensors_key(rep.robot) != key:
            return []
        self.reports[rep.robot] += 1
        self.link.reported(rep.robot, now)
        if self.phase == "reporting" and all(r >= e for r, e in zip(self.reports, self.link.expected, strict=True)):
            return self._reported(now)
        return []

    def _reported(self, now: float) -> list[Output]:
        new = any(r > b for r, b in zip(self.reports, self.before, strict=True))
        if new:
            # The router may hand us a report before it has queued it for its agent; the get
            # travels behind it, so by the agents' answer every report is in their inbox.
            self.phase, self.deadline = "barrier", now + self.sc.lockstep_timeout + 1.0
            return [Get(AGENT_STATS, self.sc.lockstep_timeout)]
        return self._paced_next(now)

    def _paced_next(self, now: float) -> list[Output]:
        """While the gateway is gone, lockstep steps no faster than the wall clock: its outage
        (a restart takes seconds of wall time) then lasts about as long in simulated time as it
        would with real robots, instead of racing through the time limit."""
        due = self.link.frame_at + self.sc.step
        if self.lockstep and not self._gateway_ready() and now < due:
            self.phase, self.deadline = "paced", due
            return []
        self.phase = "running"
        return self._next(now)

    def _next(self, now: float, tick: float | None = None) -> list[Output]:
        self.before = list(self.reports)
        out = super()._next(now, tick)
        self.link.frame_at = now
        if self.camera is not None and self.lockstep and self.phase == "running":
            self.phase = "tracking"  # the agents get step k's frame from the tracker
        return out

    def _step_puts(self, k: int) -> list[Output]:
        a = self.arena
        if self.camera is None:
            return [Put(keys.FRAME, Frame(k, a.t, a.poses(), a.target_messages(), self.opts.epoch).encode())]
        return [Put(keys.CAMERA, self.camera.image(k, a.t, a.poses(), a.target_messages()).encode())]

    # --- the camera -----------------------------------------------------------------
    def _tracked(self, key: str, payload: bytes, now: float) -> list[Output]:
        frame = self.drops.decode(key, payload, Frame.decode, self.sc.limits)
        if frame is None or self.camera is None:
            return []
        self.camera.score(frame.seq, frame)
        if self.phase == "tracking" and frame.seq == self.arena.k:
            return self._tracking_done(now)
        return []

    def _score(self, frame: Frame | None) -> None:
        if self.camera is not None:
            self.camera.score(self.arena.k, frame)

    def _tracking_done(self, now: float) -> list[Output]:
        self.phase, self.deadline = "running", now + self.sc.lockstep_timeout
        self.sent_at = {self.arena.k: now}  # the agents' latency starts at the tracker's frame
        self.link.frame_at = now
        return self._advance(now) if self._all_answered() else []

    # --- the record ---------------------------------------------------------------
    def _end(self, now: float) -> list[Output]:
        self.gather_until = now + GATHER_MORE
        return super()._end(now)

    def make_summary(self, wall: float) -> dict[str, Any]:
        gw = self.agent_stats.get(f"{keys.ROLE_GATEWAY}/0")
        counts = {"missed_commands": self.missed, **self.count}
        hil = self.link.figures(counts, {} if gw is None else dict(gw.figures), self.arena.t)
        hil["gateway_outages"] = [self._outage(d, b) for d, b in self.gateway_outages]
        out = run_summary(self, wall) | {"mode": "hil", "hil": hil}
        if self.camera is not None:
            self.camera.flush()
            tr = self.agent_stats.get(f"{keys.ROLE_TRACKER}/0")
            out["tracker"] = self.camera.figures({} if tr is None else dict(tr.figures))
        return out

    def _outage(self, down: float | None, back: float | None) -> dict[str, Any]:
        """When each robot's motors stopped after the gateway went, and when they ran again after
        the first frame the new gateway wrote went on the air (its token comes before its port
        is open and the XBee handshake done)."""
        logs = self.link.bodies.log
        first = next((t for t in self.link.air_times if back is not None and t >= back), None)
        stop = [next((t for t, still in lg.stills if still and down is not None and t >= down), None) for lg in logs]
        again = [next((t for t, still in lg.stills if not still and first is not None and t >= first), None)
                 for lg in logs]
        return {"down_s": down, "back_s": back, "first_frame_s": first,
                "stopped_after_s": [None if t is None or down is None else round(t - down, 4) for t in stop],
                "moving_again_after_s": [None if t is None or first is None else round(t - first, 4) for t in again]}
