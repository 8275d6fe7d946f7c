"""Pictures of a run: the arena with every robot's path, like the paper's Fig. 7."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle

from agents.const import ROBOT_RADIUS
from world.scenario import Scenario
from world.sim import Arena


def _arena(ax: Axes, sc: Scenario, arena: Arena, upto: int | None = None) -> None:
    w, h = sc.limits.width, sc.limits.height
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=2, color="black"))
    hm = sc.home
    ax.add_patch(Rectangle((hm.x0, hm.y0), hm.x1 - hm.x0, hm.y1 - hm.y0, color="0.9", zorder=0))
    for r in sc.obstacles:
        ax.add_patch(Rectangle((r.x0, r.y0), r.x1 - r.x0, r.y1 - r.y0, color="0.35"))
    for m in arena.targets:
        if m.moves:
            xs = [m.spec.x] + [p[0] for p in m.spec.path]
            ys = [m.spec.y] + [p[1] for p in m.spec.path]
            ax.plot(xs, ys, "--", color="0.5", lw=1)
            ax.add_patch(Circle((m.spec.x, m.spec.y), m.spec.radius, fill=False, ls=":", color="tab:red"))
        x, y = (m.x, m.y) if upto is None or not m.track else _target_at(arena, m, upto)
        ax.add_patch(Circle((x, y), m.spec.radius, color="tab:red", alpha=0.25))
    ax.set_xlim(-5, w + 5)
    ax.set_ylim(-5, h + 5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")


def _target_at(arena: Arena, m: object, upto: int) -> tuple[float, float]:
    from world.sim import MovingTarget

    assert isinstance(m, MovingTarget)
    if m.started is None:
        return m.spec.x, m.spec.y
    idx = upto - round(m.started / arena.sc.step)
    if idx < 0:
        return m.spec.x, m.spec.y
    return m.track[min(idx, len(m.track) - 1)]


def trajectories(sc: Scenario, arena: Arena, path: Path) -> None:
    trail = np.array(arena.trail)  # steps x robots x 2
    fig, ax = plt.subplots(figsize=(8, 6.2))
    _arena(ax, sc, arena)
    colours = plt.get_cmap("tab10")
    for i in range(arena.n):
        c = colours(i % 10)
        ax.plot(trail[:, i, 0], trail[:, i, 1], color=c, lw=1.2, label=f"R{i}")
        ax.plot(*trail[0, i], "o", color=c, ms=5)
        ax.add_patch(Circle(tuple(trail[-1, i]), ROBOT_RADIUS, color=c, alpha=0.8))
    reached = sum(t is not None for t in arena.reach_time)
    ax.set_title(f"{sc.name}  seed {sc.seed}  {sc.controller.name}: {reached}/{arena.n} reached, "
                 f"t = {arena.t:.1f} s")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_run(out: Path, arena: Arena, summary: dict[str, Any]) -> None:
    """summary.json, trajectories.png and snapshots.png of one run."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    trajectories(arena.sc, arena, out / "trajectories.png")
    snapshots(arena.sc, arena, out / "snapshots.png")


def snapshots(sc: Scenario, arena: Arena, path: Path, count: int = 4) -> None:
    """A row of snapshots at evenly spaced times, paths so far, like Figs. 7-11 (a)-(d)."""
    trail = np.array(arena.trail)
    steps = np.linspace(0, len(trail) - 1, count).astype(int)
    fig, axes = plt.subplots(1, count, figsize=(4.2 * count, 3.6))
    colours = plt.get_cmap("tab10")
    for ax, k in zip(np.atleast_1d(axes), steps, strict=True):
        _arena(ax, sc, arena, upto=int(k))
        for i in range(arena.n):
            c = colours(i % 10)
            ax.plot(trail[: k + 1, i, 0], trail[: k + 1, i, 1], color=c, lw=1)
            ax.add_patch(Circle(tuple(trail[k, i]), ROBOT_RADIUS, color=c))
        ax.set_title(f"t = {k * sc.step:.1f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
