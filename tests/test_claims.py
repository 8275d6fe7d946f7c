"""The gBest claim check: pure, frame-driven, and what AgentCore does with it."""

from __future__ import annotations

import math

from agents.agent import AgentCore
from agents.claims import ClaimRules, PoseHistory, check_claim, consensus
from agents.config import AgentConfig
from agents.messages import Frame, GBest, Limits, Pose, Target

LIM = Limits(200.0, 150.0, 3, 1)
RULES = ClaimRules(window=1.0, frame_step=0.04)
CENTRE = (160.0, 110.0)


def frame(k: int, positions: list[tuple[float, float]], centre: tuple[float, float] = CENTRE) -> Frame:
    t = round(k * 0.04, 6)
    return Frame(k, t, tuple(Pose(i, x, y, 0.0, t) for i, (x, y) in enumerate(positions)),
                 (Target(0, centre[0], centre[1], 25.0),))


def honest(robot: int, x: float, y: float, stamp: float, centre: tuple[float, float] = CENTRE) -> GBest:
    return GBest(0, robot, math.hypot(x - centre[0], y - centre[1]), x, y, stamp)


def history(frames: list[Frame]) -> PoseHistory:
    h = PoseHistory(LIM.robots, RULES)
    for f in frames:
        h.add(f)
    return h


def walk() -> list[Frame]:
    """Robot 1 walks along x towards the target; 0 and 2 stand still."""
    return [frame(k, [(10.0, 10.0), (50.0 + k, 60.0), (30.0, 30.0)]) for k in range(20)]


def test_a_claim_at_the_claimers_current_pose_passes():
    h = history(walk())
    assert check_claim(honest(1, 69.0, 60.0, 19 * 0.04), h, RULES) is None


def test_a_pbest_from_an_earlier_frame_passes():
    h = history(walk())
    assert check_claim(honest(1, 55.0, 60.0, 19 * 0.04), h, RULES) is None


def test_a_position_the_claimer_never_had_is_refused():
    h = history(walk())
    reason = check_claim(honest(0, 69.0, 60.0, 19 * 0.04), h, RULES)
    assert reason is not None and "robot 0 was not seen" in reason


def test_a_position_seen_only_after_the_claims_stamp_is_refused():
    h = history(walk())
    assert check_claim(honest(1, 69.0, 60.0, 5 * 0.04), h, RULES) is not None


def test_a_fitness_that_disagrees_with_the_frame_is_refused():
    h = history(walk())
    good = honest(1, 69.0, 60.0, 19 * 0.04)
    bad = GBest(0, 1, good.fitness - 5.0, good.x, good.y, good.stamp)
    reason = check_claim(bad, h, RULES)
    assert reason is not None and "fitness" in reason


def test_a_claim_from_a_frame_not_in_the_history_is_refused():
    h = history(walk())
    assert "no frame" in (check_claim(honest(1, 69.0, 60.0, 0.5 * 0.04), h, RULES) or "")


def test_positions_older_than_the_window_are_forgotten():
    frames = [frame(k, [(10.0, 10.0), (50.0 + k, 60.0), (30.0, 30.0)]) for k in range(60)]
    h = history(frames)
    assert check_claim(honest(1, 51.0, 60.0, 59 * 0.04), h, RULES) is not None
    assert check_claim(honest(1, 100.0, 60.0, 59 * 0.04), h, RULES) is None


def test_fitness_uses_the_target_centre_at_the_claims_stamp():
    """A moving target: fitness is measured against where it was at the claim's stamp."""
    frames = [frame(k, [(10.0, 10.0), (60.0, 60.0), (30.0, 30.0)], (150.0 + k, 110.0)) for k in range(10)]
    h = history(frames)
    assert check_claim(honest(1, 60.0, 60.0, 4 * 0.04, (154.0, 110.0)), h, RULES) is None
    assert check_claim(honest(1, 60.0, 60.0, 4 * 0.04, (159.0, 110.0)), h, RULES) is not None


def test_a_pose_source_that_restarts_earlier_drops_the_contradicted_frames():
    h = history(walk())
    h.add(frame(10, [(10.0, 10.0), (0.0, 0.0), (30.0, 30.0)]))
    assert check_claim(honest(1, 0.0, 0.0, 10 * 0.04), h, RULES) is None
    assert check_claim(honest(1, 69.0, 60.0, 19 * 0.04), h, RULES) is not None  # gone


def test_consensus_outvotes_a_lone_forger():
    real = honest(1, 69.0, 60.0, 0.76)
    forged = honest(2, 160.0, 110.0, 0.76)
    assert consensus([real, forged, real]) == {0: real}
    assert consensus([real, forged]) == {0: forged}  # a tie goes to the better claim


def core() -> AgentCore:
    return AgentCore(AgentConfig(0, 1, LIM))


def test_agent_core_takes_honest_claims_and_counts_forged_ones():
    a = core()
    for f in walk():
        a.on_frame(f)
    a.on_gbest(GBest(0, 2, 0.0, *CENTRE, 19 * 0.04))  # robot 2 never went there
    assert a.claims_rejected == 1
    assert a.gbest[0].robot != 2
    good = honest(1, 69.0, 60.0, 19 * 0.04)
    a.on_gbest(good)
    assert a.gbest[0] == good


def test_agent_core_holds_a_claim_from_the_future_until_its_frame():
    a = core()
    frames = walk()
    for f in frames[:10]:
        a.on_frame(f)
    early = honest(1, 60.0, 60.0, 10 * 0.04)
    a.on_gbest(early)
    assert early in a.pending and a.claims_rejected == 0
    a.on_frame(frames[10])
    assert not a.pending
    assert a.claims_rejected == 0


def test_the_check_keeps_a_lockstep_run_reproducible():
    from swarmkit import SCENARIOS

    from world.local import run_local
    from world.scenario import load_scenario

    sc = load_scenario(SCENARIOS / "paper-1-one-target.toml", 5)
    a, _ = run_local(sc)
    b, _ = run_local(sc)
    assert a["all_reached"]
    assert a["reach_time_s"] == b["reach_time_s"] and a["path_length_cm"] == b["path_length_cm"]
