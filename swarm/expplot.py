"""A sweep's figures: per varied key, the median time to all reached with its 95 %
bootstrap interval and the success rate with its Wilson interval, one panel per
scenario. Levels are categories (evenly spaced, never joined by lines); the levels
of the next varied key sit side by side in one slot; a point whose median is never
reached is drawn as a red x at the top, marked "never", rather than left out."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from swarm import stats
from swarm.analysis import fmt
from swarm.sweep import Sweep, Value, trial_time

MARKERS = "osD^vP*X"


def _point(rows: list[dict[str, Any]], seed: int) -> dict[str, Any]:
    times = [trial_time(r) for r in rows]
    k = sum(not math.isinf(t) for t in times)
    return {"n": len(rows), "median": stats.median(times), "ci": stats.median_ci(times, seed),
            "success": k / len(rows), "wilson": stats.wilson(k, len(rows))}


def _draw(top: Any, bottom: Any, pts: dict[tuple[int, int], dict[str, Any]], groups: tuple[Value | None, ...],
          xs: tuple[Value, ...], other: str | None, width: float) -> float:
    """One scenario's points, dodged by group; returns the time axis' top."""
    finite = [v for p in pts.values() for v in (p["median"], *p["ci"]) if math.isfinite(v)]
    ceiling = (max(finite) if finite else 1.0) * 1.15
    for gi, g in enumerate(groups):
        colour = f"C{gi}"
        label = f"{other}={g}" if other else None
        for xi in range(len(xs)):
            p = pts.get((gi, xi))
            if p is None:
                continue
            pos = xi - 0.4 + width * (gi + 0.5)
            lo, hi = p["ci"]
            if math.isinf(p["median"]):
                top.plot(pos, ceiling * 0.97, "x", color="red", ms=9, mew=2)
                top.annotate("never", (pos, ceiling * 0.97), textcoords="offset points", xytext=(0, -12),
                             ha="center", fontsize=6, color="red")
            else:
                hi_c = min(hi, ceiling)
                top.errorbar(pos, p["median"], yerr=[[p["median"] - lo], [hi_c - p["median"]]],
                             fmt=MARKERS[gi % len(MARKERS)], color=colour, ms=5, capsize=2,
                             label=label if xi == 0 or (gi, 0) not in pts else None)
                if math.isinf(hi):
                    top.annotate("^", (pos, ceiling), ha="center", va="top", fontsize=7, color=colour)
            s_lo, s_hi = p["wilson"]
            bottom.errorbar(pos, p["success"], yerr=[[p["success"] - s_lo], [s_hi - p["success"]]],
                            fmt=MARKERS[gi % len(MARKERS)], color=colour, ms=5, capsize=2)
    return ceiling


def plots(sw: Sweep, out: Path, rows: list[dict[str, Any]]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, _ in sw.vary]
    values = dict(sw.vary)
    scen = list(dict.fromkeys(s.stem for s in sw.scenarios))
    made = []
    for key in keys:
        other = next((k for k in keys if k != key), None)
        rest = [k for k in keys if k not in (key, other)]
        groups: tuple[Value | None, ...] = values[other] if other else (None,)
        xs = values[key]
        width = 0.8 / len(groups)
        fig, axes = plt.subplots(2, len(scen), figsize=(max(4.2, 0.9 * len(xs) * max(1, len(groups) / 2))
                                                        * len(scen) + 1, 6.6), squeeze=False)
        ns: set[int] = set()
        for col, sname in enumerate(scen):
            top, bottom = axes[0][col], axes[1][col]
            pts = {}
            for gi, g in enumerate(groups):
                for xi, x in enumerate(xs):
                    rs = [r for r in rows if r["scenario_file"] == sname and r.get(key) == x
                          and (other is None or r.get(other) == g)]
                    if rs:
                        pts[(gi, xi)] = _point(rs, gi * 1000 + xi)
                        ns.add(len(rs))
            ceiling = _draw(top, bottom, pts, groups, xs, other, width)
            top.set_ylim(0, ceiling)
            top.set_title(sname, fontsize=9)
            labels = [str(x) for x in xs]
            slanted = max(map(len, labels)) * len(labels) > 60  # side by side they would run together
            for ax in (top, bottom):
                ax.set_xticks(range(len(xs)), labels, fontsize=8, rotation=20 if slanted else 0,
                              ha="right" if slanted else "center", rotation_mode="anchor")
                ax.set_xlim(-0.6, len(xs) - 0.4)
                ax.grid(axis="y", alpha=0.3)
                for b in range(1, len(xs)):
                    ax.axvline(b - 0.5, color="0.85", lw=0.8)
            bottom.set_xlabel(key)
            bottom.set_ylim(-0.05, 1.05)
        axes[0][0].set_ylabel("time to all reached [s]\nmedian, 95 % bootstrap CI")
        axes[1][0].set_ylabel("success rate, 95 % Wilson CI")
        if other:
            axes[0][0].legend(fontsize=7, loc="lower left")
        n_text = f"n = {fmt(min(ns), 0)} trials per point" if len(ns) == 1 else \
            f"n = {min(ns)}-{max(ns)} trials per point" if ns else "no trials"
        pooled = f", pooled over {', '.join(rest)}" if rest else ""
        fig.suptitle(f"{sw.name}: against {key}\n{n_text}{pooled}; red x: median never reached", fontsize=9)
        fig.tight_layout()
        path = out / f"{key.replace('.', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        made.append(path)
    return made
