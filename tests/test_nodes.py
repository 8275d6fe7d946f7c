"""Agent and world nodes on the in-memory bus: exact outputs and the fault cases,
in milliseconds, with no process and no network (agents/runtime.py)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from swarmkit import SCENARIOS

from agents import keys
from agents.config import AgentConfig, SharingConfig
from agents.inbox import AHEAD_MAX, HELD_MAX
from agents.membus import MemoryBus
from agents.messages import Frame, GBest, Limits, Pose, RunEnd, SensorReport, Target, WheelCommand
from agents.node import AGENT_FIGURES, AgentNode
from agents.runtime import Alive, Get, Link, Node, Put, Token
from agents.sharing import Edge
from world.core import WorldNode, WorldOptions
from world.local import run_local, swarm_bus, swarm_nodes
from world.scenario import load_scenario

LIM = Limits(200.0, 150.0, 6, 1)
PAPER1 = SCENARIOS / "paper-1-one-target.toml"


def frame(k: int, epoch: int = 1, xy: tuple[float, float] = (20.0, 20.0)) -> Frame:
    poses = tuple(Pose(r, xy[0] + 10 * r, xy[1], 0.0, k * 0.04) for r in range(6))
    return Frame(k, k * 0.04, poses, (Target(0, 160.0, 110.0, 25.0),), epoch)


def agent(robot: int = 0, **kw: object) -> AgentNode:
    return AgentNode(AgentConfig(robot, 1, LIM, **kw))  # type: ignore[arg-type]


def joined(a: AgentNode) -> AgentNode:
    own = keys.stats_key("agent", 0)  # of the stats replies, only this one is the agent's
    assert a.start(0.0) == [Get(keys.KNOWN_ALL, 0.5), Get(keys.stats_key("agent", "*"), 0.5, own)]
    assert a.on_reply_done(keys.KNOWN_ALL, 0.0) == []
    assert a.on_reply_done(keys.stats_key("agent", "*"), 0.0) == [Token(keys.alive_key("agent", 0), True)]
    return a


# --- the agent node -----------------------------------------------------------------
def test_an_agent_answers_each_frame_with_one_command_for_that_frame_after_its_claim():
    a = joined(agent())
    a.routes()[keys.sensors_key(0)](keys.sensors_key(0), SensorReport(0, 0, False, 0, 0.0).encode(), 0.0)
    out = a.routes()[keys.FRAME](keys.FRAME, frame(0).encode(), 0.0)
    assert [p.key for p in out if isinstance(p, Put)] == [keys.gbest_key(0), keys.cmd_key(0)]
    claim = GBest.decode(out[0].payload)  # type: ignore[union-attr]
    cmd = WheelCommand.decode(out[1].payload)  # type: ignore[union-attr]
    assert claim.step == 0 and claim.robot == 0 and cmd.seq == 0
    assert math.isclose(claim.fitness, math.hypot(160 - 20, 110 - 20))


def test_a_replayed_or_older_frame_is_dropped_and_counted_not_answered():
    a = joined(agent())
    handle = a.routes()[keys.FRAME]
    assert handle(keys.FRAME, frame(5).encode(), 0.0)
    assert handle(keys.FRAME, frame(5).encode(), 0.0) == []  # the same frame again
    assert handle(keys.FRAME, frame(3).encode(), 0.0) == []  # an older one
    assert handle(keys.FRAME, frame(6).encode(), 0.0)
    assert a.stats().figures["replayed_frames"] == 2 and a.drops.counts[keys.FRAME] == 2
    # A restarted pose source (a later epoch) starts its steps afresh and is taken.
    assert handle(keys.FRAME, frame(0, epoch=2).encode(), 0.0)
    assert handle(keys.FRAME, frame(7, epoch=1).encode(), 0.0) == []  # the old epoch is over


def test_hosted_and_single_agents_publish_one_stats_schema():
    st = joined(agent()).stats()
    edge = set(Edge(SharingConfig(), 0, 6, 1).counts.figures())
    assert set(st.figures) == set(AGENT_FIGURES) | edge


def test_a_robot_answering_the_join_query_fifty_times_has_one_vote():
    a = agent(3)
    a.start(0.0)
    lie = GBest(0, 1, 0.3, 160.3, 110.0, 10.0, 250)
    honest = GBest(0, 2, 20.0, 150.0, 93.0, 9.0, 225)
    for _ in range(50):
        a.on_reply(keys.KNOWN_ALL, keys.known_key(1), lie.encode(), 0.0)
    for r in (2, 4):
        a.on_reply(keys.KNOWN_ALL, keys.known_key(r), honest.encode(), 0.0)
    a.on_reply_done(keys.KNOWN_ALL, 0.0)
    assert a.core.gbest[0] == honest and a.gbest_at_join == 1


def test_an_adopted_gbest_the_frames_contradict_is_dropped_and_a_checked_claim_replaces_it():
    a = agent(3)
    a.start(0.0)
    bad = GBest(0, 1, 0.0, 100.0, 100.0, 1.0, 25)  # fitness 0 cm, 60 cm from the centre
    a.on_reply(keys.KNOWN_ALL, keys.known_key(1), bad.encode(), 0.0)
    a.on_reply_done(keys.KNOWN_ALL, 0.0)
    assert a.core.gbest[0] == bad
    a.routes()[keys.FRAME](keys.FRAME, frame(0).encode(), 0.0)
    assert a.core.gbest[0].robot == 3 and a.core.claims_rejected == 1


def test_the_end_of_the_run_ends_an_agent_unless_told_to_stay():
    for stay in (False, True):
        a = AgentNode(AgentConfig(0, 1, LIM), stay=stay)
        a.routes()[keys.END](keys.END, RunEnd("all reached", 30.0).encode(), 0.0)
        assert a.finished is not stay


# --- the claim step rule and its bounds ------------------------------------------------
def test_a_claim_that_overtakes_its_frame_is_still_applied_one_step_later():
    e = Edge(SharingConfig(), 0, 6, 1)
    e.deliver(frame(4))
    c = GBest(0, 1, 10.0, 50.0, 50.0, 5 * 0.04, 5)
    e.hear(c)  # made at step 5, arrived before our frame 5
    assert e.deliver(frame(5)) == []
    assert e.deliver(frame(6)) == [c]


def test_claims_from_far_ahead_are_refused_and_the_held_list_is_bounded():
    e = Edge(SharingConfig(delay=100.0), 0, 6, 1)
    e.deliver(frame(10))
    e.hear(GBest(0, 1, 10.0, 50.0, 50.0, 1e6, 10 + AHEAD_MAX + 1))
    assert e.counts.refused == 1 and not e.arrived
    for i in range(HELD_MAX + 50):
        e.hear(GBest(0, 1 + i % 5, 10.0, 50.0, 50.0, 0.4, 10))
        if i % 1000 == 0:
            e.deliver(frame(11 + i // 1000))
    assert len(e.arrived) + len(e.held) <= HELD_MAX and e.counts.refused >= 50


# --- the world and the swarm on the bus -------------------------------------------------
def swarm(time_limit: float = 3.0, **opts: object) -> tuple[WorldNode, list[AgentNode]]:
    sc = dataclasses.replace(load_scenario(PAPER1, 5), time_limit=time_limit)
    world, agents = swarm_nodes(sc)
    if opts:
        world = WorldNode(sc, WorldOptions(**opts))  # type: ignore[arg-type]
    return world, agents


def test_the_memory_bus_run_is_the_in_process_run_and_repeats_exactly():
    sc = load_scenario(PAPER1, 5)
    a, _ = run_local(sc)
    b, _ = run_local(sc)
    strip = ("wall_time_s", "speedup")
    assert {k: v for k, v in a.items() if k not in strip} == {k: v for k, v in b.items() if k not in strip}
    assert a["all_reached"] and a["end"] == "all reached" and a["agents"]["never_appeared"] == []
    assert a["time_to_all_reached_s"] == 28.12  # the seed's figure before the nodes were split out


def test_a_killed_agent_is_lost_and_its_robot_stops_while_the_rest_go_on():
    world, agents = swarm(4.0)
    bus = swarm_bus(world, agents)
    bus.run(until=lambda: world.arena.k >= 25)
    bus.kill(agents[2])
    at = world.arena.state[2, :2].copy()
    # The bus's clock moves with the world: the loss is confirmed LOSS_CONFIRM (0.1 s)
    # after the token went at 1.00 s, at the first step past 1.10 s, not at the run's end.
    bus.pump(until=lambda: bool(world.lost))
    assert (world.lost, world.arena.k, round(bus.now, 6)) == ([2], 28, 1.12)
    assert [a.stats().figures["peers_lost"] for a in agents if a is not agents[2]] == [1.0] * 5
    bus.pump()
    assert world.summary is not None and world.summary["lost_agents"] == [2]
    assert world.summary["missed_commands"] == 0
    assert (abs(world.arena.state[2, :2] - at) < 1.0).all()
    assert world.arena.k == 100  # the others ran to the time limit


def test_a_frozen_agent_costs_its_commands_but_not_the_run():
    world, agents = swarm(2.0)
    bus = swarm_bus(world, agents)
    bus.run(until=lambda: world.arena.k >= 10)
    bus.freeze(agents[4])  # SIGSTOP: its token stays, it answers nothing
    bus.pump()
    assert world.summary is not None
    assert world.summary["missed_commands"] == 50 - 10 and world.summary["lost_agents"] == []
    assert bus.now >= (50 - 10) * world.sc.lockstep_timeout  # each step waited for it


def test_a_router_outage_holds_the_run_and_agents_that_return_carry_on():
    world, agents = swarm(2.0)
    bus = swarm_bus(world, agents)
    bus.run(until=lambda: world.arena.k >= 10)
    bus.link(False)
    bus.pump(until=lambda: world.phase == "held")
    k = world.arena.k
    bus.link(True)
    bus.pump()
    assert world.summary is not None and world.summary["lost_agents"] == []
    assert len(world.summary["router_outages"]) == 1 and world.arena.k == 50 and k >= 10


def test_a_router_whose_token_deletes_come_before_its_link_loss_still_holds_the_run():
    # Zenoh delivers a dead router's token deletes while its session still lists the
    # router (world/core.py on_link): the agents look dead, the step waits for nobody.
    world = WorldNode(dataclasses.replace(load_scenario(PAPER1, 5), time_limit=2.0))
    world.start(0.0)
    agent_keys = [keys.alive_key(keys.ROLE_AGENT, i) for i in range(6)]
    for k in agent_keys:
        world.on_alive(Alive(k, True), 0.0)
    assert world.phase == "running" and world.arena.k == 0
    for k in agent_keys:
        out = world.on_alive(Alive(k, False), 0.010)
    assert world.arena.k == 1 and sorted(world.suspects) == list(range(6))
    assert [p.key for p in out if isinstance(p, Put)][-1] == keys.FRAME  # step 1 put, waiting for nobody
    assert world.on_link(Link(False), 0.012) == []  # step 1 done with nobody, held before step 2
    assert (world.phase, world.arena.k, world.unheard, world.suspects) == ("held", 2, set(range(6)), {})
    # The router is back within a second, before a lockstep timeout; so are the agents.
    assert world.on_link(Link(True), 1.0) == [] and world.phase == "rejoin"
    for k in agent_keys:
        out = world.on_alive(Alive(k, True), 1.5)
    assert world.phase == "running" and world.lost == []
    assert world.outages == [{"at_s": 0.08, "router_down_s": 0.988, "rejoined_s": 1.488}]
    assert [p.key for p in out if isinstance(p, Put)][-1] == keys.FRAME and world.arena.k == 2


def test_a_forged_claim_is_refused_by_every_agent():
    world, agents = swarm(1.0)
    bus = swarm_bus(world, agents)
    bus.run(until=lambda: world.arena.k >= 10)
    bus.inject(keys.gbest_key(0), GBest(0, 1, 0.0, 160.0, 110.0, 9 * 0.04, 9).encode())
    bus.pump()
    assert all(a.core.claims_rejected == 1 for a in agents if a.robot != 1)
    assert all(a.core.gbest[0].fitness > 0 for a in agents)


@pytest.mark.parametrize("allow", [False, True])
def test_a_world_whose_agents_never_appear_fails_unless_allowed(allow):
    world, agents = swarm(1.0, allow_missing=allow)
    nodes: list[Node] = [*agents[:4], world]
    MemoryBus(nodes).run()
    s = world.summary
    assert s is not None and s["agents"] == {"expected": 6, "present": [0, 1, 2, 3], "never_appeared": [4, 5]}
    assert (s["steps"] > 0) is allow
    assert s["end"] == ("time limit" if allow else "expected agents never appeared")


def test_the_end_of_the_run_is_announced_and_ends_every_agent():
    world, agents = swarm(1.0)
    seen: list[str] = []
    MemoryBus([*agents, world], tap=lambda k, _p, _t: seen.append(k)).run()
    last_frame = max(i for i, k in enumerate(seen) if k == keys.FRAME)
    assert seen.count(keys.END) == 1 and seen.index(keys.END) > last_frame
    assert all(a.finished for a in agents)


# --- the checkpoint ---------------------------------------------------------------------
def test_a_checkpoint_replays_to_the_same_arena_and_survives_a_cut_line_and_another_version(tmp_path):
    from world.checkpoint import Checkpoint

    sc = dataclasses.replace(load_scenario(PAPER1, 5), time_limit=2.0)
    path = tmp_path / "world.ckpt"
    ck = Checkpoint(path, sc)
    world = WorldNode(sc, WorldOptions(), lambda w, c: ck.log(w.arena.k - 1, c, w.missed, w.lost, w.outages, []),
                      arena=ck.resume().arena)
    _, agents = swarm_nodes(sc)
    bus = swarm_bus(world, agents)
    bus.run(until=lambda: world.arena.k >= 30)
    ck.close(finished=False)
    again = Checkpoint(path, sc).resume()
    assert again.arena.k == 30 and (again.arena.state == world.arena.state).all()
    assert again.resumed_at == [round(world.arena.t, 3)]
    # A crash mid-line: the steps before it stand.
    text = path.read_text()
    path.write_text(text[: len(text) - 20])
    assert Checkpoint(path, sc).resume().arena.k == 29
    # Another version (an upgrade) or scenario: a fresh start, never a crash.
    path.write_text(text.replace('"version": 1', '"version": 99'))
    assert Checkpoint(path, sc).resume().arena.k == 0
    path.write_bytes(b"\x80\x04 a pickle from before")
    assert Checkpoint(path, sc).resume().arena.k == 0


def test_hosted_agents_join_with_one_get_each_reply_to_its_own_and_one_peer_watcher():
    """The join is O(n): one get per selector for the agents that start together, each
    given only its own stats reply; one liveliness watcher counts peers for them all,
    and each agent still reports the others alive and lost."""
    world, agents = swarm(2.0)
    got: dict[int, list[tuple[str, str]]] = {a.robot: [] for a in agents}
    for a in agents:
        def on_reply(selector: str, key: str, payload: bytes, now: float, a: AgentNode = a,
                     real=a.on_reply) -> None:
            got[a.robot].append((selector, key))
            real(selector, key, payload, now)
        a.on_reply = on_reply  # type: ignore[method-assign]
    bus = MemoryBus([*agents, world])
    bus.run(until=lambda: world.arena.k >= 10)
    assert all(got[r] == [(keys.stats_key("agent", "*"), keys.stats_key("agent", r))] for r in got), got
    assert [a.watches() for a in agents] == [[keys.ALIVE_AGENTS]] + [[]] * 5
    assert all(a.stats().figures["peers_alive"] == 5 for a in agents)
    bus.kill(agents[2])
    bus.pump()
    figures = [a.stats().figures for a in agents if a.robot != 2]
    assert all(f["peers_alive"] == 4 and f["peers_lost"] == 1 for f in figures), figures
