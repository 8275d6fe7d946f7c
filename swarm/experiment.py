"""`swarm experiment`: run a sweep's trials in parallel, resumably, and report.

Layout of the output folder:

    trials/<trial>/scenario.toml   the trial's own scenario (base + settings + seed)
    trials/<trial>/result.json     written last and atomically: a trial is finished iff it exists
    results.csv                    one row per finished trial, every summary field
    summary.csv                    per cell: n, success rate (Wilson 95 % CI), median time (bootstrap
                                   95 % CI), IQR, collisions
    comparisons.csv                cells differing in one key: differences, intervals, p, Holm
    summary.md                     both tables, significant differences marked (swarm/analysis.py)
    <key>.png                      time to all reached and success rate against each varied key

A re-run skips every trial with a result.json, so Ctrl-C (or a crash) loses
only the trials that were running.
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Generator
from contextlib import closing
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from agents.config import ConfigError
from swarm.progress import Progress
from swarm.sweep import Sweep, Trial, dump_toml, expand, load_sweep, row, scenario_data

if TYPE_CHECKING:
    from swarm import analysis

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
    return trial, save(sw, trial, out, summary), ""


def save(sw: Sweep, trial: Trial, out: Path, summary: dict[str, Any]) -> dict[str, Any]:
    r = row(trial, summary | {"mode": sw.mode})
    done = out / "trials" / trial.folder / "result.json"
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(r) + "\n")
    tmp.replace(done)  # atomic: a result.json is always whole
    return r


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


def local_pool(sw: Sweep, todo: list[Trial], out: Path, jobs: int
               ) -> Generator[tuple[Trial, dict[str, Any] | None, str], None, None]:
    pool = mp.get_context("spawn").Pool(jobs, initializer=_worker_init)
    try:
        yield from pool.imap_unordered(run_trial, [(sw, t, out) for t in todo])
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def on_cluster(sw: Sweep, todo: list[Trial], out: Path, executor: str
               ) -> Generator[tuple[Trial, dict[str, Any] | None, str], None, None]:
    from swarm import cluster

    if sw.mode != "in-process":
        raise ConfigError(f"{sw.source}: mode: a cluster runs in-process trials only (use --mode in-process)")
    jobs = [(t, prepare(sw, t, out).read_text()) for t in todo]
    with closing(cluster.stream(executor, jobs)) as results:
        for trial, summary, err in results:
            yield trial, (save(sw, trial, out, summary) if summary is not None else None), err


def run_sweep(sw: Sweep, out: Path, jobs: int | None = None, quiet: bool = False,
              executor: str = "local") -> dict[str, dict[str, Any]]:
    """Run every unfinished trial on the local pool or a cluster; returns every finished row by trial id."""
    if executor != "local":
        from swarm.cluster import address

        address(executor)  # a malformed --executor fails before anything runs
    out.mkdir(parents=True, exist_ok=True)
    trials = expand(sw)
    rows = finished(out)
    todo = [t for t in trials if t.ident not in rows]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    failed, ran = 0, 0
    if not quiet:
        where = f"{jobs} at once" if executor == "local" else f"on {executor}"
        print(f"{sw.name}: {len(trials)} trials, {len(trials) - len(todo)} already done, {sw.mode} mode, "
              f"{where}", file=sys.stderr)
    bar = None if quiet else Progress(len(trials), "trials", sw.name)
    results = local_pool(sw, todo, out, jobs) if executor == "local" else on_cluster(sw, todo, out, executor)
    try:
        for trial, r, err in results:
            ran += 1
            if r is None:
                failed += 1
                print(f"trial {trial.ident} failed: {err}", file=sys.stderr)
            else:
                rows[trial.ident] = r
            if bar is not None:
                bar.update(len(trials) - len(todo) + ran, f"{failed} failed" if failed else "")
    finally:
        results.close()  # stops the pool or cancels the cluster's tasks, also on Ctrl-C
        if bar is not None:
            bar.close(f"{failed} failed" if failed else "")
        # A pool worker writes its result.json before the parent hears of it: on Ctrl-C
        # the files on disk are the record, so results.csv lists every one of them.
        rows = finished(out) | rows
        report(sw, out, rows)
    return rows


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    cols = list(FRONT) + sorted({k for r in rows for k in r} - set(FRONT))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(rows)


def report(sw: Sweep, out: Path, rows: dict[str, dict[str, Any]]) -> list[analysis.Cell]:
    """results.csv, summary.csv, comparisons.csv, summary.md and the plots, from whatever is finished."""
    # Here, not at the top: every spawned trial worker imports this module, and scipy
    # (swarm.stats, under analysis) costs it ~1.3 s of CPU it never uses.
    from swarm import analysis, expplot

    trials = expand(sw)
    order = {t.ident: i for i, t in enumerate(trials)}
    ordered = sorted((r for r in rows.values() if r["trial"] in order), key=lambda r: order[r["trial"]])
    if not ordered:
        return []
    write_csv(out / "results.csv", ordered)
    found = analysis.cells(sw, rows)
    comps = analysis.comparisons(sw, found)
    keys = [k for k, _ in sw.vary]
    with (out / "summary.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", *keys, *analysis.CELL_HEAD])
        w.writerows([c.scenario, *(v for _, v in c.params), *analysis.cell_row(c)] for c in found)
    with (out / "comparisons.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(analysis.COMPARE_HEAD)
        w.writerows(analysis.compare_row(c) for c in comps)
    effects = analysis.main_effects(sw, found)
    (out / "summary.md").write_text(analysis.summary_md(sw, found, comps, len(trials), effects))
    expplot.plots(sw, out, ordered)
    return found


def _interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def main(sw: Sweep, out: Path, jobs: int | None, executor: str = "local") -> int:
    # Installed explicitly: a process started in the background by a shell without job
    # control inherits SIGINT ignored, and Ctrl-C or a supervisor's SIGTERM must still
    # stop the sweep cleanly, keeping every finished trial.
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        rows = run_sweep(sw, out, jobs, executor=executor)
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
