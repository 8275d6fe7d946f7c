"""Pictures of a run: the arena with every robot's path, like the paper's Fig. 7.

One drawing for both sources: a finished in-process or world run (`Arena`)
and a recording (`swarm plot`, swarm/recording.py), each turned into a
`Picture` of plain arrays first. Robots carry their ids; a legend names
start, end, home region, target areas, target path and obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle

from agents.const import ROBOT_RADIUS
from world.layout import MovingTarget
from world.scenario import Scenario
from world.sim import Arena

IDS_UP_TO = 30  # robots labelled with their id; beyond this the labels hide the paths


@dataclass
class Picture:
    """What is drawn: arrays over steps, cm and s."""

    title: str
    width: float
    height: float
    ids: list[int]
    trail: np.ndarray  # steps x robots x 2; NaN where a robot was not seen
    times: np.ndarray  # s from the start, per step
    targets: np.ndarray  # steps x targets x 3 (x, y, radius)
    home: tuple[float, float, float, float] | None = None
    obstacles: list[tuple[float, float, float, float]] = field(default_factory=list)
    paths: list[list[tuple[float, float]]] = field(default_factory=list)  # moving targets' planned paths


def picture_of(sc: Scenario, arena: Arena, title: str) -> Picture:
    steps = len(arena.trail)
    tg = np.empty((steps, len(arena.targets), 3))
    for j, m in enumerate(arena.targets):
        for k in range(steps):
            tg[k, j] = (*_target_at(arena, m, k), m.spec.radius) if m.track else (m.x, m.y, m.spec.radius)
    h = sc.home
    return Picture(title, sc.limits.width, sc.limits.height, list(range(arena.n)), np.array(arena.trail),
                   np.arange(steps) * sc.step, tg, (h.x0, h.y0, h.x1, h.y1),
                   [(r.x0, r.y0, r.x1, r.y1) for r in sc.obstacles],
                   [[(m.spec.x, m.spec.y), *m.spec.path] for m in arena.targets if m.moves])


def _target_at(arena: Arena, m: MovingTarget, upto: int) -> tuple[float, float]:
    if m.started is None:
        return m.spec.x, m.spec.y
    idx = upto - round(m.started / arena.sc.step)
    if idx < 0:
        return m.spec.x, m.spec.y
    return m.track[min(idx, len(m.track) - 1)]


def _arena(ax: Axes, pic: Picture, k: int) -> list[Any]:
    """The arena at step k; returns legend handles for what it drew."""
    w, h = pic.width, pic.height
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=2, color="black"))
    handles: list[Any] = []
    if pic.home:
        x0, y0, x1, y1 = pic.home
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.9", zorder=0))
        handles.append(Patch(color="0.9", label="home region"))
    for x0, y0, x1, y1 in pic.obstacles:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.35"))
    if pic.obstacles:
        handles.append(Patch(color="0.35", label="obstacle"))
    for path in pic.paths:
        ax.plot([p[0] for p in path], [p[1] for p in path], "--", color="0.5", lw=1)
    if pic.paths:
        handles.append(Line2D([], [], ls="--", color="0.5", label="target path"))
    for j, (x, y, r) in enumerate(pic.targets[k]):
        ax.add_patch(Circle((x, y), r, color="tab:red", alpha=0.25))
        ax.annotate(f"T{j}", (x, y), ha="center", va="center", fontsize=7, color="darkred")
    if len(pic.targets[k]):
        handles.append(Patch(color="tab:red", alpha=0.25, label="target area"))
    ax.set_xlim(-5, w + 5)
    ax.set_ylim(-5, h + 5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    return handles


def _robots(ax: Axes, pic: Picture, k: int, lw: float) -> list[Any]:
    colours = plt.get_cmap("tab10")
    for j, rid in enumerate(pic.ids):
        c = colours(rid % 10)
        seen = pic.trail[: k + 1, j][~np.isnan(pic.trail[: k + 1, j, 0])]
        if not len(seen):
            continue
        ax.plot(seen[:, 0], seen[:, 1], color=c, lw=lw)
        ax.plot(*seen[0], "o", color=c, ms=4, mfc="white")
        ax.add_patch(Circle(tuple(seen[-1]), ROBOT_RADIUS, color=c, alpha=0.85))
        if len(pic.ids) <= IDS_UP_TO:
            ax.annotate(str(rid), tuple(seen[-1]), xytext=(3, 3), textcoords="offset points", fontsize=7)
    return [Line2D([], [], ls="", marker="o", color="0.3", mfc="white", ms=4, label="start"),
            Line2D([], [], ls="", marker="o", color="0.3", ms=7, label="robot (id) at the end"),
            Line2D([], [], color="0.3", lw=lw, label="path")]


def trajectories(pic: Picture, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8.6, 6.2))
    k = len(pic.trail) - 1
    handles = _robots(ax, pic, k, 1.2) + _arena(ax, pic, k)
    ax.set_title(pic.title)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def snapshots(pic: Picture, path: Path, count: int = 4) -> None:
    """A row of snapshots at evenly spaced times, paths so far, like Figs. 7-11 (a)-(d)."""
    steps = np.linspace(0, len(pic.trail) - 1, count).astype(int)
    fig, axes = plt.subplots(1, count, figsize=(4.2 * count, 4.0))
    handles: list[Any] = []
    for ax, k in zip(np.atleast_1d(axes), steps, strict=True):
        handles = _robots(ax, pic, int(k), 1.0) + _arena(ax, pic, int(k))
        ax.set_title(f"t = {pic.times[k]:.1f} s")
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_pictures(out: Path, arena: Arena) -> None:
    """trajectories.png and snapshots.png of one run (world/runout.py writes its summary)."""
    sc = arena.sc
    reached = sum(t is not None for t in arena.reach_time)
    pic = picture_of(sc, arena, f"{sc.name}  seed {sc.seed}  {sc.controller.name}: {reached}/{arena.n} reached, "
                                f"t = {arena.t:.1f} s")
    trajectories(pic, out / "trajectories.png")
    snapshots(pic, out / "snapshots.png")
