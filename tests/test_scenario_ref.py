"""docs/scenarios.md and swarm/scenario_ref.py say what the scenario loader really does."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from swarmkit import ROOT, SCENARIOS

from agents import config
from agents.config import ConfigError, read_toml
from swarm import overrides, scenario_ref
from swarm.sweep import dump_toml
from world.scenario import load_scenario

FULL = [SCENARIOS / "paper-4-two-targets-obstacles.toml", SCENARIOS / "paper-5-moving-target.toml"]


def test_docs_scenarios_md_is_the_generated_reference() -> None:
    assert (ROOT / "docs" / "scenarios.md").read_text() == scenario_ref.markdown(), \
        "regenerate: .venv/bin/python -m swarm.scenario_ref > docs/scenarios.md"


def test_every_key_the_loader_accepts_is_documented(monkeypatch: pytest.MonkeyPatch) -> None:
    accepted: set[str] = set()
    real = config.Table.reject_unknown

    def record(self: config.Table, allowed: set[str]) -> None:
        prefix = re.sub(r"\[\d+\]", "[]", self.prefix)
        accepted.update(f"{prefix}{k}" for k in allowed)
        real(self, allowed)

    monkeypatch.setattr(config.Table, "reject_unknown", record)
    for f in FULL:
        load_scenario(f)
    tables = {k.split(".")[0].removesuffix("[]") for k in accepted if "." in k}
    documented = {k.key for k in scenario_ref.KEYS}
    assert accepted - tables == documented


def _load_with(tmp: Path, sets: list[str]) -> None:
    data = overrides.apply(read_toml(FULL[1]).data, sets)
    p = tmp / "s.toml"
    p.write_text(dump_toml(data))
    load_scenario(p)


def _drop(data: dict, dotted: str) -> dict:
    head, _, tail = dotted.partition(".")
    if tail:
        node = data.get(head.rstrip("[]"), {})
        for n in node if isinstance(node, list) else [node]:
            n.pop(tail, None)
    else:
        data.pop(head, None)
    return data


@pytest.mark.parametrize("key", [k for k in scenario_ref.KEYS if k.get is not None], ids=lambda k: k.key)
def test_each_documented_default_is_what_the_loader_gives(tmp_path: Path, key: scenario_ref.Key) -> None:
    data = _drop(read_toml(FULL[1]).data, key.key)
    p = tmp_path / "s.toml"
    p.write_text(dump_toml(data))
    assert key.get is not None
    assert key.get(load_scenario(p)) == key.default


@pytest.mark.parametrize("key", [k for k in scenario_ref.KEYS if k.lo is not None or k.hi is not None or k.choices],
                         ids=lambda k: k.key)
def test_each_documented_bound_is_enforced(tmp_path: Path, key: scenario_ref.Key) -> None:
    name = key.key.replace("[].", ".0.")
    bad = []
    if key.choices:
        bad.append('"no-such-choice"')
    if key.lo is not None:
        bad.append(str(key.lo - 1 if key.type == "integer" else key.lo - 1e-3))
    if key.hi is not None:
        bad.append(str(key.hi + 1e-3))
    for value in bad:
        with pytest.raises(ConfigError, match=re.escape(key.key.replace("[].", "[0]."))):
            _load_with(tmp_path, [f"{name}={value}"])
