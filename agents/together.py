"""The agents of one process answering each frame together (`swarm agent --ids`, in-process runs).

Every hosted agent still subscribes to the frame and is called with it, and each
is still its own agent: its own frame checks and claims (`AgentNode.accept`), pose,
sensors, pBest, rand(*) stream, command, stats and token. But the first of them to
be called with a frame takes it for all: each one's checks and observation in turn,
then one step of all their controllers (agents/vecpaper.py, the paper controller's
decisions to the bit), then each one's command, kept until the runner calls that
agent with the frame. Both runners call every agent with a frame before anything
else happens, so nothing sees the difference but the CPU.

A process's agents live and die together: a test that freezes or kills one agent
of a group on the in-memory bus sees its controller go on thinking (its commands
are not sent), as it would not in a process of its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents import const
from agents.agent import Outbox
from agents.controllers import PaperController
from agents.runtime import Output
from agents.vecpaper import PaperBatch

if TYPE_CHECKING:
    from agents.node import AgentNode


def can_step_together(nodes: list[AgentNode]) -> bool:
    """Paper controllers all, with one config (what PaperBatch steps), and enough of them."""
    first = nodes[0].core.controller
    return len(nodes) >= const.STEP_TOGETHER_MIN and all(type(n.core.controller) is PaperController and
                                  n.core.controller.cfg == first.cfg for n in nodes)  # type: ignore[attr-defined]


class StepGroup:
    def __init__(self, members: list[AgentNode]) -> None:
        self.members = members
        self.batch = PaperBatch([m.core.controller for m in members])  # type: ignore[misc]
        self.payload: bytes | None = None
        self.outs: dict[int, list[Output]] = {}  # id(agent) -> its answer to the frame, not yet collected

    def frame(self, node: AgentNode, key: str, payload: bytes) -> list[Output]:
        # A new frame, or this one again for an agent that has answered it (a replay):
        # every member takes it afresh, as each would alone.
        if payload is not self.payload or id(node) not in self.outs:
            self.payload = payload
            self.outs = self._answer_all(key, payload)
        return self.outs.pop(id(node))

    def _answer_all(self, key: str, payload: bytes) -> dict[int, list[Output]]:
        outs: dict[int, list[Output]] = {}
        rows, obss, waiting = [], [], []
        for r, m in enumerate(self.members):
            frame = m.accept(key, payload)
            if frame is None:
                outs[id(m)] = []
                continue
            got = m.core.observe(frame)
            if isinstance(got, Outbox):
                outs[id(m)] = m.answer(got)
                continue
            rows.append(r)
            obss.append(got)
            waiting.append((m, frame))
        if rows:
            for (m, frame), d in zip(waiting, self.batch.step(rows, obss), strict=True):
                outs[id(m)] = m.answer(m.core.act(frame, d))
        return outs
