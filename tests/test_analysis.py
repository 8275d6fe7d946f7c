"""A sweep's report from made-up results (no simulation): linked factors, the
cell table, which comparisons come out significant, and readable plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from swarmkit import SCENARIOS

from agents.config import ConfigError
from swarm import analysis, plan
from swarm.experiment import report
from swarm.sweep import expand, load_sweep, scenario_data

SWEEP = f"""
name = "made-up"
scenarios = ["{SCENARIOS / 'paper-1-one-target.toml'}"]
seeds = 40
mode = "in-process"
[set]
robots.home = [0.0, 0.0, 60.0, 50.0]
[vary]
topology = [{{ label = "global", sharing.topology = "global" }},
            {{ label = "radius-30", sharing.topology = "radius", sharing.radius = 30.0 }},
            {{ label = "none", sharing.topology = "none" }}]
sharing.loss = [0.0, 0.5]
"""


def _sweep(tmp: Path, text: str = SWEEP):
    p = tmp / "sweep.toml"
    p.write_text(text)
    return load_sweep(p)


def test_a_linked_factor_sets_every_key_of_its_level(tmp_path):
    sw = _sweep(tmp_path)
    trials = expand(sw)
    assert len(trials) == 3 * 2 * 40
    t = next(t for t in trials if dict(t.params)["topology"] == "radius-30")
    data = scenario_data(sw, t)
    assert data["sharing"]["topology"] == "radius" and data["sharing"]["radius"] == 30.0
    assert data["robots"]["home"] == [0.0, 0.0, 60.0, 50.0]
    assert t.cell == "paper-1-one-target|topology=radius-30|sharing.loss=0.0"
    bad = SWEEP.replace('label = "none", ', "")
    with pytest.raises(ConfigError, match=r"vary.topology\[2\].*label"):
        _sweep(tmp_path, bad)


def _rows(sw, slow_level: str, never_level: str) -> dict[str, dict]:
    """Times ~ gamma around 40 s, the same per seed in every cell (paired by seed);
    `slow_level` 12 s slower, `never_level` reaching its targets in none of its trials."""
    rng = np.random.default_rng(0)
    base = {s: float(v) for s, v in zip(sw.seeds, rng.gamma(6.0, 7.0, len(sw.seeds)), strict=True)}
    rows = {}
    for t in expand(sw):
        p = dict(t.params)
        time = base[t.seed] + rng.normal(0, 1.5) + (12.0 if p["topology"] == slow_level else 0.0)
        never = p["topology"] == never_level and p.get("sharing.loss", 0.5) == 0.5
        rows[t.ident] = {"trial": t.ident, "cell": t.cell, "scenario_file": t.scenario.stem, "seed": t.seed,
                         **p, "all_reached": not never, "time_to_all_reached_s": time, "wall_time_s": 1.0,
                         "collisions.robot_robot": 0}
    return rows


def test_the_report_finds_the_planted_difference_and_only_it(tmp_path):
    sw = _sweep(tmp_path)
    rows = _rows(sw, slow_level="radius-30", never_level="none")
    cells = report(sw, tmp_path, rows)
    assert [c.n for c in cells] == [40] * 6
    never = next(c for c in cells if dict(c.params) == {"topology": "none", "sharing.loss": 0.5})
    assert never.success == 0.0 and never.median == math.inf and never.success_ci[1] < 0.1
    comps = analysis.comparisons(sw, cells)
    assert len(comps) == plan.comparisons(sw) == 2 * 2 + 1 * 3
    sig = {(c.key, c.level, dict(c.at).get("sharing.loss", dict(c.at).get("topology")))
           for c in comps if c.time_significant}
    # radius-30 is 12 s slower at both losses; none at loss 0.5 never arrives (time and success);
    # loss itself changes nothing where the topology is global or radius-30.
    assert sig == {("topology", "radius-30", 0.0), ("topology", "radius-30", 0.5), ("topology", "none", 0.5),
                   ("sharing.loss", 0.5, "none")}
    radius = next(c for c in comps if c.level == "radius-30" and dict(c.at)["sharing.loss"] == 0.0)
    assert radius.diff.paired and radius.diff.low < 12.0 < radius.diff.high
    assert {c.level for c in comps if c.success_significant} == {"none", 0.5}
    md = (tmp_path / "summary.md").read_text()
    assert "| paper-1-one-target | none | 0.5 | 40 | 0.00 [0.00, 0.09] | never" in md
    assert "**4** significant" in md  # the four above; the two success ones are among them
    header = (tmp_path / "comparisons.csv").read_text().splitlines()[0]
    assert header.startswith("scenario,key,reference,level,at,n_ref,n,paired,d_median_s")
    for png in ("topology.png", "sharing_loss.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def test_pilot_covers_every_level(tmp_path):
    sw = _sweep(tmp_path)
    picked = plan.pilot_trials(sw, 12)
    assert len(picked) >= 12
    assert {dict(t.params)["topology"] for t in picked} == {"global", "radius-30", "none"}
    assert {dict(t.params)["sharing.loss"] for t in picked} == {0.0, 0.5}
    assert len({t.cell for t in picked}) == 3 and all(len([u for u in picked if u.cell == t.cell]) >= 2
                                                      for t in picked)


def test_plan_counts_the_main_effects_as_their_own_family(tmp_path):
    from swarm import plan

    sw = _sweep(tmp_path)  # topology (3 levels) x loss (2 levels)
    assert plan.comparisons(sw) == 2 * 2 + 1 * 3 and plan.main_effects(sw) == 2 + 1
    lines = plan._main_effect_lines(sw, list(np.random.default_rng(1).normal(0, 8, 100)), 5.0, 0.05, 0.8, 0.0)
    assert [ln.split(" (")[0] for ln in lines] == ["main effect of topology", "main effect of sharing.loss"]
    assert "median over the 2 cells of a level" in lines[0] and "over the 3 cells" in lines[1]
    assert all("alpha 0.05/3" in ln for ln in lines)


def test_plan_prints_trials_time_and_seeds_needed(tmp_path):
    import subprocess

    from swarm.launch import swarm_cmd

    # A small arena with the target near home: the pilot's trials all reach (the spread needs
    # finite times) in about half of paper-1's time, and the plan prints the same lines.
    small = tmp_path / "small.toml"
    small.write_text('name = "plan-small"\nseed = 1\ntime_limit = 80.0\n[arena]\nwidth = 200.0\nheight = 150.0\n'
                     '[robots]\ncount = 6\nhome = [0.0, 0.0, 50.0, 40.0]\n'
                     '[[targets]]\nx = 120.0\ny = 90.0\nradius = 25.0\n')
    p = tmp_path / "plan.toml"
    p.write_text(f"""
name = "plan"
scenarios = ["{small}"]
seeds = 30
mode = "in-process"
[set]
time_limit = 80.0
[vary]
sharing.loss = [0.0, 0.5]
""")
    got = subprocess.run(swarm_cmd("experiment", str(p), "--plan", "--pilot", "4", "--jobs", "2", "--detect", "8"),
                         capture_output=True, text=True, timeout=240, check=False)
    assert got.returncode == 0, got.stderr
    out = got.stdout
    assert "60 trials = 1 scenario(s) x 2 sharing.loss x 30 seeds" in out
    assert "pilot: 4 trials run" in out and "0% never all reached" in out and "estimated wall time here: " in out
    assert "to detect a 8 s shift in median time with power 0.8" in out and "over the sweep's 1 comparisons" in out
    assert "main effect" not in out  # one key varies: no main effects to plan
    assert not (tmp_path / "trials").exists()  # a plan runs nothing of the sweep's own


def test_main_effects_pool_the_other_keys_by_seed_and_find_only_the_planted_one(tmp_path):
    sw = _sweep(tmp_path)
    cells = report(sw, tmp_path, _rows(sw, slow_level="radius-30", never_level="no such level"))
    effects = {(e.key, e.level): e for e in analysis.main_effects(sw, cells)}
    assert set(effects) == {("topology", "radius-30"), ("topology", "none"), ("sharing.loss", 0.5)}
    slow = effects["topology", "radius-30"]
    assert slow.cells == 2 and slow.diff.paired and slow.diff.n_a == 40
    assert slow.time_significant and slow.diff.low < 12.0 < slow.diff.high
    # A key that changes nothing (loss here; none acts as global) is never significant
    assert not effects["sharing.loss", 0.5].time_significant and effects["sharing.loss", 0.5].cells == 3
    assert not effects["topology", "none"].time_significant
    assert effects["topology", "none"].success_ref == effects["topology", "none"].success_level == 1.0
    md = (tmp_path / "summary.md").read_text()
    assert "## Main effects" in md and "| paper-1-one-target | topology | global -> radius-30 | 2 x 40 |" in md
    assert "**1** significant at 5 % after correction" in md.split("## Main effects")[1]


def test_a_single_key_sweep_has_no_main_effects(tmp_path):
    sw = _sweep(tmp_path, SWEEP.replace("sharing.loss = [0.0, 0.5]", ""))
    cells = report(sw, tmp_path, _rows(sw, slow_level="radius-30", never_level="none"))
    assert analysis.main_effects(sw, cells) == []
    assert "## Main effects" not in (tmp_path / "summary.md").read_text()
