"""`Ready.picks`, the per-target picks a hosted group hands every agent's `on_batch`,
against `Ready.best` asked robot by robot: the same claim for every robot and target,
on seeded batches with repeated claimers, equal distances and targets without a centre."""

import random

from agents.inbox import Ready
from agents.messages import Frame, GBest


def _batch(rng: random.Random) -> list[GBest]:
    spots = [(rng.uniform(0, 100), rng.uniform(0, 100)) for _ in range(4)]  # few: equal distances happen
    return [GBest(rng.randrange(3), rng.randrange(6), rng.choice([5.0, 7.5, rng.uniform(0, 90)]),
                  *rng.choice(spots), 0.5, 1) for _ in range(rng.randrange(0, 12))]


def test_picks_give_each_robot_what_best_gives_it():
    rng = random.Random(11)
    checked = {"other": 0, "top": 0, "none": 0}
    for _ in range(400):
        claims = _batch(rng)
        ready = Ready(Frame(2, 1.0, (), ()), claims)
        centres = {t: (rng.uniform(0, 100), rng.uniform(0, 100)) for t in range(3) if rng.random() < 0.7}
        picks = ready.picks(centres)
        assert [t for t, _, _ in picks] == ready.targets
        for robot in range(7):
            for target, top, other in picks:
                got = top if top.robot != robot else other
                want = ready.best(target, centres, robot)
                assert got is want, (claims, centres, robot, target)
                checked["none" if want is None else "top" if want is top else "other"] += 1
    assert min(checked.values()) > 20, checked
