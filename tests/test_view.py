"""swarm view: the snapshot logic in-process, and the page in a real headless Chromium."""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import urllib.request
from pathlib import Path

import pytest
from swarmkit import SCENARIOS, dump_logs, wait_for

from agents import keys
from agents.messages import Frame, GBest, Pose, Stats, Target
from swarm import recording
from swarm.launch import Fleet, free_port, swarm_cmd, wait_port
from swarm.viewstate import TRAIL_POINTS, Static, ViewState
from world.scenario import load_scenario

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
BROWSER_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1280,800")


def frame(seq: int, n: int, t: float = 0.0) -> bytes:
    poses = tuple(Pose(i, 10.0 + i + seq, 20.0 + i, 0.5, t) for i in range(n))
    return Frame(seq, t, poses, (Target(0, 150.0, 100.0, 20.0),)).encode()


def test_snapshot_has_every_robot_at_its_latest_pose_and_the_best_claim() -> None:
    sc = load_scenario(SCENARIOS / "paper-5-moving-target.toml")
    st = ViewState(Static.of(sc))
    st.on_alive(keys.alive_key(keys.ROLE_AGENT, 0), True)
    st.on_alive(keys.alive_key(keys.ROLE_AGENT, 1), True)
    st.on_alive(keys.alive_key(keys.ROLE_AGENT, 1), False)
    st.on_frame(frame(1, 6))
    st.on_frame(frame(2, 6, 0.04))  # only the latest frame is drawn
    st.on_gbest(keys.gbest_key(0), GBest(0, 3, 12.0, 140.0, 95.0, 0.04, 1).encode())
    st.on_gbest(keys.gbest_key(0), GBest(0, 4, 30.0, 120.0, 95.0, 0.04, 1).encode())  # worse: ignored
    st.on_gbest(keys.gbest_key(0), b"\x00junk")
    st.on_stats(keys.stats_key(keys.ROLE_WORLD, 0), Stats("world/0", {"swarm/cmd/9": 2}, {"steps": 5}).encode())
    s = st.snapshot()
    assert s["seq"] == 2 and s["t"] == 0.04
    assert [(r["id"], r["x"], r["y"]) for r in s["robots"]] == [(i, 12.0 + i, 20.0 + i) for i in range(6)]
    assert s["robots"][0]["trail"] == [(12.0, 20.0)]  # frames between page updates are skipped
    assert s["gbest"] == [{"target": 0, "robot": 3, "fitness": 12.0, "x": 140.0, "y": 95.0}]
    assert s["counts"] == {"robots": 6, "reached": 0, "alive": 1, "lost": 1}
    assert s["arena"]["obstacles"] == [] and s["arena"]["home"] == (0.0, 0.0, 50.0, 40.0)
    assert s["targets"][0]["path"][0] == (150.0, 105.0) and len(s["targets"][0]["path"]) == 4
    assert s["health"][0]["process"] == "world/0" and s["health"][0]["dropped"] == 2
    assert s["view_dropped"] == 1
    assert 0 <= s["quiet_s"] < 60
    json.dumps(s)  # what the page is sent


def test_trails_are_decimated_so_a_thousand_robots_stay_bounded() -> None:
    st = ViewState()
    for k in range(50):
        st.on_frame(frame(k, 1000))
        s = st.snapshot()
    points = sum(len(r["trail"]) for r in s["robots"])
    assert len(s["robots"]) == 1000
    assert points <= max(TRAIL_POINTS, 3 * 1000)
    assert s["arena"]["width"] > 1000  # no scenario: the extent of what was seen


def test_a_new_run_restarts_the_trails() -> None:
    st = ViewState()
    for k in (5, 6, 7):
        st.on_frame(frame(k, 2))
        st.snapshot()
    st.on_frame(frame(0, 2))
    assert len(st.snapshot()["robots"][0]["trail"]) == 1


def _browser():  # -> selenium webdriver
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not shutil.which(p)]
    if missing:
        pytest.fail(f"the browser test needs {', '.join(missing)}: run `make toolchain` "
                    "(or: apt-get install -y chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in BROWSER_FLAGS:
        opts.add_argument(f)
    return webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))


# In the page, in one go (so of one drawn frame): what it drew and the pixels on a ring 2 cm
# around each robot's centre, inside its 3.5 cm radius, with what else it drew over the discs.
RING_JS = """
const s = window.view.snapshot, v = window.view;
if (!(s && s.robots.length === 6 && s.seq > 10 && s.counts.alive === 6)) return null;
const ctx = document.getElementById("arena").getContext("2d");
ctx.font = "11px system-ui";
const [x0] = v.toCanvas(0, 0), [x1] = v.toCanvas(1, 0);
return {seq: s.seq, drawn: v.drawn, n: document.querySelectorAll("#robots li").length,
  clock: document.getElementById("clock").textContent, rr: s.arena.robot_radius * (x1 - x0),
  colours: Object.fromEntries(v.drawn.map(r => [r.id, v.colour(r.id)])),
  crosses: s.gbest.map(g => [...v.toCanvas(g.x, g.y), ctx.measureText("gBest T" + g.target).width]),
  rings: Object.fromEntries(v.drawn.map(r => [r.id, [...Array(16).keys()].map(k => {
    const x = r.x + 2 * Math.cos(k * Math.PI / 8), y = r.y + 2 * Math.sin(k * Math.PI / 8);
    const [cx, cy] = v.toCanvas(x, y);  // pixelAt reads the pixel at the rounded point: its centre
    return [Math.round(cx) + 0.5, Math.round(cy) + 0.5, v.pixelAt(x, y)];
  })]))};
"""
MARGIN = 1.5  # px beyond a stroke's half width that antialiasing can reach


def _to_segment(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def _in_box(p: tuple[float, float], x0: float, y0: float, x1: float, y1: float) -> bool:
    return x0 - MARGIN <= p[0] <= x1 + MARGIN and y0 - MARGIN <= p[1] <= y1 + MARGIN


def _covered(p: tuple[float, float], robot: dict, got: dict) -> bool:
    """Whether the page drew something over point p of robot's disc (view.html's draw)."""
    rr = got["rr"]
    for r in got["drawn"]:
        c = (r["cx"], r["cy"])
        tip = (c[0] + math.cos(r["theta"]) * rr * 1.8, c[1] - math.sin(r["theta"]) * rr * 1.8)
        if _to_segment(p, c, tip) <= 0.6 + MARGIN:  # its heading line, 1.2 px
            return True
        if _in_box(p, c[0] + rr + 2, c[1] - rr - 11, c[0] + rr + 18, c[1] - rr + 3):  # its id
            return True
        if r["id"] != robot["id"] and math.hypot(p[0] - c[0], p[1] - c[1]) <= rr + MARGIN:
            return True
    for gx, gy, width in got["crosses"]:  # gBest: a 12 px cross, 2 px lines, and its label
        if min(_to_segment(p, (gx - 6, gy - 6), (gx + 6, gy + 6)),
               _to_segment(p, (gx + 6, gy - 6), (gx - 6, gy + 6))) <= 1 + MARGIN:
            return True
        if _in_box(p, gx + 7, gy + 1, gx + 7 + width, gy + 15):
            return True
    return False


def _uncovered(robot: dict, got: dict) -> list[list]:
    return [px for px in got["rings"][str(robot["id"])] if not _covered((px[0], px[1]), robot, got)]


def _ours(px: list[int], colour: list[int]) -> bool:
    """The robot's colour, or up to 15 % darker: a point beside a black line is antialiased."""
    return all(0.85 * c - 1 <= p <= c for p, c in zip(px[:3], colour, strict=True))


@pytest.mark.heavy(45)  # CPU s, children included (bench/suite_cpu.py)
def test_the_page_in_chromium_shows_every_robot_where_the_frame_put_it(fleet: Fleet, tmp_path: Path) -> None:
    scenario = SCENARIOS / "paper-2-one-target-obstacles.toml"
    port, http = free_port(), free_port()
    rec = tmp_path / "run.mcap"
    # Real time, so the run is still going when the browser is up; stopped with Ctrl-C below.
    # The six agents in one process: the page is what is tested, not the processes.
    fleet.start("run", swarm_cmd("run", str(scenario), "--out", str(tmp_path / "run"), "--port", str(port),
                                 "--record", str(rec), "--realtime", "--set", "time_limit=120",
                                 "--per-process", "6"))
    wait_port(port)
    fleet.start("view", swarm_cmd("view", "--connect", f"tcp/127.0.0.1:{port}", "--listen", f"127.0.0.1:{http}",
                                  "--scenario", str(scenario)))
    wait_port(http)
    driver = _browser()
    try:
        driver.get(f"http://127.0.0.1:{http}/")
        got = wait_for(lambda: driver.execute_script(RING_JS), 60, "the page to show six live robots")
        assert isinstance(got, dict)
        shot = tmp_path / "view.png"
        assert driver.save_screenshot(str(shot))
        assert shot.stat().st_size > 10_000
    finally:
        driver.quit()
    assert got["n"] == 6 and float(got["clock"]) > 0
    for robot in got["drawn"]:
        free = _uncovered(robot, got)
        # A cross on the robot, the cross's label and its heading line cover up to ~10 of the 16
        # points, a neighbour close by a few more (5 were left in one run at load 20): the check
        # is that every point left has the robot's colour, with enough left to mean something.
        assert len(free) >= 3, (robot["id"], len(free))
        wrong = [px for px in free if not _ours(px[2], got["colours"][str(robot["id"])])]
        assert not wrong, (robot["id"], got["colours"][str(robot["id"])], wrong)
    fleet.signal("run", signal.SIGINT)
    try:
        rc = fleet.children["run"].proc.wait(30)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"swarm run did not stop on SIGINT\n{dump_logs(fleet)}") from None
    assert rc in (0, 130), dump_logs(fleet)  # 0: on a very slow machine every robot reached first
    frames = {f.seq: f for f in recording.frames(rec)}
    shown = frames[got["seq"]]
    assert sorted((r["id"], round(r["x"], 2), round(r["y"], 2)) for r in got["drawn"]) == \
        sorted((p.robot, round(p.x, 2), round(p.y, 2)) for p in shown.poses)


def test_state_json_is_served_while_no_run_is_up(fleet: Fleet) -> None:
    port, http = free_port(), free_port()
    fleet.start("router", swarm_cmd("router", "--listen", f"tcp/127.0.0.1:{port}"))
    wait_port(port)
    fleet.start("view", swarm_cmd("view", "--connect", f"tcp/127.0.0.1:{port}", "--listen", f"127.0.0.1:{http}"))
    wait_port(http)
    body = wait_for(lambda: json.loads(urllib.request.urlopen(f"http://127.0.0.1:{http}/state.json").read()),
                    10, "a first snapshot")
    assert isinstance(body, dict) and body["robots"] == [] and body["seq"] is None
    fleet.signal("view", signal.SIGTERM)
    assert fleet.children["view"].proc.wait(10) == 0
