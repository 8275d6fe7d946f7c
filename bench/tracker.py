"""Tracker per-frame cost: detection plus location on synthetic frames (run by hand).

    .venv/bin/python bench/tracker.py [--frames 60] [--threads 1]

Prints a Markdown table for docs/benchmarks.md. The frames are rendered first
and not timed; the time is what the capture loop spends per frame between
`cap.read()` and the publish (decode of the camera's own format not included).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

# This script is named tracker.py and Python puts its folder first on the path,
# where it would shadow the tracker package.
if Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import cv2
import numpy as np

from tracker import render
from tracker.arena import load_arena
from tracker.detect import Detector
from tracker.locate import Locator

ARENA = Path(__file__).resolve().parent.parent / "deploy" / "arena.toml"
SIZES = ((1280, 720), (1920, 1080))


def bench(size: tuple[int, int], frames: int, seed: int) -> dict[str, float]:
    a = replace(load_arena(ARENA), robot_height=8.0)
    rng = np.random.default_rng(seed)
    rig = render.random_rig(a, size, rng)
    ren = render.Renderer(a, rig, rng, blur=0.8, noise=3.0, jpeg=90)
    shots = []
    for _ in range(frames):
        truth = render.random_robots(a, rng)
        shots.append((truth, ren.render(truth, rng)))
    detector, locator = Detector(a.dictionary), Locator(a, rig.intrinsics)
    times, found, total, errs = [], 0, 0, []
    for truth, img in shots:
        t0 = time.perf_counter()
        got = locator.locate(detector.detect(img), size).robots
        times.append(time.perf_counter() - t0)
        total += len(truth)
        for r in truth:
            if r.robot in got:
                found += 1
                errs.append(10 * math.hypot(got[r.robot][0] - r.x, got[r.robot][1] - r.y))
    ms = 1000 * np.array(times[3:])  # the first frames warm caches
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
            "detected": 100 * found / total, "pos95": float(np.percentile(errs, 95)) if errs else math.nan}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=2026)
    a = p.parse_args()
    cv2.setNumThreads(a.threads)
    print(f"OpenCV {cv2.__version__}, {a.threads} thread(s), {platform.processor() or platform.machine()}, "
          f"{a.frames} frames each, 6 robots (4 cm markers 8 cm up) + 4 fixed markers (10 cm)\n")
    print("| resolution | median ms/frame | p95 ms/frame | fps at median | robots detected | position p95 |")
    print("|---|---|---|---|---|---|")
    for size in SIZES:
        r = bench(size, a.frames, a.seed)
        print(f"| {size[0]}x{size[1]} | {r['median']:.1f} | {r['p95']:.1f} | {1000 / r['median']:.0f} | "
              f"{r['detected']:.1f} % | {r['pos95']:.2f} mm |")


if __name__ == "__main__":
    main()
