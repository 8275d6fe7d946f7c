"""Radio link budget: robots served at 25 Hz per mode and baud (docs/benchmarks.md, "Radio link budget").

    .venv/bin/python bench/link_budget.py [--robots 60] [--markdown]

Frame sizes are measured by building frames with the gateway's own code and
digi-xbee (escaping included); the rest is gateway.budget's arithmetic.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents import const
from gateway import budget, relay
from gateway import payload as pl

BAUDS = (38400, 115200)
REPORT_RATES = (1000 / pl.STATUS_PERIOD_MS, 1 / const.SAMPLE_TIME)  # Hz: firmware's 5 Hz, paper's 25 Hz


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=60, help="largest fleet tried")
    p.add_argument("--markdown", action="store_true", help="print the docs/benchmarks.md table")
    a = p.parse_args(argv)
    sizes = budget.measure_sizes(a.robots)
    print(f"measured mean frame bytes on the serial line (escaped): command {sizes.command:.2f}, "
          f"tx status {sizes.tx_status:.2f}, report {sizes.report:.2f}, "
          f"packed broadcast for 20 robots {sizes.packed[min(20, a.robots)]:.2f}")
    rows = []
    for mode in (relay.UNICAST, relay.PACKED):
        for baud in BAUDS:
            for hz in REPORT_RATES:
                n, limit = budget.max_robots(mode, baud, hz, sizes)
                ld = budget.load(mode, min(20, a.robots), baud, hz, sizes)
                rows.append((mode, baud, hz, n, limit, ld))
    if a.markdown:
        print("| mode | baud | reports/robot | robots at 25 Hz | runs out first | load at 20 robots "
              "(serial down / up / air / robot UART) |")
        print("|---|---|---|---|---|---|")
        for mode, baud, hz, n, limit, ld in rows:
            print(f"| {mode} | {baud} | {hz:.0f} Hz | **{n}** | {limit} | "
                  f"{ld.serial_down:.0%} / {ld.serial_up:.0%} / {ld.air:.0%} / {ld.robot_uart:.0%} |")
    else:
        for mode, baud, hz, n, limit, ld in rows:
            print(f"{mode:8s} {baud:6d} baud, reports {hz:4.0f} Hz: {n:3d} robots (then {limit}); at 20: "
                  f"down {ld.serial_down:.0%} up {ld.serial_up:.0%} air {ld.air:.0%} robot {ld.robot_uart:.0%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
