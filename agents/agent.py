"""One robot's mind without the network: read -> law -> safety -> command.

`AgentCore` turns decoded messages into decisions. The Zenoh node
(`agents.node`) and the in-process runner feed it the same way, which is why
an agent cannot tell simulation from hardware or one transport from another.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, replace

from agents import const, laws
from agents.claims import ClaimRules, check_claim, consensus
from agents.config import AgentConfig
from agents.controllers import Controller, Decision, Observation, Range, make_controller
from agents.inbox import Ready
from agents.messages import Frame, GBest, SensorReport, WheelCommand
from agents.sight import SharedSight

PENDING_MAX = 64  # claims held for a frame not yet seen


@dataclass
class Outbox:
    command: WheelCommand
    claim: GBest | None


def shared_sight(cfg: AgentConfig) -> SharedSight:
    """A frame view and pose history for agents of one process configured like `cfg`."""
    return SharedSight(cfg.limits.robots, ClaimRules(frame_step=cfg.controller.sample_time))


class AgentCore:
    def __init__(self, cfg: AgentConfig, controller: Controller | None = None,
                 sight: SharedSight | None = None) -> None:
        """`sight` is shared by the agents of one process (`shared_sight`); alone, an agent has its own."""
        self.cfg = cfg
        self.robot = cfg.robot
        self.controller = controller or make_controller(cfg.controller, cfg.seed, cfg.robot)
        self.gbest: dict[int, GBest] = {}
        self.sensors: SensorReport | None = None
        self.steps = 0
        self.stale_frames = 0
        self.centres: dict[int, laws.Vec] = {}
        self.heard: list[GBest] = []  # claims taken since the last frame, for the controller
        self.hears_all = self.controller.HEARS_ALL_CLAIMS
        self.rules = ClaimRules(frame_step=cfg.controller.sample_time)
        self.sight = sight or shared_sight(cfg)
        self.history = self.sight.history
        # Whose verdicts on a frame's claims are the same as ours: this history, these rules.
        self._verdicts = (id(self.history), astuple(self.rules))
        # cm: robots further away cannot change its decision; a controller that does not say sees all
        self.sees = getattr(self.controller, "SIGHT", math.inf)
        self.newest = -math.inf  # stamp of the newest frame this agent handled
        self.pending: list[GBest] = []  # claims stamped after the newest frame we have
        self.claims_rejected = 0
        self.last_rejection = ""
        # Targets whose gBest came unchecked from joining: the first checked claim
        # replaces it, better or not, and frames that contradict it drop it.
        self.provisional: set[int] = set()

    def on_gbest(self, msg: GBest) -> None:
        """A claim from the bus: taken only if it beats what we know and the frames
        bear it out (agents.claims); one from a frame we have not seen yet waits for it."""
        better = msg.target in self.provisional or self._better(msg, self.gbest.get(msg.target))
        if not better and not self.hears_all:
            return  # nothing to gain from checking it: a flood costs only the comparison
        if msg.stamp > self.newest:
            if better:  # bounded, so a flood of claims from the future cannot grow it
                self.pending = [*self.pending[-(PENDING_MAX - 1):], msg]
            return
        reason = check_claim(msg, self.history, self.rules)
        if reason is not None:
            self.claims_rejected += 1
            self.last_rejection = reason
            return
        # Every checked claim is a range at a known spot, worth hearing even when it
        # does not beat our gBest, for a controller that places targets with them.
        if self.hears_all:
            self.heard.append(msg)
        if better:
            self.gbest[msg.target] = msg
            self.provisional.discard(msg.target)

    def on_batch(self, ready: Ready, picks: list[tuple[int, GBest, GBest | None]] | None = None) -> bool:
        """A frame's claims from the others all at once (agents.sharing.Ready), taking
        the best as `on_gbest` one by one would end on; False, and nothing taken, when
        that shortcut might differ (a provisional or future claim, one the frames refuse).
        `picks`: `ready.picks(self.centres)`, when the caller has it for many agents."""
        if self.hears_all or self.provisional or ready.latest > self.newest:
            return False
        history, rules = self.history, self.rules
        if not ready.valid(self._verdicts, lambda c: check_claim(c, history, rules) is None):
            return False
        gbest, robot = self.gbest, self.robot
        for target, top, other in ready.picks(self.centres) if picks is None else picks:
            best = top if top.robot != robot else other
            if best is not None and self._better(best, gbest.get(target)):
                gbest[target] = best
        return True

    def adopt(self, claims: list[GBest]) -> None:
        """gBest fetched on joining: too old to check against frames we never saw,
        so the claim most answerers agree on is taken, one vote per robot, and held
        as provisional until frames can speak to it (`_recheck`)."""
        for msg in consensus(claims).values():
            if self._better(msg, self.gbest.get(msg.target)):
                self.gbest[msg.target] = msg
                self.provisional.add(msg.target)

    def _recheck(self, frame: Frame) -> None:
        """An adopted claim whose fitness is not its distance to the target's centre
        (as this frame shows it, for a target that has not moved) is dropped."""
        for t in list(self.provisional):
            g, centre = self.gbest.get(t), self.centres.get(t)
            if g is None or centre is None:
                continue
            if abs(laws.distance((g.x, g.y), centre) - g.fitness) > self.rules.fitness_tol:
                self.claims_rejected += 1
                self.last_rejection = f"adopted gBest for target {t} disagrees with the frame"
                del self.gbest[t]
                self.provisional.discard(t)

    def _better(self, a: GBest, b: GBest | None) -> bool:
        """A claim's position judged against where its target is now (it may have
        moved since the claim); ties go to the lower robot id so all agents agree."""
        if b is None:
            return True
        centre = self.centres.get(a.target)
        if centre is None:
            return a.beats(b)
        return (laws.distance((a.x, a.y), centre), a.robot) < (laws.distance((b.x, b.y), centre), b.robot)

    def on_sensors(self, msg: SensorReport) -> None:
        if msg.robot == self.robot:
            self.sensors = msg

    def on_frame(self, frame: Frame) -> Outbox:
        """A command for every frame: the world in lockstep waits for it."""
        got = self.observe(frame)
        return got if isinstance(got, Outbox) else self.act(frame, self.controller.step(got))

    def observe(self, frame: Frame) -> Observation | Outbox:
        """What the controller is to decide on for this frame; the command already
        when there is nothing to decide (our own pose unknown)."""
        self.centres = {t.target: (t.x, t.y) for t in frame.targets}
        view = self.sight.see(frame)
        self.newest = frame.stamp
        if self.provisional:
            self._recheck(frame)
        if self.pending:
            due = [c for c in self.pending if c.stamp <= frame.stamp]
            self.pending = [c for c in self.pending if c.stamp > frame.stamp]
            for c in due:
                self.on_gbest(c)
        me = view.pose(self.robot)
        if me is None or frame.stamp - me.stamp > const.POSE_STALE_AFTER:
            # Not seen (or seen too long ago): we do not know where we are, so stand still.
            self.stale_frames += 1
            return Outbox(WheelCommand(self.robot, frame.seq, 0.0, 0.0), None)
        others = view.others(self.robot, self.sees)
        ranges = tuple(Range(t.target, laws.distance((me.x, me.y), (t.x, t.y)), t.radius) for t in frame.targets)
        obs = Observation(self.robot, frame.stamp, me, others, frame.targets,
                          self.sensors.bits if self.sensors else 0, self.gbest, ranges, tuple(self.heard),
                          bool(self.sensors and self.sensors.reflex),
                          (self.cfg.limits.width, self.cfg.limits.height))
        self.heard = []
        return obs

    def act(self, frame: Frame, d: Decision) -> Outbox:
        """The controller's decision for this frame as a command (and claim)."""
        claim = d.claim
        if claim is not None:
            claim = replace(claim, step=frame.seq)  # the step rule (agents/sharing.py) keys on it
            self.gbest[claim.target] = claim
            self.provisional.discard(claim.target)
        left, right = laws.clamp_wheels(d.left, d.right, self.cfg.controller.v_max)
        self.steps += 1
        return Outbox(WheelCommand(self.robot, frame.seq, left, right), claim)
