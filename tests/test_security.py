"""Attacks on a secured router over real Zenoh on loopback (issue 14): handshake
stalling, oversized payloads, a stats reply that names someone else. Each test
fails on a router or process without the fix."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import pytest
import zenoh
from deploykit import as_user, make_pki, secure_router, stalling
from swarmkit import wait_for

from agents import keys
from agents.bus import open_session, session_for, zenoh_config
from agents.config import ConfigError, ZenohConfig
from agents.const import MAX_MESSAGE_SIZE
from agents.messages import Stats
from swarm import secure
from swarm.launch import free_port
from swarm.status import survey

STALLERS = 300  # idle TCP connections; zenoh's default pending-login limit is 100


def test_handshake_stallers_cannot_lock_honest_logins_out(fleet, tmp_path):
    endpoint, creds = secure_router(fleet, tmp_path)
    with stalling(endpoint, STALLERS):
        for user in ("robot1", "robot2", secure.WORLD_USER):  # as a restarted agent would, more than once
            t0 = time.monotonic()
            with session_for(as_user(endpoint, creds, user)) as s:
                assert s.info.routers_zid(), f"{user} opened but has no router"
            print(f"\nlogin as {user} with {STALLERS} stalled connections: {time.monotonic() - t0:.2f} s")


BIG = 3 << 20  # bytes, three times MAX_MESSAGE_SIZE
BIG_PUTS = 5


def _big_received(sub_s: zenoh.Session, pub_s: zenoh.Session, key: str) -> list[int]:
    """Sizes the subscriber gets of BIG_PUTS big payloads, then a small one to end."""
    got: list[int] = []
    _sub = sub_s.declare_subscriber(key, lambda smp: got.append(len(smp.payload.to_bytes())))
    pub = pub_s.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)  # none lost on the way
    wait_for(lambda: pub.put(b"x") or got, 10, "the subscription")
    for _ in range(BIG_PUTS):
        pub.put(b"x" * BIG)
    pub.put(b"end")
    wait_for(lambda: 3 in got, 10, "the small payload sent after the big ones")
    pub.undeclare()
    _sub.undeclare()
    return got


def test_the_router_drops_oversized_payloads(fleet, tmp_path):
    endpoint, creds = secure_router(fleet, tmp_path)
    # The world's session has our filter too: a router that relayed would be caught by the
    # world's own filter, so the subscriber here is a raw session.
    raw = zenoh.Config()
    for k, v in (("mode", '"client"'), ("connect/endpoints", json.dumps([endpoint])),
                 ("scouting/multicast/enabled", "false"), ("transport/auth/usrpwd/user", '"world"'),
                 ("transport/auth/usrpwd/password", json.dumps(creds["world"]))):
        raw.insert_json5(k, v)
    with zenoh.open(raw) as world, session_for(as_user(endpoint, creds, "robot1")) as r1:
        got = _big_received(world, r1, keys.gbest_key(0))
    assert BIG not in got, f"{got.count(BIG)} of {BIG_PUTS} 3 MB payloads relayed on a key robot 1 may publish"


def _bare_router(endpoint: str) -> zenoh.Session:
    """A router with zenoh's defaults (1 GiB messages), not ours."""
    c = zenoh.Config()
    c.insert_json5("mode", '"router"')
    c.insert_json5("listen/endpoints", f'["{endpoint}"]')
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def test_every_process_drops_oversized_payloads_whatever_its_router_allows():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    raw = zenoh.Config()
    raw.insert_json5("mode", '"client"')
    raw.insert_json5("connect/endpoints", f'["{endpoint}"]')
    raw.insert_json5("scouting/multicast/enabled", "false")
    with _bare_router(endpoint), session_for(ZenohConfig(mode="client", connect=(endpoint,))) as mine, \
            zenoh.open(raw) as pub_s:
        got = _big_received(mine, pub_s, keys.FRAME)
    assert BIG not in got, f"{got.count(BIG)} of {BIG_PUTS} 3 MB payloads taken"
    assert MAX_MESSAGE_SIZE > 100_000  # a frame of 1000 robots (~45 KB) still fits


def test_stats_are_filed_under_the_key_the_router_let_them_answer_on(fleet, tmp_path):
    endpoint, creds = secure_router(fleet, tmp_path)
    (tmp_path / "operator.txt").write_text(f"operator:{creds['operator']}\n")
    state = {"connect": endpoint, "operator": ["operator", str(tmp_path / "operator.txt")]}
    lie = Stats("agent/2", {}, {"claims_rejected": 99.0}).encode()
    with session_for(as_user(endpoint, creds, "robot1")) as r1:
        key = keys.stats_key(keys.ROLE_AGENT, 1)
        _q = r1.declare_queryable(key, lambda q: q.reply(key, lie))
        # Until the queryable's declaration has reached the router and it answers.
        bus = wait_for(lambda: (b := survey(state, listen=0.5))["stats"] and b, 10.0, "robot1's stats reply")
        _q.undeclare()
    assert set(bus["stats"]) == {"agent/1"}, bus["stats"]
    assert bus["stats"]["agent/1"]["claims_rejected"] == 99.0


def _delivered(sub_cfg: ZenohConfig | zenoh.Config, pub_cfg: ZenohConfig | zenoh.Config,
               keys_: list[str], timeout: float = 5.0) -> set[str]:
    """Keys a subscriber to swarm/** hears when the publisher puts each of keys_ (the
    last is expected to arrive, the others are tested)."""
    got: set[str] = set()

    def sess(c: ZenohConfig | zenoh.Config) -> zenoh.Session:
        return zenoh.open(c) if isinstance(c, zenoh.Config) else open_session(c)

    with sess(sub_cfg) as sub_s, sess(pub_cfg) as pub_s:
        _sub = sub_s.declare_subscriber("swarm/**", lambda smp: got.add(str(smp.key_expr)))
        deadline = time.monotonic() + timeout
        while keys_[-1] not in got and time.monotonic() < deadline:
            for k in keys_:
                pub_s.put(k, b"\x00")
            time.sleep(0.05)
        time.sleep(0.1)  # the others, had they been let through, went first
        _sub.undeclare()
    return got


def test_clients_log_in_over_tls_trusting_the_site_ca(fleet, tmp_path):
    pki = make_pki(tmp_path / "pki", {"router-a": "127.0.0.1"})
    other = make_pki(tmp_path / "other", {})
    ep = f"tls/127.0.0.1:{free_port()}"
    tls = {"root_ca_certificate": str(pki["ca"]), "listen_certificate": str(pki["router-a.pem"]),
           "listen_private_key": str(pki["router-a.key"])}
    _, creds = secure_router(fleet, tmp_path, listen=[ep], tls=tls)

    def user(name: str, ca: Path) -> ZenohConfig:
        return ZenohConfig(mode="client", connect=(ep,), user=name, password=creds[name], root_ca=str(ca))

    got = _delivered(user(secure.WORLD_USER, pki["ca"]), user("robot1", pki["ca"]), [keys.gbest_key(0)])
    assert keys.gbest_key(0) in got, "nothing arrived over TLS"
    try:
        open_session(user("robot1", other["ca"])).close()
    except zenoh.ZError:
        pass
    else:
        raise AssertionError("a client trusting another CA logged in to the router")


def test_routers_link_over_tls_and_relay_only_for_the_certificate_they_named(fleet, tmp_path):
    pki = make_pki(tmp_path / "pki", {"router-a": "127.0.0.1"})
    creds = tmp_path / "credentials.txt"
    creds.write_text(secure.make_credentials(3))
    a_tls = f"tls/127.0.0.1:{free_port()}"
    tls_a = {"root_ca_certificate": str(pki["ca"]), "listen_certificate": str(pki["router-a.pem"]),
             "listen_private_key": str(pki["router-a.key"])}
    a, pw = secure_router(fleet, tmp_path, name="router-a", listen=[f"tcp/127.0.0.1:{free_port()}", a_tls],
                          tls=tls_a, creds=creds)
    ca_only = {"root_ca_certificate": str(pki["ca"])}
    b, _ = secure_router(fleet, tmp_path, name="router-b", connect=[a_tls], tls=ca_only, peers=["router-a"],
                         creds=creds)
    c, _ = secure_router(fleet, tmp_path, name="router-c", connect=[a_tls], tls=ca_only, peers=["router-x"],
                         creds=creds)
    world_on_a = as_user(a, pw, secure.WORLD_USER)
    assert keys.FRAME in _delivered(as_user(b, pw, secure.OPERATOR_USER), world_on_a, [keys.FRAME], 15), \
        "routers a and b did not link over TLS"
    # c dialled a and a let it in (its router password is right), but a's certificate is
    # not the one c names: c takes nothing from a.
    assert not _delivered(as_user(c, pw, secure.OPERATOR_USER), world_on_a, [keys.FRAME], 3)


def test_a_session_claiming_a_routers_zenoh_id_gets_no_router_rights(fleet, tmp_path):
    pki = make_pki(tmp_path / "pki", {})
    a_tls = f"tls/127.0.0.1:{free_port()}"  # router a is down: its id is free for the taking
    b, pw = secure_router(fleet, tmp_path, connect=[a_tls], tls={"root_ca_certificate": str(pki["ca"])},
                          peers=["router-a"])
    spoof = zenoh_config(as_user(b, pw, "robot1"))
    # The id main derived for the router at a_tls, and trusted with every right.
    spoof.insert_json5("id", json.dumps("5" + hashlib.sha256(a_tls.encode()).hexdigest()[:31]))
    got = _delivered(as_user(b, pw, secure.WORLD_USER), spoof, [keys.cmd_key(2), keys.FRAME, keys.cmd_key(1)])
    assert got == {keys.cmd_key(1)}, got


def test_a_router_that_dials_another_must_authenticate_it(tmp_path):
    creds = tmp_path / "credentials.txt"
    creds.write_text(secure.make_credentials(3))
    for connect, tls, peers in ((["tcp/127.0.0.1:1"], {"root_ca_certificate": "ca.pem"}, ["router-a"]),
                                (["tls/127.0.0.1:1"], None, ["router-a"]),
                                (["tls/127.0.0.1:1"], {"root_ca_certificate": "ca.pem"}, [])):
        with pytest.raises(ConfigError, match="must dial tls/"):
            secure.router_config(3, str(creds), ["tcp/127.0.0.1:2"], connect, tls, peers)
