"""docs/scenarios.md and swarm/scenario_ref.py say what the scenario loader really does."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from msgspec import inspect as mi
from swarmkit import ROOT, SCENARIOS

from agents.config import ConfigError, read_toml
from swarm import overrides, scenario_ref
from swarm.sweep import dump_toml
from world.scenario import ScenarioFile, load_scenario

FULL = [SCENARIOS / "paper-4-two-targets-obstacles.toml", SCENARIOS / "paper-5-moving-target.toml"]


def test_docs_scenarios_md_is_the_generated_reference() -> None:
    assert (ROOT / "docs" / "scenarios.md").read_text() == scenario_ref.markdown(), \
        "regenerate: .venv/bin/python -m swarm.scenario_ref > docs/scenarios.md"


def _keys(t: mi.Type, prefix: str = "") -> set[str]:
    """Every dotted key a Struct accepts, "targets[]." for each table of an array of tables."""
    if isinstance(t, mi.UnionType):
        return set().union(*(_keys(u, prefix) for u in t.types))
    if isinstance(t, mi.VarTupleType) and isinstance(t.item_type, mi.StructType):
        return _keys(t.item_type, prefix.removesuffix(".") + "[].")
    if isinstance(t, mi.StructType):
        return set().union(*(_keys(f.type, f"{prefix}{f.name}.") for f in t.fields))
    return {prefix.removesuffix(".")}


def test_every_key_the_loader_accepts_is_documented() -> None:
    assert ScenarioFile.__struct_config__.forbid_unknown_fields
    assert _keys(mi.type_info(ScenarioFile)) == {k.key for k in scenario_ref.KEYS}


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
