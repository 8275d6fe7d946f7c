"""Hardware-in-the-loop benchmark: firmware latencies, and lockstep speed against plain lockstep.

    .venv/bin/python -P bench/hardware_loop.py [--quick] [--sim-s 20]

(-P: not bench/ first on the path, where bench/tracker.py would hide the tracker package that
the --hil --camera row imports.)

1. Latency inside the loop, SIMULATED time, from one firmware body read every 50 us:
   a command frame goes on the air -> the firmware's PWM duty changes (radio latency, air time,
   the frame at 38400 baud on the robot's UART, parsing), unicast (7-byte payload) and packed
   (one broadcast for 6 robots); a sensor pin changes -> its status frame reaches the
   coordinator's host side (reflex interrupt, report at once, UART, air, serial to the host).
2. Wall-clock parts, from a 6-robot --hil run: frame published -> command on the serial line
   (agent step, router, gateway process) and report on the serial line -> on the bus (gateway).
3. Lockstep speed: N robots for --sim-s simulated seconds, --hil against plain lockstep over
   Zenoh in the same run (the reference), with the firmware's and the world's CPU time.
4. --hil --realtime: how many of the world's wall-clock ticks came more than a step late.
Run by hand with `nice`; never part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import tempfile
from pathlib import Path

import numpy as np

from agents import const
from gateway import payload as pl
from hil import robotsim as rs
from hil.bodies import FirmwareBodies
from hil.radio import Radio, RadioConfig
from hil.xbee import from_robot, to_robot
from swarm.run import RunConfig, run
from world.record import percentiles

HERE = Path(__file__).resolve().parent
FINE = 50e-6  # s between motor reads in the latency measurement
SCENARIO = """name = "bench-hil-{n}"
seed = 1
time_limit = {t}
[robots]
count = {n}
home = [0.0, 0.0, 60.0, 50.0]
[[targets]]
x = 190.0
y = 140.0
radius = 1.0
"""


def firmware_latency(build: Path, samples: int) -> dict[str, dict[str, float] | None]:
    elf = rs.build_robot(build, 0)
    body = FirmwareBodies([rs.RobotSim(rs.build_harness(build), elf)], [0], FINE)
    radio = Radio(RadioConfig(), 1)
    rng = random.Random(3)
    state = np.array([[100.0, 75.0, 0.0]])
    out: dict[str, list[float]] = {"unicast": [], "packed": [], "sensor": []}
    step = const.SAMPLE_TIME
    try:
        for k in range(samples):
            t = body.t
            mode = "unicast" if k % 2 else "packed"
            left = rng.choice([-1, 1]) * rng.randrange(20, 94)
            if mode == "unicast":
                rf = pl.Command(k + 1, left, -left).encode()
                at = radio.unicast(t, len(rf))
            else:
                rf = pl.PackedCommand(k + 1, 0, ((left // 2, -left // 2),) + ((10, 10),) * 5).encode()
                at = radio.broadcast(t, len(rf), [True])[0]
            assert at is not None
            want = pl.mm_s_to_duty(left if mode == "unicast" else left // 2)
            body.deliver(0, at, to_robot(rf))
            marks: list[tuple[float, rs.Motors]] = []
            for _ in range(int(step / FINE)):
                state, _ = body.drive(state, np.array([0]), FINE)
                m = body.motors[0]
                assert m is not None
                marks.append((body.t - FINE, m))
            changed = next((tm for tm, m in marks if m.left_duty == want), None)
            if changed is not None:
                out[mode].append(changed - t)
            # A sensor edge now: the reflex and an immediate status report.
            bits = const.SENSOR_FRONT if k % 4 == 0 else 0
            t_pin = body.t
            body.take_outbox()
            for _ in range(int(step / FINE)):
                state, _ = body.drive(state, np.array([bits]), FINE)
            sent = [(ts, f) for ts, _, f in body.take_outbox()
                    if pl.Status.decode(from_robot(f)).sensors == bits]
            if sent and k % 2 == 0:
                ts, f = sent[0]
                up = radio.unicast(ts, pl.STATUS_LEN)
                assert up is not None
                out["sensor"].append(up + radio.serial_time(len(f) + 3) - t_pin)
    finally:
        body.close()
    return {k: percentiles(v) for k, v in out.items()}


def one(n: int, sim_s: float, hil: bool, mode: str, build: Path, camera: bool = False,
        clock: str = "lockstep") -> dict:
    with tempfile.TemporaryDirectory() as d:
        sc = Path(d) / "sc.toml"
        sc.write_text(SCENARIO.format(n=n, t=sim_s))
        cfg = Path(d) / "hil.toml"
        cfg.write_text(f'[radio]\nmode = "{mode}"\n')
        return run(RunConfig(sc, Path(d) / "out", clock=clock, hil=hil, hil_config=cfg if hil else None,
                             hil_build=build, camera=camera))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="6 robots only, fewer latency samples")
    p.add_argument("--sim-s", type=float, default=20.0, help="simulated seconds per speed run")
    p.add_argument("--realtime-sizes", type=lambda v: [int(x) for x in v.split(",")], metavar="N,N,...",
                   help="only the --hil --realtime rows, for these robot counts")
    a = p.parse_args()
    build = HERE.parent / "firmware" / "build-bench"
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    rows: list[dict] = []
    if a.realtime_sizes:
        realtime_rows(a.realtime_sizes, a.sim_s, build, rows)
        print(json.dumps(rows))
        return
    lat = firmware_latency(build, 40 if a.quick else 200)
    print("simulated latency ms:", json.dumps(lat))
    sizes = [6] if a.quick else [2, 4, 6, 8]
    print(f"{'robots':>6} {'run':>12} {'sim s':>6} {'wall s':>7} {'x real':>7} {'ref x real':>10} "
          f"{'hil/ref':>8} {'fw CPU s':>9} {'world CPU s':>11}")
    for n in sizes:
        ref = one(n, a.sim_s, False, "unicast", build)
        for mode in ("unicast", "packed", "camera") if n == 6 else ("unicast",):
            # camera: unicast with the world rendering every step for the real tracker (--hil --camera)
            s = one(n, a.sim_s, True, "unicast" if mode == "camera" else mode, build, camera=mode == "camera")
            cpu = s["hil"]["cpu"]
            ratio = s["speedup"] / ref["speedup"]
            rows.append({"robots": n, "mode": mode, "speedup": s["speedup"], "ref_speedup": ref["speedup"],
                         "cpu": cpu, "latency_ms": s["hil"]["latency_ms"], "radio": s["hil"]["radio"],
                         "tracker": s.get("tracker")})
            print(f"{n:>6} {'hil ' + mode:>12} {s['sim_time_s']:>6.1f} {s['wall_time_s']:>7.1f} "
                  f"{s['speedup']:>7.2f} {ref['speedup']:>10.2f} {ratio:>8.2f} {cpu['firmware_s']:>9.1f} "
                  f"{cpu['world_s']:>11.1f}")
    realtime_rows([6] if a.quick else [2, 4, 6, 8], a.sim_s, build, rows)
    print(json.dumps(rows))


def realtime_rows(sizes: list[int], sim_s: float, build: Path, rows: list[dict]) -> None:
    """--hil --realtime: does the loop keep up with the wall clock? Late ticks (a tick more than
    one step H late) per tick; the firmware's and the world's CPU."""
    print(f"{'robots':>6} {'run':>12} {'ticks':>6} {'late':>6} {'late %':>7} {'wall s':>7} {'fw CPU s':>9} "
          f"{'world CPU s':>11}")
    for n in sizes:
        s = one(n, sim_s, True, "unicast", build, clock="realtime")
        late = s["late_ticks"] / max(1, s["steps"])
        rows.append({"robots": n, "mode": "realtime", "steps": s["steps"], "late_ticks": s["late_ticks"],
                     "wall_s": s["wall_time_s"], "cpu": s["hil"]["cpu"], "radio": s["hil"]["radio"],
                     "superseded": s["hil"]["superseded"]})
        print(f"{n:>6} {'hil realtime':>12} {s['steps']:>6} {s['late_ticks']:>6} {100 * late:>7.1f} "
              f"{s['wall_time_s']:>7.1f} "
              f"{s['hil']['cpu']['firmware_s']:>9.1f} {s['hil']['cpu']['world_s']:>11.1f}")


if __name__ == "__main__":
    main()
