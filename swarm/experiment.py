"""`swarm experiment`: run a sweep's trials in parallel, resumably, and report.

Layout of the output folder:

    trials/<trial>/scenario.toml   the trial's own scenario (base + settings + seed)
    trials/<trial>/result.json     written last and atomically: a trial is finished iff it exists
    results.csv                    one row per finished trial, every summary field
    summary.csv, summary.md        per cell: n, success rate, median and IQR of time to all reached
    <key>.png                      time to all reached and success rate against each varied key

A re-run skips every trial with a result.json, so Ctrl-C (or a crash) loses
only the trials that were running.
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing as mp
import os
import signal
import sys
from collections import defaultdict
from pathlib import Path
from types import FrameType
from typing import Any

from swarm.progress import Progress
from swarm.sweep import CellStats, Sweep, Trial, cell_stats, dump_toml, expand, load_sweep, row, scenario_data

__all__ = ["load_sweep", "main", "run_sweep"]
FRONT = ("trial", "cell", "scenario_file", "seed")


def prepare(sw: Sweep, trial: Trial, out: Path) -> Path:
    folder = out / "trials" / trial.folder
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scenario.toml"
    path.write_text(f"# {trial.ident}, from {sw.source}\n" + dump_toml(scenario_data(sw, trial)))
    return path


def run_trial(job: tuple[Sweep, Trial, Path]) -> tuple[Trial, dict[str, Any] | None, str]:
    """One trial in a worker; (trial, results row or None, error text)."""
    sw, trial, out = job
    from world.scenario import load_scenario

    try:
        path = prepare(sw, trial, out)
        if sw.mode == "in-process":
            from world.local import run_local

            summary = run_local(load_scenario(path))[0]
        else:
            from swarm.run import RunConfig, run

            summary = run(RunConfig(path, path.parent / "run", per_process=sw.per_process))
    except Exception as exc:  # one broken trial must not end the sweep; it is retried on re-run
        return trial, None, f"{exc.__class__.__name__}: {exc}"
    r = row(trial, summary | {"mode": sw.mode})
    done = path.parent / "result.json"
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(r) + "\n")
    tmp.replace(done)  # atomic: a result.json is always whole
    return trial, r, ""


def _terminated(signum: int, frame: FrameType | None) -> None:
    # Raised into the trial, so `swarm run`'s Fleet stops and reaps its children.
    raise SystemExit(128 + signum)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, _terminated)


def finished(out: Path) -> dict[str, dict[str, Any]]:
    got = {}
    for p in (out / "trials").glob("*/result.json"):
        r = json.loads(p.read_text())
        got[r["trial"]] = r
    return got


def run_sweep(sw: Sweep, out: Path, jobs: int | None = None, quiet: bool = False) -> dict[str, dict[str, Any]]:
    """Run every unfinished trial; returns every finished row by trial id."""
    out.mkdir(parents=True, exist_ok=True)
    trials = expand(sw)
    rows = finished(out)
    todo = [t for t in trials if t.ident not in rows]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    failed, ran = 0, 0
    if not quiet:
        print(f"{sw.name}: {len(trials)} trials, {len(trials) - len(todo)} already done, {sw.mode} mode, "
              f"{jobs} at once", file=sys.stderr)
    bar = None if quiet else Progress(len(trials), "trials", sw.name)
    pool = mp.get_context("spawn").Pool(jobs, initializer=_worker_init)
    try:
        for trial, r, err in pool.imap_unordered(run_trial, [(sw, t, out) for t in todo]):
            ran += 1
            if r is None:
                failed += 1
                print(f"trial {trial.ident} failed: {err}", file=sys.stderr)
            else:
                rows[trial.ident] = r
            if bar is not None:
                bar.update(len(trials) - len(todo) + ran, f"{failed} failed" if failed else "")
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        if bar is not None:
            bar.close(f"{failed} failed" if failed else "")
        # A trial that wrote its result.json while we were interrupted is finished too.
        rows = finished(out) | rows
        report(sw, out, rows)
    return rows


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    cols = list(FRONT) + sorted({k for r in rows for k in r} - set(FRONT))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(rows)


def _fmt(x: float) -> str:
    return "-" if math.isinf(x) or math.isnan(x) else f"{x:.1f}"


def report(sw: Sweep, out: Path, rows: dict[str, dict[str, Any]]) -> list[tuple[str, CellStats]]:
    """results.csv, summary.csv/.md and the plots, from whatever is finished."""
    order = {t.ident: i for i, t in enumerate(expand(sw))}
    ordered = sorted((r for r in rows.values() if r["trial"] in order), key=lambda r: order[r["trial"]])
    if not ordered:
        return []
    write_csv(out / "results.csv", ordered)
    cells: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in ordered:
        cells[r["cell"]].append(r)
    stats = [(c, cell_stats(rs)) for c, rs in cells.items()]
    keys = [k for k, _ in sw.vary]
    head = ["scenario", *keys, "n", "success", "median_s", "q1_s", "q3_s", "iqr_s", "collisions"]
    table = []
    for c, st in stats:
        first = cells[c][0]
        table.append([first["scenario_file"], *(first[k] for k in keys), st.n, f"{st.success:.2f}",
                      _fmt(st.median), _fmt(st.q1), _fmt(st.q3), _fmt(st.iqr), f"{st.collisions:.2f}"])
    with (out / "summary.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        w.writerows(table)
    md = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(map(str, t)) + " |" for t in table]
    (out / "summary.md").write_text("\n".join(md) + "\n")
    plots(sw, out, cells)
    return stats


def plots(sw: Sweep, out: Path, cells: dict[str, list[dict[str, Any]]]) -> list[Path]:
    """Per varied key: median time to all reached with the IQR as a band, one panel per
    scenario, one line per value of the next varied key; below it the success rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, _ in sw.vary]
    values = dict(sw.vary)
    scen = [s.stem for s in sw.scenarios]
    made = []
    for key in keys:
        other = next((k for k in keys if k != key), None)
        groups = values[other] if other else (None,)
        xs = values[key]
        fig, axes = plt.subplots(2, len(scen), figsize=(3.6 * len(scen) + 1, 6.4), squeeze=False,
                                 sharex=True)
        for col, sname in enumerate(scen):
            top, bottom = axes[0][col], axes[1][col]
            for g in groups:
                med, lo, hi, succ = [], [], [], []
                for x in xs:
                    rs = [r for rs in cells.values() for r in rs if r["scenario_file"] == sname
                          and r.get(key) == x and (other is None or r.get(other) == g)]
                    st = cell_stats(rs) if rs else None
                    med.append(st.median if st and not math.isinf(st.median) else math.nan)
                    lo.append(st.q1 if st and not math.isinf(st.q1) else math.nan)
                    hi.append(st.q3 if st and not math.isinf(st.q3) else math.nan)
                    succ.append(st.success if st else math.nan)
                pos = list(range(len(xs)))
                label = f"{other}={g}" if other else None
                (line,) = top.plot(pos, med, "o-", label=label)
                top.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2)
                bottom.plot(pos, succ, "s--", color=line.get_color())
            top.set_title(sname, fontsize=9)
            bottom.set_xticks(list(range(len(xs))), [str(x) for x in xs])
            bottom.set_xlabel(key)
            bottom.set_ylim(-0.05, 1.05)
            top.grid(alpha=0.3)
            bottom.grid(alpha=0.3)
        axes[0][0].set_ylabel("time to all reached [s]\nmedian, IQR band")
        axes[1][0].set_ylabel("success rate")
        if other:
            axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{sw.name}: against {key}")
        fig.tight_layout()
        path = out / f"{key.replace('.', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        made.append(path)
    return made


def _interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def main(sw: Sweep, out: Path, jobs: int | None) -> int:
    # Installed explicitly: a process started in the background by a shell without job
    # control inherits SIGINT ignored, and Ctrl-C or a supervisor's SIGTERM must still
    # stop the sweep cleanly, keeping every finished trial.
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        rows = run_sweep(sw, out, jobs)
    except KeyboardInterrupt:
        print(f"swarm experiment: interrupted; finished trials are kept in {out}, re-run to resume",
              file=sys.stderr)
        return 130
    total = len(expand(sw))
    if not rows:
        print("no trial finished")
        return 1
    print((out / "summary.md").read_text())
    print(f"{len(rows)}/{total} trials finished; wrote {out / 'results.csv'}, {out / 'summary.md'} and plots")
    return 0 if len(rows) == total else 1
