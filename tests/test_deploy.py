"""Deployment over real Zenoh: authentication, access control, `swarm up` supervision
and the faults a site must survive. Each fault test ends in a completed run and a
complete summary. Measured times are printed (pytest -s) and checked loosely."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import pytest
import zenoh
from deploykit import (
    PAPER1,
    SEED,
    Watch,
    make_pki,
    operator,
    secure_router,
    start_up,
    state,
    summary,
    wait_done,
    write_site,
)
from swarmkit import NEAR_TARGET, dump_logs, near_paper_1, wait_for

from agents import keys
from agents.bus import fetch, open_session, session_for
from agents.config import ZenohConfig
from agents.messages import GBest, Stats, WheelCommand
from swarm import secure
from swarm.launch import free_port, host_port, swarm_cmd


def _complete(s: dict, robots: int = 6) -> None:
    # pytest cuts a long dict short: name the figures that say why a run did not finish
    why = {k: s.get(k) for k in ("end", "sim_time_s", "reach_time_s", "lost_agents", "resumed_at_s",
                                 "missed_commands", "collisions", "agents")}
    assert s["all_reached"], why
    assert len(s["reach_time_s"]) == s["robots"] == robots
    assert set(s["dropped_messages"]) == {f"agent/{i}" for i in range(robots)} | {"world/0"}, s["dropped_messages"]


def _secure_router(fleet, tmp_path, robots: int = 3) -> tuple[str, dict[str, str]]:
    return secure_router(fleet, tmp_path, robots)


def test_bad_credentials_fail_loudly_for_clients_and_peers(fleet, tmp_path):
    endpoint, creds = _secure_router(fleet, tmp_path)
    # Each refusal takes its retries (~7 s): the CLI, the client and the peer try at once.
    bad = tmp_path / "bad.txt"
    bad.write_text("robot1:wrong\n")
    cli = fleet.start("agent", swarm_cmd("agent", "--id", "1", "--mode", "client", "--connect", endpoint,
                                         "--user", "robot1", "--credentials", str(bad)))
    took: dict[str, float | None] = {}

    def try_to_open(mode: str) -> None:
        t0 = time.monotonic()
        try:
            open_session(ZenohConfig(mode=mode, connect=(endpoint,), user="robot1", password="wrong")).close()
        except zenoh.ZError:
            took[mode] = time.monotonic() - t0
        else:
            took[mode] = None

    tries = [threading.Thread(target=try_to_open, args=(m,)) for m in ("client", "peer")]
    for t in tries:
        t.start()
    for t in tries:
        t.join(30)
    for mode in ("client", "peer"):
        assert took.get(mode) is not None, f"a {mode} with a bad password opened (or never returned)"
        assert took[mode] < 10, f"a {mode} with a bad password must fail, not hang"
    # And through the CLI: a non-zero exit, promptly.
    assert cli.proc.wait(timeout=30) != 0
    with session_for(ZenohConfig(mode="client", connect=(endpoint,), user="robot1", password=creds["robot1"])):
        pass


def test_robot_credentials_publish_only_that_robots_keys(fleet, tmp_path):
    endpoint, creds = _secure_router(fleet, tmp_path)

    def as_user(user: str) -> ZenohConfig:
        return ZenohConfig(mode="client", connect=(endpoint,), user=user, password=creds[user])

    got: list[str] = []
    with session_for(as_user(secure.WORLD_USER)) as world, session_for(as_user("robot1")) as r1:
        _sub = world.declare_subscriber("swarm/**", lambda s: got.append(str(s.key_expr)))
        tokens: list[str] = []
        _live = world.liveliness().declare_subscriber(keys.ALIVE_ALL, lambda s: tokens.append(str(s.key_expr)))
        # The world's subscription must reach the router before the test puts anything.
        wait_for(lambda: r1.put(keys.cmd_key(1), b"") or got, 10, "the world's subscription")
        got.clear()
        cmd = WheelCommand(1, 1, 0.0, 0.0).encode()
        r1.put(keys.cmd_key(2), cmd)  # someone else's robot: refused
        r1.put(keys.stats_key(keys.ROLE_AGENT, 2), cmd)
        r1.put(keys.FRAME, cmd)
        r1.liveliness().declare_token(keys.alive_key(keys.ROLE_AGENT, 2))
        ok = r1.liveliness().declare_token(keys.alive_key(keys.ROLE_AGENT, 1))
        r1.put(keys.cmd_key(1), cmd)  # its own: delivered
        r1.put(keys.gbest_key(0), GBest(0, 1, 1.0, 1.0, 1.0, 0.0).encode())
        wait_for(lambda: keys.cmd_key(1) in got and keys.gbest_key(0) in got, 5, "robot 1's own puts")
        wait_for(lambda: keys.alive_key(keys.ROLE_AGENT, 1) in tokens, 5, "robot 1's token")
        time.sleep(0.2)  # an absence can only be checked over a window: the refused puts went first
        assert set(got) == {keys.cmd_key(1), keys.gbest_key(0)}, got
        assert tokens == [keys.alive_key(keys.ROLE_AGENT, 1)], tokens
        ok.undeclare()


def _agent_pid(run_dir, robot: int) -> int:
    st = state(run_dir)
    assert st
    return int(st["processes"][f"agent/{robot}"]["pid"])


@contextmanager
def _running_site(fleet, tmp_path, scenario=PAPER1):
    """`swarm up` of a fresh site 4 s into its run: (run dir, frame watch, operator session)."""
    site = write_site(tmp_path, scenario=scenario)
    run_dir = start_up(fleet, site)
    with session_for(operator(site)) as s:
        w = Watch(s)
        wait_for(lambda: w.stamp > 4.0, 60, "4 s simulated")
        yield run_dir, w, s


def test_up_restarts_a_killed_agent_which_rejoins_with_the_gbest(fleet, tmp_path):
    with _running_site(fleet, tmp_path) as (run_dir, w, s):
        key = keys.alive_key(keys.ROLE_AGENT, 2)
        old = _agent_pid(run_dir, 2)
        t0 = time.monotonic()
        os.kill(old, signal.SIGKILL)
        gone = wait_for(lambda: w.first(key, False, t0), 5, "agent 2's token to vanish")
        back = wait_for(lambda: w.first(key, True, t0), 30, "agent 2 restarted")
        print(f"\nagent SIGKILL: detected {1000 * (gone - t0):.0f} ms, rejoined {back - t0:.2f} s")
        assert gone - t0 < 0.5

        def rejoined() -> Stats | None:
            for _, payload in fetch(s, keys.stats_key(keys.ROLE_AGENT, 2), 1.0):
                st = Stats.decode(payload)
                if st.figures.get("generation", 0) >= 2:
                    return st
            return None

        st = wait_for(rejoined, 20, "the restarted agent's stats")
        assert isinstance(st, Stats) and st.figures["gbest_at_join"] >= 1, "restarted blind"
        report = subprocess.run(swarm_cmd("status", "--run-dir", str(run_dir), "--json"), capture_output=True,
                                text=True, timeout=30, check=False)
    assert wait_done(fleet) == 0, dump_logs(fleet)
    status = json.loads(report.stdout) if report.returncode == 0 else {}
    assert status.get("router", {}).get("reachable"), report.stderr
    assert keys.alive_key(keys.ROLE_WORLD, 0) in status["tokens"]
    assert status["processes"]["agent/2"]["restarts"] == 1
    log = (run_dir / "supervise.log").read_text()
    assert "agent/2" in log and "restarted" in log
    s_ = summary(run_dir)
    _complete(s_)
    assert s_["lost_agents"] == [2]
    assert state(run_dir) is None, "swarm up leaves no state behind when the run is over"


@pytest.mark.heavy(33)  # CPU s, children included (bench/suite_cpu.py)
def test_router_killed_and_restarted_mid_run(fleet, tmp_path):
    # After an outage the run goes on from where the outage left it, which depends on when it
    # came: the paper controller then sometimes parks a robot at the area's edge behind one
    # that reached (all_reached failed in a run that recovered). The improved controller
    # picks free spots in the area, so the run's end tests the recovery, not the crowding.
    improved = tmp_path / "paper-1-improved.toml"
    improved.write_text(PAPER1.read_text().replace('name = "paper"', 'name = "improved"', 1))
    assert 'name = "improved"' in improved.read_text()
    with _running_site(fleet, tmp_path, improved) as (run_dir, w, _s):
        st = state(run_dir)
        assert st
        t0 = time.monotonic()
        os.killpg(int(st["processes"]["router"]["pid"]), signal.SIGKILL)
        at = w.stamp
        wait_for(lambda: w.stamp > at + 1.0, 60, "frames again after the router restarted")
        print(f"\nrouter SIGKILL: frames again after {time.monotonic() - t0:.2f} s")
    assert wait_done(fleet) == 0, dump_logs(fleet)
    s_ = summary(run_dir)
    _complete(s_)
    assert s_["lost_agents"] == [], "a router outage is not every robot dying"
    assert len(s_["router_outages"]) >= 1, s_["router_outages"]
    print("outages", s_["router_outages"])


@pytest.mark.heavy(37)  # CPU s, children included (bench/suite_cpu.py)
def test_pose_source_restarted_mid_run(fleet, tmp_path):
    with _running_site(fleet, tmp_path) as (run_dir, w, _s):
        st = state(run_dir)
        assert st
        t0 = time.monotonic()
        os.killpg(int(st["processes"]["world"]["pid"]), signal.SIGKILL)
        key = keys.alive_key(keys.ROLE_WORLD, 0)
        back = wait_for(lambda: w.first(key, True, t0), 30, "the world back")
        n = len(w.frames)
        wait_for(lambda: len(w.frames) > n, 30, "frames from the restarted world")
        print(f"\nworld SIGKILL: token back {back - t0:.2f} s, frames again {w.frames[n][0] - t0:.2f} s")
    assert wait_done(fleet) == 0, dump_logs(fleet)
    s_ = summary(run_dir)
    _complete(s_)
    assert s_["resumed_at_s"], "the restarted world started afresh instead of resuming"
    assert s_["resumed_at_s"][0] > 2.0
    up_out = (fleet.log_dir / "up.log").read_text()
    assert "robots reached" in up_out, f"swarm up did not print the run's summary: {up_out[-500:]}"


# A burst of forged claims after every frame, for as long as the run lasts. Paced by the frames,
# not the wall clock: at 50 claims every 50 ms of wall a loaded machine's slower steps each took
# more of the flood (127 CPU s at load 11, and the run outlived its 120 s), nearly all of it the
# agents checking claims (~0.4 ms each at load 20). 25 a step is the old 1000 a second at 40
# steps a second. The target is nearer home than paper-1's (all reached at 21.4 s simulated
# instead of 28.1, seed 5, in-process), and the claims are at its centre.
FLOOD_PER_FRAME = 25
FLOOD_TARGET = NEAR_TARGET
FLOOD = r"""
import queue, sys, time
from agents import keys
from agents.bus import open_session
from agents.config import ZenohConfig
from agents.messages import GBest
from swarm.secure import password_for
endpoint, creds, seconds, per_frame = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
tx, ty = float(sys.argv[5]), float(sys.argv[6])
s = open_session(ZenohConfig(mode="client", connect=(endpoint,), user="robot5",
                             password=password_for(creds, "robot5")))
frames = queue.SimpleQueue()
try:
    _sub = s.declare_subscriber(keys.FRAME, lambda _sample: frames.put(None))
    end, n = time.monotonic() + seconds, 0
    while time.monotonic() < end:
        try:
            frames.get(timeout=0.5)
        except queue.Empty:
            continue
        for _ in range(per_frame):
            # Consistent fitness at the target's centre, for robots that were never there,
            # at stamps now and in the future.
            s.put(keys.gbest_key(0), GBest(0, n % 6, 0.0, tx, ty, (n % 500) * 0.04, n % 500).encode())
            n += 1
        s.put(keys.cmd_key(0), b"\x00")  # robot 5's credentials: refused by the router
finally:
    s.close()
"""


@pytest.mark.heavy(24)  # CPU s, children included (bench/suite_cpu.py)
def test_a_flood_of_forged_gbest_claims_does_not_stop_the_swarm(fleet, tmp_path):
    site = write_site(tmp_path, scenario=near_paper_1(tmp_path))
    run_dir = start_up(fleet, site)
    st = state(run_dir)
    assert st
    fleet.start("flood", [sys.executable, "-c", FLOOD, st["connect"], str(tmp_path / "credentials.txt"), "600",
                          str(FLOOD_PER_FRAME), *map(str, FLOOD_TARGET)])
    with session_for(operator(site)) as s:
        w = Watch(s)
        wait_for(lambda: w.stamp > 5.0, 60, "5 s simulated")
        refused = {}
        for _, payload in fetch(s, "swarm/stats/agent/*", 1.0):
            m = Stats.decode(payload)
            refused[m.process] = m.figures.get("claims_rejected", 0)
    assert wait_done(fleet) == 0, dump_logs(fleet)
    assert fleet.children["flood"].proc.poll() is None, "the flood ended before the run: " + dump_logs(fleet)
    fleet.stop(["flood"])
    _complete(summary(run_dir))
    assert len(refused) == 6 and all(v > 0 for v in refused.values()), refused


# --- two hosts -------------------------------------------------------------------

def _can_netns() -> bool:
    if os.geteuid() != 0:
        return False
    name = f"swt{os.getpid()}"
    ok = subprocess.run(["ip", "netns", "add", name], capture_output=True, check=False).returncode == 0
    if ok:
        subprocess.run(["ip", "netns", "del", name], capture_output=True, check=False)
    return ok


@pytest.mark.heavy(44)  # CPU s, children included (bench/suite_cpu.py)
def test_two_hosts_each_with_its_router_and_half_the_agents(fleet, tmp_path):
    port = free_port()
    ns: list[str] = []
    creds = tmp_path / "credentials.txt"
    creds.write_text(secure.make_credentials(6))
    try:
        if _can_netns():
            tag = f"{os.getpid() % 10000}"
            ns = [f"swA{tag}", f"swB{tag}"]
            a_ip, b_ip = "10.231.7.1", "10.231.7.2"
            sh = [
                ["ip", "netns", "add", ns[0]], ["ip", "netns", "add", ns[1]],
                ["ip", "link", "add", f"vA{tag}", "type", "veth", "peer", "name", f"vB{tag}"],
                ["ip", "link", "set", f"vA{tag}", "netns", ns[0]], ["ip", "link", "set", f"vB{tag}", "netns", ns[1]],
                ["ip", "-n", ns[0], "addr", "add", f"{a_ip}/24", "dev", f"vA{tag}"],
                ["ip", "-n", ns[1], "addr", "add", f"{b_ip}/24", "dev", f"vB{tag}"],
                ["ip", "-n", ns[0], "link", "set", f"vA{tag}", "up"],
                ["ip", "-n", ns[1], "link", "set", f"vB{tag}", "up"],
                ["ip", "-n", ns[0], "link", "set", "lo", "up"], ["ip", "-n", ns[1], "link", "set", "lo", "up"],
            ]
            for cmd in sh:
                subprocess.run(cmd, check=True, capture_output=True)
            prefixes = [("ip", "netns", "exec", ns[0]), ("ip", "netns", "exec", ns[1])]
            listen_a, listen_b = f"tcp/{a_ip}:{port}", f"tcp/{b_ip}:{port}"
        else:
            prefixes = [(), ()]
            listen_a, listen_b = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{free_port()}"
        # The routers link over TLS: b dials a's tls/ endpoint and trusts only the router
        # whose certificate names it "router-a"; a lets b relay as the `router` user.
        a_ip = host_port(listen_a)[0]
        pki = make_pki(tmp_path / "pki", {"router-a": a_ip})
        tls_a = listen_a.replace("tcp/", "tls/").rsplit(":", 1)[0] + f":{free_port()}"
        site_a = write_site(tmp_path / "a", listen=listen_a, ids=[0, 1, 2], credentials=creds,
                            tls={"listen_tls": tls_a, "certificate": str(pki["router-a.pem"]),
                                 "private_key": str(pki["router-a.key"]), "ca": pki["ca"]})
        site_b = write_site(tmp_path / "b", listen=listen_b, connect=[tls_a], ids=[3, 4, 5], source="none",
                            credentials=creds, tls={"peers": ["router-a"], "ca": pki["ca"]})
        run_a = start_up(fleet, site_a, "up-a", prefixes[0])
        run_b = start_up(fleet, site_b, "up-b", prefixes[1])
        assert wait_done(fleet, "up-a", 120) == 0, dump_logs(fleet)
        down = subprocess.run([*prefixes[1], *swarm_cmd("down", "--run-dir", str(run_b))], capture_output=True,
                              text=True, timeout=60, check=False)
        assert down.returncode == 0, down.stderr
        assert wait_done(fleet, "up-b", 30) == 0
        s_ = summary(run_a)
        _complete(s_)
        assert s_["lost_agents"] == []
        print(f"\ntwo hosts ({'namespaces' if ns else 'loopback'}): all reached by {s_['time_to_all_reached_s']} s "
              f"simulated, {s_['wall_time_s']} s wall, seed {SEED}")
    finally:
        fleet.stop()
        for n in ns:
            subprocess.run(["ip", "netns", "del", n], capture_output=True, check=False)
