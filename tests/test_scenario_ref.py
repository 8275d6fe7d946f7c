"""docs/scenarios.md and swarm/scenario_ref.py say what the scenario loader really does."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from swarmkit import ROOT, SCENARIOS

from agents.config import ConfigError, read_toml
from swarm import overrides, scenario_ref
from swarm.sweep import dump_toml
from world.scenario import Scenario, load_scenario

FULL = [SCENARIOS / "paper-4-two-targets-obstacles.toml", SCENARIOS / "paper-5-moving-target.toml"]


def test_docs_scenarios_md_is_the_generated_reference() -> None:
    assert (ROOT / "docs" / "scenarios.md").read_text() == scenario_ref.markdown(), \
        "regenerate: .venv/bin/python -m swarm.scenario_ref > docs/scenarios.md"


def test_every_table_refuses_a_key_it_does_not_document(tmp_path: Path) -> None:
    tables = {k.key.rpartition(".")[0] for k in scenario_ref.KEYS}
    assert tables == {"", "arena", "robots", "targets[]", "obstacles[]", "controller", "clock", "sharing"}
    for table in tables:
        name = f"{table}.no_such_key".lstrip(".")
        with pytest.raises(ConfigError, match=re.escape(name.replace("[]", "[0]")) + ": unknown key"):
            _load_with(tmp_path, [f"{name.replace('[]', '.0')}=1"], FULL[0])  # FULL[0] has obstacles


def _load_with(tmp: Path, sets: list[str], base: Path = FULL[1]) -> None:
    data = overrides.apply(read_toml(base).data, sets)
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


# Where a file's key lands in the Scenario, where that is not under the same name.
LANDS = {"arena.width": "limits.width", "arena.height": "limits.height", "robots.count": "robots",
         "robots.min_spacing": "min_spacing", "clock.mode": "clock", "clock.step": "step",
         "clock.lockstep_timeout": "lockstep_timeout", "clock.command_timeout": "command_timeout"}


def _loaded(sc: Scenario, key: str) -> object:
    v: object = sc
    for part in LANDS.get(key, key).replace("[]", ".0").split("."):
        v = v[int(part)] if part.isdigit() else getattr(v, part)  # type: ignore[index]
    return v


@pytest.mark.parametrize("key", [k for k in scenario_ref.KEYS if k.default is not None
                                 and not str(k.default).startswith("`")], ids=lambda k: k.key)
def test_each_documented_default_is_what_the_loader_gives(tmp_path: Path, key: scenario_ref.Key) -> None:
    # paper-5's moving target needs its path (until = "target-path-end")
    data = _drop(read_toml(FULL[0] if key.key == "targets[].path" else FULL[1]).data, key.key)
    p = tmp_path / "s.toml"
    p.write_text(dump_toml(data))
    assert _loaded(load_scenario(p), key.key) == key.default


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
