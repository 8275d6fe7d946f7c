"""The agents of one process answering each frame together (`swarm agent --ids`, in-process runs).

Every hosted agent still subscribes to the frame and is called with it, and each
is still its own agent: its own frame checks and claims (`AgentNode.accept`), pose,
sensors, pBest, rand(*) stream, command, stats and token. But the first of them to
be called with a frame takes it for all: each one's checks and observation in turn,
then one step of all their controllers (agents/vecpaper.py, the paper controller's
decisions to the bit), then each one's command, kept until the runner calls that
agent with the frame. Both runners call every agent with a frame before anything
else happens, so nothing sees the difference but the CPU.

The group takes a frame once where each agent alone would do the same work: the
frame decoded and checked against the newest one taken once (all its agents took
the same frames), the claims of the process's one inbox (agents/sharing.py
`ClaimBatch`) handed to each agent only when there are any, the target centres
read once; each agent's own pose, neighbours, ranges and observation then in one
loop. Whatever is not that common case (a bad or replayed frame, a restarted pose
source, claims held back by a link with faults, an agent with adopted or early
claims) takes the agent-by-agent path, `AgentNode.accept` and `AgentCore.observe`.

A process's agents live and die together: a test that freezes or kills one agent
of a group on the in-memory bus sees its controller go on thinking (its commands
are not sent), as it would not in a process of its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents import const, keys, laws
from agents.agent import Outbox
from agents.controllers import Decision, Observation, PaperController, Plan, Range
from agents.inbox import Ready
from agents.messages import Frame, GBest, Pose, SensorReport, WheelCommand
from agents.node import decode_shared
from agents.runtime import Commands, Drops, Output, Put, Reports, Taker
from agents.vecpaper import PaperBatch, Wheels

if TYPE_CHECKING:
    from agents.node import AgentNode


def can_step_together(nodes: list[AgentNode]) -> bool:
    """Paper controllers all, with one config (what PaperBatch steps), and enough of them."""
    first = nodes[0].core.controller
    return len(nodes) >= const.STEP_TOGETHER_MIN and all(type(n.core.controller) is PaperController and
                                  n.core.controller.cfg == first.cfg for n in nodes)  # type: ignore[attr-defined]


PLACE = Plan((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.0, 0, None, [], 0.0, 0.0)  # a place held in a list


class StepGroup:
    def __init__(self, members: list[AgentNode]) -> None:
        self.members = members
        self.batch = PaperBatch([m.core.controller for m in members])  # type: ignore[misc]
        self.payload: bytes | None = None
        self.outs: dict[int, list[Output]] = {}  # id(agent) -> its answer to the frame, not yet collected
        cfg = members[0].cfg
        # One frame check, one claim inbox and one frame view serve them all
        self.sight = members[0].core.sight
        self.alike = all(m.cfg.limits == cfg.limits and m.core.sight is self.sight for m in members)
        self.arena = (cfg.limits.width, cfg.limits.height)
        self.v_max = members[0].core.cfg.controller.v_max
        self.cmd_keys = [keys.cmd_key(m.robot) for m in members]
        self.robots = [m.robot for m in members]
        # In-process, a world that takes the members' commands as one item (world/local.py)
        self.commands_to: Taker | None = None
        self.centres: dict[int, tuple[float, float]] = {}
        self.now = (-1, -1, 0.0)  # the (epoch, seq, stamp) of the frame the members take
        # The last Ready.picks made, with the batch and centres it was made for (held, so
        # `is` on them is sound): the members mostly share both
        self._picked: tuple[Ready, dict[int, tuple[float, float]], list[tuple[int, GBest, GBest | None]]] \
            | None = None

    def sensed(self, reports: Reports) -> None:
        """A step's sensor reports, report i to the member of robot i (world/local.py wires
        a world whose robots are the members, in order): what each member's `_sensors`
        takes from its report. A report of no bits is kept as none: every reader of
        `AgentCore.sensors` takes the two alike (no bits, no reflex)."""
        stamp = reports.stamp
        for m, bits, reflex, seq in zip(self.members, reports.bits, reports.reflex, reports.seq, strict=True):
            m.core.sensors = SensorReport(m.robot, bits, reflex, seq, stamp) if bits else None

    def frame(self, node: AgentNode, key: str, payload: bytes) -> list[Output]:
        # A new frame, or this one again for an agent that has answered it (a replay):
        # every member takes it afresh, as each would alone.
        if payload is not self.payload or id(node) not in self.outs:
            self.payload = payload
            self.outs = self._answer_all(key, payload, node)
        return self.outs.pop(id(node))

    def _answer_all(self, key: str, payload: bytes, first: AgentNode) -> dict[int, list[Output]]:
        """Every member's answer to the frame, by id; with `commands_to`, those of the members
        that answer it as arrays all go in one `Commands` item, the answer of `first` (the
        member the runner called)."""
        outs: dict[int, list[Output]] = {}
        rows: list[int] = []
        obss: list[Observation | Plan] = []
        waiting: list[tuple[AgentNode, Frame]] = []
        plain: list[tuple[int, AgentNode, Pose]] = []  # (place in rows, agent, its pose): planned as arrays
        taken = self._check_all(key, payload)
        sums: list[float] = []  # each member's delay sum after this frame's claims, folded at once
        if taken is not None and taken[1].claims:
            sums = taken[1].delay_sums([m.edge.counts.delay_sum for m in self.members],
                                       [m.robot for m in self.members])
        for r, m in enumerate(self.members):
            if taken is None:
                mine = m.accept(key, payload)  # the agent's own frame check
                if mine is None:
                    outs[id(m)] = []
                    continue
                frame = mine
                got: Observation | Outbox | Pose = m.core.observe(frame)
            else:
                frame, ready = taken
                self._accept(m, frame, ready, sums[r] if sums else 0.0)
                got = self._observe(m, frame) or m.core.observe(frame)
            if isinstance(got, Outbox):
                outs[id(m)] = m.answer(got)
                continue
            if isinstance(got, Pose):
                plain.append((len(rows), m, got))
            rows.append(r)
            obss.append(PLACE if isinstance(got, Pose) else got)  # a pose's plan is filled in below
            waiting.append((m, frame))
        if plain:
            self._plan_plain(plain, rows, obss, waiting[0][1])
        if rows and taken is not None and self.commands_to is not None and len(rows) == len(self.members):
            outs[id(first)] = [self._send_all(waiting[0][1], self.batch.wheels(rows, obss))]
            return outs | {id(m): [] for m in self.members if m is not first}
        if rows:
            for r, (m, frame), d in zip(rows, waiting, self.batch.step(rows, obss), strict=True):
                outs[id(m)] = self._send(r, m, frame, d)
        return outs

    def _send_all(self, frame: Frame, ds: list[Wheels]) -> Commands:
        """`_send` for every member at once, from each one's decision as (left, right, claim):
        their claims and commands as one item."""
        assert self.commands_to is not None
        v_max, seq, clamp = self.v_max, frame.seq, laws.clamp_wheels
        claims: dict[int, Put] = {}
        left: list[float] = []
        right: list[float] = []
        for r, (m, (dl, dr, claim)) in enumerate(zip(self.members, ds, strict=True)):
            if claim is not None:
                claims[r] = self._claim(m, claim, seq)
            lw, rw = clamp(dl, dr, v_max)
            left.append(lw)
            right.append(rw)
            m.core.steps += 1
        return Commands(self.members, self.cmd_keys, self.robots, seq, left, right, claims, self.commands_to)

    @staticmethod
    def _claim(m: AgentNode, claim: GBest, seq: int) -> Put:
        """As AgentCore.act: the claim keyed on its step (the step rule), held as gBest."""
        claim = GBest(claim.target, claim.robot, claim.fitness, claim.x, claim.y, claim.stamp, seq)
        m.core.gbest[claim.target] = claim
        m.core.provisional.discard(claim.target)
        return Put(keys.gbest_key(claim.target), claim.encode())

    def _send(self, r: int, m: AgentNode, frame: Frame, d: Decision) -> list[Output]:
        """`m.answer(m.core.act(frame, d))`: the claim (before the command) and the command,
        without the Outbox between them and with each robot's command key spelled once."""
        core = m.core
        puts: list[Output] = [] if d.claim is None else [self._claim(m, d.claim, frame.seq)]
        left, right = laws.clamp_wheels(d.left, d.right, self.v_max)
        core.steps += 1
        cmd = WheelCommand(m.robot, frame.seq, left, right)
        puts.append(Put(self.cmd_keys[r], cmd.encode(), cmd))
        return puts

    def _plan_plain(self, plain: list[tuple[int, AgentNode, Pose]], rows: list[int],
                    obss: list[Observation | Plan], frame: Frame) -> None:
        """The plans of the agents whose plan reads only poses, targets and gBest, together
        (PaperBatch.plan_many); those inside their target area settle from an observation."""
        view = self.sight.view
        assert view is not None  # the members saw the frame
        robots = [view.others_xy(m.robot, m.core.sees) for _, m, _ in plain]
        got = self.batch.plan_many([rows[k] for k, _, _ in plain], [me for _, _, me in plain], robots,
                                   frame.targets, [m.core.gbest for _, m, _ in plain], frame.stamp)
        for (k, m, me), pl in zip(plain, got, strict=True):
            obss[k] = pl if pl is not None else self._observation(m, me, frame)

    def _check_all(self, key: str, payload: bytes) -> tuple[Frame, Ready] | None:
        """`AgentNode.accept`'s checks for every member at once, when they come out the
        same for each: the frame and its claims from the process's inbox then, else None."""
        first = self.members[0]
        if not self.alike:
            return None
        frame = decode_shared(_UNCOUNTED, key, payload, Frame, first.cfg.limits)  # a bad one: counted per agent
        last = first.last
        if frame is None or not frame.advances(*last) or (frame.epoch != last[0] and last[0] >= 0):
            return None
        batch = first.edge.batch
        if batch is None or any(m.last != last or m.edge.held or m.edge.batch is not batch for m in self.members):
            return None
        ready = batch.take(frame)  # once per frame: each agent's deliver_batch takes the same
        if ready.late:
            return None
        self.now = (frame.epoch, frame.seq, frame.stamp)
        self.centres = {t.target: (t.x, t.y) for t in frame.targets}  # read only, by every member
        return frame, ready

    def _accept(self, m: AgentNode, frame: Frame, ready: Ready, delay_sum: float) -> None:
        """What `AgentNode.accept` does after its checks, in the same order among the members
        (one's claims are taken after the one before it observed: the history they check
        against is shared); `Edge.deliver_batch`'s counting with its delay sum given."""
        m.last = self.now
        if not ready.claims:  # nothing to count or take
            m.edge.seq = frame.seq
            return
        m.edge.count_batch(ready, frame, delay_sum)  # _check_all saw the batch whole and on time
        centres = m.core.centres  # the last frame's, as AgentNode.accept has them: mostly one dict for all
        picked = self._picked
        if picked is None or picked[0] is not ready or picked[1] is not centres:
            picked = self._picked = (ready, centres, ready.picks(centres))
        if not m.core.on_batch(ready, picked[2]):
            for claim in ready.others(m.robot):
                m._take(claim)

    def _observe(self, m: AgentNode, frame: Frame) -> Observation | Outbox | Pose | None:
        """`AgentCore.observe` for the usual agent (no adopted or early claims to settle),
        and for one whose plan reads nothing but poses, targets and gBest (no sensor
        fired, no obstacle remembered) only its pose (`_plan_plain`); None for the
        others (AgentCore.observe settles those first)."""
        core = m.core
        if core.provisional or core.pending:
            return None
        core.centres = self.centres
        view = core.sight.see(frame)
        core.newest = frame.stamp
        me = view.pose(m.robot)
        if me is None or frame.stamp - me.stamp > const.POSE_STALE_AFTER:
            core.stale_frames += 1
            return Outbox(WheelCommand(m.robot, frame.seq, 0.0, 0.0), None)
        if not (core.sensors and core.sensors.bits) and not core.controller.memory.points:  # type: ignore[attr-defined]
            core.heard = []  # what the observation would have taken
            return me
        return self._observation(m, me, frame)

    def _observation(self, m: AgentNode, me: Pose, frame: Frame) -> Observation:
        core, sensors = m.core, m.core.sensors
        ranges = tuple(Range(t.target, laws.distance((me.x, me.y), (t.x, t.y)), t.radius) for t in frame.targets)
        obs = Observation(m.robot, frame.stamp, me, self.sight.see(frame).others(m.robot, core.sees), frame.targets,
                          sensors.bits if sensors else 0, core.gbest, ranges, tuple(core.heard),
                          bool(sensors and sensors.reflex), self.arena)
        core.heard = []
        return obs


class _Uncounted(Drops):
    """Where the group's own look at a frame counts nothing: the agents count a bad one."""

    def add(self, key: str, reason: str) -> None:
        return None


_UNCOUNTED = _Uncounted()
