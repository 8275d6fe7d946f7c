"""Loading a scenario: the msgspec Structs of this tree against the hand validator, in one run.

    nice -n 10 .venv/bin/python bench/config.py [--ref 95a6796] [--rounds 7] [--loads 200]

The reference is `world.scenario.load_scenario` as it was at commit --ref (the
last one with the hand validator, agents/config.py `Table`), taken out of git
into a temporary folder. Rounds alternate between the two trees, each a fresh
process that loads every shipped scenario (scenarios/*.toml, scenarios/bench/*.toml)
--loads times; a round's figure is the median time of one load. The table gives
both medians over rounds and their ratio, so a noisy machine moves both alike.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml")) + sorted((ROOT / "scenarios" / "bench").glob("*.toml"))

# Run inside each tree (its folder first on sys.path): per-scenario median seconds of one load.
PROBE = """
import json, sys, time, statistics
import world.scenario as s
paths, loads = json.loads(sys.argv[1]), int(sys.argv[2])
for p in paths:
    s.load_scenario(p)  # imports, the controller registry's cache
out = {}
for p in paths:
    times = []
    for _ in range(loads):
        t0 = time.perf_counter()
        s.load_scenario(p)
        times.append(time.perf_counter() - t0)
    out[p] = statistics.median(times)
print(json.dumps({"file": s.__file__, "median": statistics.median(out.values())}))
"""


def extract(ref: str, into: Path) -> Path:
    """The packages of commit `ref`, as files under `into`."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "agents", "world"],
                             check=True, capture_output=True).stdout
    tar = into / "ref.tar"
    tar.write_bytes(archive)
    with tarfile.open(tar) as t:
        t.extractall(into, filter="data")
    return into


def probe(tree: Path, loads: int) -> float:
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps([str(p) for p in SCENARIOS]), str(loads)],
                         cwd=tree, check=True, capture_output=True, text=True).stdout
    r = json.loads(out)
    assert Path(r["file"]).is_relative_to(tree), f"{r['file']} is not from {tree}"
    return float(r["median"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="95a6796", help="the commit with the hand validator (default: 95a6796)")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds per tree (default: 7)")
    ap.add_argument("--loads", type=int, default=200, help="loads of each scenario per round (default: 200)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ref = extract(a.ref, Path(tmp))
        hand, typed = [], []
        for _ in range(a.rounds):
            hand.append(probe(ref, a.loads))
            typed.append(probe(ROOT, a.loads))
    h, t = statistics.median(hand), statistics.median(typed)
    print(f"{len(SCENARIOS)} scenarios, {a.rounds} rounds x {a.loads} loads each")
    print("| loader | median ms per load | ratio |")
    print("|---|---|---|")
    print(f"| hand validator ({a.ref}) | {h * 1e3:.3f} | 1.00 |")
    print(f"| msgspec Structs (this tree) | {t * 1e3:.3f} | {t / h:.2f} |")
    ratios = sorted(b / a for a, b in zip(hand, typed, strict=True))
    print(f"paired ratio per round: {ratios[0]:.2f} .. {ratios[-1]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
