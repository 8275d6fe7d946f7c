"""`--set key=value`: command-line overrides of TOML keys, written to a file of their own.

Every process of a run reads its scenario from a file, so an overridden
scenario is written out (beside the run's results, which also records what
ran) and that file is passed on. Values are TOML (`0.7`, `true`, `[1, 2]`,
`"paper"`); a bare word is a string, so `controller.name=improved` works.
A number in the key indexes an array of tables: `targets.0.speed=5`.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from agents.config import ConfigError, read_toml
from swarm.sweep import dump_toml


def parse(sets: list[str]) -> list[tuple[list[str], Any]]:
    out = []
    for s in sets:
        key, eq, text = s.partition("=")
        if not eq or not key.strip() or any(not p for p in key.strip().split(".")):
            raise ConfigError(f"--set {s!r}: expected KEY=VALUE, e.g. controller.w=0.7")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out.append((key.strip().split("."), value))
    return out


def apply(data: dict[str, Any], sets: list[str]) -> dict[str, Any]:
    """A copy of `data` with every override applied; tables are created as needed."""
    data = copy.deepcopy(data)
    for path, value in parse(sets):
        node: Any = data
        for i, part in enumerate(path[:-1]):
            where = ".".join(path[: i + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ConfigError(f"--set {'.'.join(path)}: {where} is not an index below {len(node)}")
                node = node[int(part)]
            elif isinstance(node, dict):
                node = node.setdefault(part, {})
            if not isinstance(node, (dict, list)):
                raise ConfigError(f"--set {'.'.join(path)}: {where} is a value, not a table")
        if not isinstance(node, dict):
            raise ConfigError(f"--set {'.'.join(path)}: cannot set a key on an array")
        node[path[-1]] = value
    return data


def materialise(path: Path, sets: list[str], out: Path) -> Path:
    """`path` itself with no overrides; otherwise `out`, the file with them applied."""
    if not sets:
        return path
    data = apply(read_toml(path).data, sets)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# {path} with --set {' --set '.join(sets)}\n" + dump_toml(data))
    return out
