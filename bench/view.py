"""Live view benchmark: page updates per second and lag, 6 robots and 1000, in headless Chromium.

    nice -n 10 .venv/bin/python bench/view.py [--seconds 8] [--screenshot docs/img/view.png]

6 robots: a real `swarm run` of paper-4 in real time (25 frames/s) with `swarm view`.
1000 robots: synthetic frames of 1000 poses put at 25 Hz on a router (the world cannot
step 1000 robots at 25 Hz here), so the view's cost is what is measured.
The reference, measured in the same run, is the frame rate on the bus; the view is
asked for 20 updates/s. Lag is frames published minus the frame the page shows,
sampled each second: it must not grow. Run by hand; never part of the test suite.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from swarmkit import SCENARIOS, wait_for  # noqa: E402
from test_view import _browser  # noqa: E402

from agents import keys  # noqa: E402
from agents.bus import session_for  # noqa: E402
from agents.config import ZenohConfig  # noqa: E402
from agents.messages import Frame, Pose, Target  # noqa: E402
from swarm.launch import Fleet, free_port, swarm_cmd, wait_port  # noqa: E402


def measure(driver: object, http: int, seconds: float, published: list[int] | None) -> dict[str, float]:
    d = driver
    d.get(f"http://127.0.0.1:{http}/")  # type: ignore[attr-defined]
    wait_for(lambda: d.execute_script("return window.view.snapshot && window.view.snapshot.seq"), 60,  # type: ignore[attr-defined]
             "a first frame on the page")
    js = "return [window.view.updates, window.view.snapshot.seq, window.view.snapshot.robots.length]"
    u0, s0, n = d.execute_script(js)  # type: ignore[attr-defined]
    t0, lags = time.monotonic(), []
    while time.monotonic() - t0 < seconds:
        time.sleep(1.0)
        _, seq, _ = d.execute_script(js)  # type: ignore[attr-defined]
        if published:
            lags.append(published[0] - seq)
    u1, s1, _ = d.execute_script(js)  # type: ignore[attr-defined]
    wall = time.monotonic() - t0
    return {"robots": n, "updates_per_s": (u1 - u0) / wall, "frames_per_s": (s1 - s0) / wall,
            "lag_first": lags[0] if lags else float("nan"), "lag_last": lags[-1] if lags else float("nan"),
            "lag_median": statistics.median(lags) if lags else float("nan")}


def six(seconds: float, shot: Path | None) -> dict[str, float]:
    scenario = SCENARIOS / "paper-4-two-targets-obstacles.toml"
    with tempfile.TemporaryDirectory() as tmp, Fleet(log_dir=Path(tmp) / "logs") as fleet:
        port, http = free_port(), free_port()
        fleet.start("run", swarm_cmd("run", str(scenario), "--out", f"{tmp}/run", "--port", str(port),
                                     "--realtime", "--set", "time_limit=300"))
        wait_port(port)
        fleet.start("view", swarm_cmd("view", "--connect", f"tcp/127.0.0.1:{port}", "--listen",
                                      f"127.0.0.1:{http}", "--scenario", str(scenario)))
        wait_port(http)
        driver = _browser()
        try:
            r = measure(driver, http, seconds, None)
            if shot is not None:
                driver.save_screenshot(str(shot))
        finally:
            driver.quit()
        return r


def thousand(seconds: float) -> dict[str, float]:
    n, rate = 1000, 25.0
    with tempfile.TemporaryDirectory() as tmp, Fleet(log_dir=Path(tmp) / "logs") as fleet:
        port, http = free_port(), free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        fleet.start("router", swarm_cmd("router", "--listen", endpoint))
        wait_port(port)
        fleet.start("view", swarm_cmd("view", "--connect", endpoint, "--listen", f"127.0.0.1:{http}"))
        wait_port(http)
        published, stop = [0], threading.Event()

        def publish() -> None:
            with session_for(ZenohConfig(mode="client", connect=(endpoint,))) as s:
                pub = s.declare_publisher(keys.FRAME)
                k, t0 = 0, time.monotonic()
                while not stop.is_set():
                    t = k / rate
                    poses = tuple(Pose(i, 10 + (i % 40) * 20 + 5 * (1 + (k % 50) / 50), 10 + (i // 40) * 20,
                                       0.1 * k, t) for i in range(n))
                    pub.put(Frame(k, t, poses, (Target(0, 400.0, 250.0, 20.0),)).encode())
                    published[0] = k
                    k += 1
                    stop.wait(max(0.0, t0 + k / rate - time.monotonic()))
                pub.undeclare()

        th = threading.Thread(target=publish)
        th.start()
        driver = _browser()
        try:
            return measure(driver, http, seconds, published)
        finally:
            driver.quit()
            stop.set()
            th.join()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=8.0, help="measuring time per case")
    p.add_argument("--screenshot", type=Path, help="save the 6-robot page here (docs/img/view.png)")
    a = p.parse_args()
    print(f"{'robots':>6} {'bus frames/s':>12} {'page updates/s':>14} {'ratio':>6} {'lag first':>9} "
          f"{'lag last':>8} {'lag median':>10}")
    for r in (six(a.seconds, a.screenshot), thousand(a.seconds)):
        print(f"{r['robots']:>6} {r['frames_per_s']:>12.1f} {r['updates_per_s']:>14.1f} "
              f"{r['updates_per_s'] / min(20.0, r['frames_per_s']):>6.2f} {r['lag_first']:>9.0f} "
              f"{r['lag_last']:>8.0f} {r['lag_median']:>10.0f}")


if __name__ == "__main__":
    main()
