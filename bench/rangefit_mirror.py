"""Per-call CPU of the range fit with the mirror check against the fit without it, side by side
in one run (ratios, not absolute times): the mirror check adds one residual evaluation while a
target is not yet placed, so the cost of a step stays bounded by the 8 s sample window.

    .venv/bin/python bench/rangefit_mirror.py --reference PATH/TO/OLD/agents/rangefit.py

The reference is the fit to compare against (e.g. `git show main:agents/rangefit.py > /tmp/rf.py`).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from types import ModuleType

import numpy as np

from agents import rangefit

ROUNDS = 7  # alternating timed rounds; the best of each side is reported
CALLS = 300  # solve() calls per round and case


def load(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("rangefit_reference", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def cases(rng: np.random.Generator) -> dict[str, list[tuple[float, float, float, float]]]:
    """Sample windows of 200 ranges (8 s at 25 Hz): a straight run, a thin box, a wide spread."""
    target = (160.0, 67.0)
    out = {}
    for name, (sx, sy) in {"line": (8.0, 0.01), "thin box": (3.0, 1.5), "spread": (20.0, 10.0)}.items():
        pts = [(85 + float(rng.uniform(-sx, sx)), 66 + float(rng.uniform(-sy, sy))) for _ in range(200)]
        out[name] = [(k * 0.04, x, y, math.dist((x, y), target)) for k, (x, y) in enumerate(pts)]
    return out


def per_call(mod: ModuleType, samples: list[tuple[float, float, float, float]]) -> float:
    t0 = time.process_time()
    for _ in range(CALLS):
        fit = mod.TargetFit(list(samples))  # unplaced each time: the path the check is on
        fit.solve(8.0)
    return (time.process_time() - t0) / CALLS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", required=True)
    ref = load(ap.parse_args().reference)
    print("| samples | reference us/call | mirror check us/call | ratio |\n|---|---|---|---|")
    for name, samples in cases(np.random.default_rng(1)).items():
        a, b = [], []
        for _ in range(ROUNDS):
            a.append(per_call(ref, samples))
            b.append(per_call(rangefit, samples))
        print(f"| {name} | {min(a) * 1e6:.0f} | {min(b) * 1e6:.0f} | {min(b) / min(a):.2f} |")


if __name__ == "__main__":
    main()
