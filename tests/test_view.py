"""swarm view: the snapshot logic in-process, and the page in a real headless Chromium."""

from __future__ import annotations

import json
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


def test_the_page_in_chromium_shows_every_robot_where_the_frame_put_it(fleet: Fleet, tmp_path: Path) -> None:
    scenario = SCENARIOS / "paper-2-one-target-obstacles.toml"
    port, http = free_port(), free_port()
    rec = tmp_path / "run.mcap"
    # Real time, so the run is still going when the browser is up; stopped with Ctrl-C below.
    fleet.start("run", swarm_cmd("run", str(scenario), "--out", str(tmp_path / "run"), "--port", str(port),
                                 "--record", str(rec), "--realtime", "--set", "time_limit=120"))
    wait_port(port)
    fleet.start("view", swarm_cmd("view", "--connect", f"tcp/127.0.0.1:{port}", "--listen", f"127.0.0.1:{http}",
                                  "--scenario", str(scenario)))
    wait_port(http)
    driver = _browser()
    try:
        driver.get(f"http://127.0.0.1:{http}/")
        got = wait_for(lambda: driver.execute_script(
            "const s = window.view.snapshot;"
            "return s && s.robots.length === 6 && s.seq > 10 && s.counts.alive === 6 ? "
            "{seq: s.seq, drawn: window.view.drawn, n: document.querySelectorAll('#robots li').length,"
            " clock: document.getElementById('clock').textContent,"
            " pixels: window.view.drawn.map(r => [window.view.colour(r.id), [0, 1, 2, 3, 4, 5, 6, 7].map(k =>"
            "   window.view.pixelAt(r.x + 2 * Math.cos(k * Math.PI / 4), r.y + 2 * Math.sin(k * Math.PI / 4)))])}"
            " : null"), 60, "the page to show six live robots")
        assert isinstance(got, dict)
        shot = tmp_path / "view.png"
        assert driver.save_screenshot(str(shot))
        assert shot.stat().st_size > 10_000
    finally:
        driver.quit()
    assert got["n"] == 6 and float(got["clock"]) > 0
    # Each robot's own colour is painted around its centre (2 cm out, inside its 3.5 cm radius;
    # its heading line, its id, a gBest cross or a neighbour may cover a few of the 8 points:
    # a cross made where the robot stands lies on the 4 diagonal ones, and a point beside a
    # black line is the colour a few percent darker, antialiased).
    def ours(px: list[int], colour: list[int]) -> bool:
        return all(0.85 * c - 1 <= p <= c for p, c in zip(px[:3], colour, strict=True))

    for colour, ring in got["pixels"]:
        assert sum(ours(px, colour) for px in ring) >= 4, (colour, ring)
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
