"""One controller registry, read by the config, the factory, the CLI and the tests.

A controller is named one of three ways in `[controller] name`:
- a shipped name: "paper", "improved";
- an entry point of the group `pso_swarm.controllers` that an installed package
  declares (`[project.entry-points."pso_swarm.controllers"] mine = "pkg.mod:Cls"`);
- a reference "pkg.module:Class" (importable, or found from the current
  directory) or "path/to/file.py:Class".
The class follows agents/protocol.py: `Class(cfg, rng)`, `step(obs) -> decision`.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from importlib.metadata import EntryPoints

    from agents.config import ControllerConfig
    from agents.protocol import Controller, ControllerClass

BUILTIN = {
    "paper": "agents.controllers:PaperController",
    "improved": "agents.improved:ImprovedController",
}
ENTRY_POINT_GROUP = "pso_swarm.controllers"


class ControllerNotFound(ValueError):
    """A controller name that names nothing loadable; the text says why."""


def entry_points(group: str) -> EntryPoints:
    """importlib.metadata's, imported when a name is not a shipped one: at the top it cost
    every process ~0.1 CPU s of start-up (docs/benchmarks.md, suite section)."""
    from importlib.metadata import entry_points as installed

    return installed(group=group)


def names() -> tuple[str, ...]:
    """Every controller name that needs no module reference: shipped, then installed."""
    return (*BUILTIN, *sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in BUILTIN))


def is_reference(name: str) -> bool:
    module, sep, cls = name.rpartition(":")
    return bool(sep and module and cls.isidentifier())


def _import(module: str) -> object:
    if module.endswith(".py"):
        path = Path(module).resolve()
        if not path.is_file():
            raise ControllerNotFound(f"no such file {module}")
        spec = importlib.util.spec_from_file_location(f"_swarm_controller_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # dataclasses and pickling look the module up by name
        spec.loader.exec_module(mod)
        return mod
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not module.startswith(exc.name):
            raise ControllerNotFound(f"importing {module}: {exc}") from None
    # Not installed: a console script's sys.path lacks the current directory, a user's
    # checkout usually is it.
    cwd = str(Path.cwd())
    if cwd in sys.path:
        raise ControllerNotFound(f"no module named {module!r} (looked on sys.path and in {cwd})")
    sys.path.append(cwd)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError:
        raise ControllerNotFound(f"no module named {module!r} (looked on sys.path and in {cwd})") from None
    finally:
        sys.path.remove(cwd)


@cache
def resolve(name: str) -> ControllerClass:
    """The controller class a name stands for, or ControllerNotFound saying why."""
    ref = BUILTIN.get(name)
    if ref is None:
        found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
        if found:
            ref = found[0].value
        elif is_reference(name):
            ref = name
        else:
            raise ControllerNotFound(f"unknown controller {name!r} (known: {', '.join(names())}, "
                                     "or a reference pkg.module:Class or file.py:Class)")
    module, _, attr = ref.rpartition(":")
    mod = _import(module)
    cls = getattr(mod, attr, None)
    if cls is None:
        raise ControllerNotFound(f"{module} has no {attr}")
    if not callable(getattr(cls, "step", None)) or not isinstance(getattr(cls, "HEARS_ALL_CLAIMS", None), bool):
        raise ControllerNotFound(f"{ref} is not a controller: it needs a step(obs) method and a "
                                 "HEARS_ALL_CLAIMS bool class attribute (agents/protocol.py)")
    return cast("ControllerClass", cls)


def make_controller(cfg: ControllerConfig, seed: int, robot: int) -> Controller:
    """A controller with its own generator, seeded by the scenario seed and the robot id."""
    import numpy as np  # here, not at the top: the router and the CLI's parsing import this module

    rng = np.random.default_rng(np.random.SeedSequence([seed, robot]))
    return resolve(cfg.name)(cfg, rng)
