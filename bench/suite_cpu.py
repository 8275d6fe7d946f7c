"""Per-test wall and CPU of the suite, the test's reaped children included.

    PYTHONPATH=bench SUITE_CPU_DIR=/tmp/cpu .venv/bin/python -m pytest -q -n 2 -p suite_cpu
    .venv/bin/python bench/suite_cpu.py /tmp/cpu [--top 30]

A pytest plugin (loaded with `-p suite_cpu`): around each test's whole protocol (setup,
call, teardown) it reads getrusage for the process and its children, so a child's CPU
counts for the test that reaped it (every multi-process test reaps its children in its
teardown; a module fixture's run counts for the module's first test). Each xdist worker
writes its own lines (JSON) to SUITE_CPU_DIR; the report prints the top tests by CPU and
how the workers balance (each worker's first start and last end).
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest


def _cpu() -> float:
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


_failed: set[str] = set()


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.failed:
        _failed.add(report.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    out = os.environ.get("SUITE_CPU_DIR")
    w0, c0 = time.time(), _cpu()
    yield
    if not out:
        return
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    row = {"test": item.nodeid, "worker": worker, "start": w0, "wall": time.time() - w0,
           "cpu": _cpu() - c0, "failed": item.nodeid in _failed}
    Path(out).mkdir(parents=True, exist_ok=True)
    with (Path(out) / f"{worker}.jsonl").open("a") as f:
        f.write(json.dumps(row) + "\n")


def report(out: Path, top: int) -> None:
    rows = [json.loads(line) for p in sorted(out.glob("*.jsonl")) for line in p.open()]
    rows.sort(key=lambda r: -r["cpu"])
    total_cpu = sum(r["cpu"] for r in rows)
    print(f"{len(rows)} tests, {total_cpu:.0f} CPU s in tests (children reaped included)\n")
    print("| test | CPU s | wall s |\n|---|---|---|")
    for r in rows[:top]:
        print(f"| `{r['test']}`{' (failed)' if r.get('failed') else ''} | {r['cpu']:.1f} | {r['wall']:.1f} |")
    t0 = min(r["start"] for r in rows)
    print("\n| worker | tests | CPU s | first start | last end |\n|---|---|---|---|---|")
    for w in sorted({r["worker"] for r in rows}):
        mine = [r for r in rows if r["worker"] == w]
        end = max(r["start"] + r["wall"] for r in mine) - t0
        first = min(r["start"] for r in mine) - t0
        print(f"| {w} | {len(mine)} | {sum(r['cpu'] for r in mine):.0f} | {first:.0f} s | {end:.0f} s |")
    groups: dict[str, float] = {}
    for r in rows:
        f = r["test"].split("::")[0]
        groups[f] = groups.get(f, 0.0) + r["cpu"]
    print("\n| file | CPU s |\n|---|---|")
    for f, c in sorted(groups.items(), key=lambda kv: -kv[1])[:top]:
        print(f"| {f} | {c:.0f} |")


if __name__ == "__main__":
    args = sys.argv[1:]
    n = int(args[args.index("--top") + 1]) if "--top" in args else 30
    report(Path(args[0]), n)
