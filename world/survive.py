"""How the world node rides out lost agents and router outages (a part of world/core.py).

A token that vanishes while the router link is up is a suspect; once LOSS_CONFIRM
has passed with the link still up, its agent is lost and its robot stops. When the
router dies every token vanishes (PLATFORM.md): those agents are unheard, the run is
held, and once the router is back they get REJOIN_WAIT to return.
"""

from __future__ import annotations

import logging

from agents.const import LOSS_CONFIRM, REJOIN_WAIT
from agents.runtime import Link, Output
from world.scenario import Scenario
from world.sim import Arena

log = logging.getLogger(__name__)


class Survival:
    """Mixed into WorldNode: the membership and outage half of its state machine."""

    arena: Arena
    sc: Scenario
    alive: set[int]
    ever_alive: set[int]
    waiting: set[int]
    lost: list[int]
    unheard: set[int]  # agents whose tokens vanished while we had no router
    suspects: dict[int, float]  # robot -> when its token vanished while linked
    linked: bool
    outages: list[dict[str, float]]
    phase: str
    deadline: float
    down_at: float
    back_at: float

    def _next(self, now: float, tick: float | None = None) -> list[Output]:
        raise NotImplementedError

    def _advance(self, now: float) -> list[Output]:
        raise NotImplementedError

    def _token_change(self, robot: int, alive: bool, now: float) -> None:
        if alive:
            self.alive.add(robot)
            self.ever_alive.add(robot)
            self.unheard.discard(robot)
            self.suspects.pop(robot, None)
        elif robot in self.alive and not self.linked:
            self.alive.discard(robot)
            self.waiting.discard(robot)  # a lost agent is not waited for
            self.unheard.add(robot)
        elif robot in self.alive:
            # Its robot stops now; whether the agent died or the router did is known
            # only once the link's fate has reached us too (see _confirm_losses).
            self.alive.discard(robot)
            self.waiting.discard(robot)
            self.suspects[robot] = now

    def on_link(self, event: Link, now: float) -> list[Output]:
        self.linked = event.up
        if event.up:
            return self._router_back(now) if self.phase == "held" else []
        # Zenoh hands over the dead router's token deletes before its session lets go of
        # the router (measured: ~0.5 ms earlier, more under load), so the agents may
        # already be suspects, and a lockstep step may wait for nobody: hold now, or the
        # router could be back before that step's timeout and the outage pass unrecorded.
        self.unheard.update(self.suspects)
        self.suspects.clear()
        if self.phase == "running" and self.sc.clock == "lockstep" and not self.waiting:
            return self._advance(now)
        return []

    def _confirm_losses(self, now: float, final: bool = False) -> None:
        """A token that vanished while the link still looked up is a lost agent once
        LOSS_CONFIRM has passed with the link up; if the link went meanwhile, it was
        the router dying (every token vanishes then) and the agent may come back."""
        for robot, at in list(self.suspects.items()):
            if not self.linked:
                self.unheard.add(robot)
            elif final or now - at >= LOSS_CONFIRM:
                self.lost.append(robot)
                log.warning("agent %d lost at t=%.2f s; its robot stops", robot, self.arena.t)
            else:
                continue
            del self.suspects[robot]

    def _router_back(self, now: float) -> list[Output]:
        self.phase, self.back_at, self.deadline = "rejoin", now, now + REJOIN_WAIT
        return self._rejoined(now) if not self.unheard else []

    def _rejoined(self, now: float) -> list[Output]:
        for robot in sorted(self.unheard):
            self.lost.append(robot)
            log.warning("agent %d did not come back after the router did; its robot stops", robot)
        self.unheard.clear()
        self.outages.append({"at_s": round(self.arena.t, 3), "router_down_s": round(self.back_at - self.down_at, 3),
                             "rejoined_s": round(now - self.down_at, 3)})
        log.info("router back after %.2f s, agents after %.2f s", self.back_at - self.down_at, now - self.down_at)
        self.phase = "running"
        return self._next(now)
