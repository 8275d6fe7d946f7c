"""Who may say what: usernames, credentials files and the router's access control.

Every process authenticates to its router with usrpwd. The router's access
control (default deny) then lets each username publish only its own keys:
robot N's agent its command, its liveliness token, its counters and gBest
claims; the pose source the frame; the radios the sensor reports. Everybody
authenticated may read everything. A claim's content is not the router's to
judge: agents check claims against the frames (agents.claims).

The rules are generated from the robot count, so the example deploy/router.json5
and the router that `swarm up` writes into its run dir come from one place:
    python -m swarm.secure --robots 6 --dictionary deploy/credentials.txt > deploy/router.json5
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
from pathlib import Path
from typing import Any

from agents import const, keys
from agents.bus import size_filter
from agents.config import ConfigError

WORLD_USER = "world"
TRACKER_USER = "tracker"
GATEWAY_USER = "gateway"
OPERATOR_USER = "operator"  # swarm status, swarm down and tests: reads only
ROUTER_USER = "router"  # router-to-router links between hosts

ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]
READ_MESSAGES = ["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"]
EVERYTHING = f"{keys.ROOT}/**"


def robot_user(robot: int) -> str:
    return f"robot{robot}"


def read_credentials(path: str | Path) -> dict[str, str]:
    """A zenoh dictionary file: one `user:password` a line."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read credentials: {exc.strerror}") from None
    out = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not user or not password:
            raise ConfigError(f"{p}:{n}: expected user:password")
        out[user] = password
    return out


def password_for(path: str | Path, user: str) -> str:
    creds = read_credentials(path)
    if user not in creds:
        raise ConfigError(f"{path}: no password for user {user!r}")
    return creds[user]


def make_credentials(robots: int) -> str:
    """A fresh dictionary file's text: random passwords for every username of a site."""
    users = [robot_user(i) for i in range(robots)] + [WORLD_USER, TRACKER_USER, GATEWAY_USER, OPERATOR_USER,
                                                    ROUTER_USER]
    return "".join(f"{u}:{secrets.token_urlsafe(18)}\n" for u in users)


def _own(rule_id: str, puts: list[str], token: str, queryables: list[str]) -> list[dict[str, Any]]:
    """What one username may send into the router: its puts, its liveliness token,
    its queryables and their replies."""
    rules = [{"id": f"{rule_id}-put", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
              "key_exprs": puts},
             {"id": f"{rule_id}-token", "messages": ["liveliness_token"], "flows": ["ingress"],
              "permission": "allow", "key_exprs": [token]}]
    if queryables:
        rules.append({"id": f"{rule_id}-answer", "messages": ["declare_queryable", "reply"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": queryables})
    return rules


def access_control(robots: int) -> dict[str, Any]:
    rules: list[dict[str, Any]] = [
        {"id": "deliver", "messages": ALL_MESSAGES, "flows": ["egress"], "permission": "allow",
         "key_exprs": [EVERYTHING]},
        {"id": "read", "messages": READ_MESSAGES, "flows": ["ingress"], "permission": "allow",
         "key_exprs": [EVERYTHING]},
        {"id": "relay", "messages": ALL_MESSAGES, "flows": ["ingress"], "permission": "allow",
         "key_exprs": [EVERYTHING]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "everyone", "usernames": [
        *(robot_user(i) for i in range(robots)), WORLD_USER, TRACKER_USER, GATEWAY_USER, OPERATOR_USER,
        ROUTER_USER]}, {"id": "routers", "usernames": [ROUTER_USER]}]
    policies: list[dict[str, Any]] = [{"id": "everyone", "rules": ["deliver", "read"], "subjects": ["everyone"]},
                                      {"id": "routers", "rules": ["relay"], "subjects": ["routers"]}]

    def own(name: str, user: str, puts: list[str], role: str, ident: int | str) -> None:
        stats = keys.stats_key(role, ident)
        extra = [keys.known_key(int(ident))] if role == keys.ROLE_AGENT else []  # one vote each
        rules.extend(_own(name, [*puts, stats], keys.alive_key(role, ident), [stats, *extra]))
        subjects.append({"id": name, "usernames": [user]})
        policies.append({"id": name, "rules": [r["id"] for r in rules if r["id"].startswith(f"{name}-")],
                         "subjects": [name]})

    for i in range(robots):
        own(robot_user(i), robot_user(i), [keys.cmd_key(i), keys.GBEST_ALL], keys.ROLE_AGENT, i)
    own(WORLD_USER, WORLD_USER, [keys.FRAME, keys.SENSORS_ALL], keys.ROLE_WORLD, 0)
    own(TRACKER_USER, TRACKER_USER, [keys.FRAME], keys.ROLE_TRACKER, 0)
    own(GATEWAY_USER, GATEWAY_USER, [keys.SENSORS_ALL], keys.ROLE_GATEWAY, 0)
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def router_config(robots: int, dictionary_file: str, listen: list[str], connect: list[str] | None = None,
                  tls: dict[str, str] | None = None, peers: list[str] | None = None) -> dict[str, Any]:
    """A router's whole zenoh config. `connect` links it to other routers.

    Both ends of a router link are authenticated. The router that dials logs in
    as the `router` user (password from the same dictionary file), which the
    dialled one's access control lets relay. The dialled router proves itself
    with its TLS certificate: `connect` must be tls/ endpoints, `tls` must give
    the site CA (root_ca_certificate), and only a router whose certificate name
    is in `peers` may relay here. A zenoh id proves nothing: anyone can pick one."""
    auth: dict[str, Any] = {"dictionary_file": dictionary_file}
    acl = access_control(robots)
    if connect:
        plain = [e for e in connect if not e.startswith("tls/")]
        if plain or not peers or not (tls or {}).get("root_ca_certificate"):
            raise ConfigError(f"router connect {plain or connect}: a router that dials another must dial tls/ "
                              "endpoints, trust the site CA and name the certificates it accepts (router.peers); "
                              "see deploy/README.md")
        auth |= {"user": ROUTER_USER, "password": password_for(dictionary_file, ROUTER_USER)}
        acl["subjects"].append({"id": "dialled-routers", "cert_common_names": list(peers or [])})
        acl["policies"].append({"id": "dialled-routers", "rules": ["deliver", "relay"],
                                "subjects": ["dialled-routers"]})
    conf: dict[str, Any] = {
        "mode": "router",
        "listen": {"endpoints": listen},
        "connect": {"endpoints": connect or []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "transport": {
            "auth": {"usrpwd": auth},
            # A peer that stalls its handshake cannot hold the pending-login queue for long,
            # and the queue is deep (issue 14: 100 idle connections locked every login out).
            "unicast": {"accept_timeout": const.ROUTER_ACCEPT_TIMEOUT_MS,
                        "accept_pending": const.ROUTER_ACCEPT_PENDING},
            "link": {"rx": {"max_message_size": const.MAX_MESSAGE_SIZE}},
        },
        # Oversized payloads are dropped, not relayed (agents.bus.size_filter).
        "low_pass_filter": size_filter(),
        "access_control": acl,
    }
    if tls:
        conf["transport"]["link"]["tls"] = {**tls, "verify_name_on_connect": True}
    return conf


HEADER = """\
// A Zenoh router for a six-robot site, with authentication and access control.
// Generated by `python -m swarm.secure --robots 6 --dictionary deploy/credentials.txt`;
// regenerate it (or let `swarm up` write its own) rather than editing the rules by hand.
//
// Run it with:  swarm router --config deploy/router.json5 [--listen tcp/0.0.0.0:7447]
//
// transport.auth.usrpwd.dictionary_file: one `user:password` a line. Usernames are
//   robot0..robotN-1 (one agent each), world, tracker, gateway, operator (read-only:
//   swarm status, swarm down) and router (other routers linking to this one).
//   The example file's passwords are public: make your own with
//   `python -m swarm.secure --robots N --new-credentials > /etc/swarm/credentials.txt`.
// access_control: default deny. Everyone authenticated may subscribe, query and
//   receive anything under swarm/**; each username may put, declare a liveliness
//   token, declare queryables and reply only on its own keys (robotN: swarm/cmd/N,
//   swarm/alive/agent/N, swarm/stats/agent/N and the shared swarm/gbest/*).
// TLS: add `tls/<host>:<port>` to listen.endpoints and a transport.link.tls block
//   (listen_private_key, listen_certificate, root_ca_certificate); see deploy/README.md.
//   A router that dials another does so over tls/ only and lets it relay only if its
//   certificate name is listed (access_control subject "dialled-routers").
// Limits: a handshake must finish within transport.unicast.accept_timeout, and no
//   message above transport.link.rx.max_message_size is taken or relayed.
"""


def render(conf: dict[str, Any]) -> str:
    return HEADER + json.dumps(conf, indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m swarm.secure", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, required=True)
    p.add_argument("--dictionary", default="/etc/swarm/credentials.txt", help="credentials file the router reads")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--new-credentials", action="store_true", help="print a fresh credentials file instead")
    a = p.parse_args(argv)
    if a.new_credentials:
        sys.stdout.write(make_credentials(a.robots))
        return 0
    sys.stdout.write(render(router_config(a.robots, a.dictionary, a.listen or ["tcp/0.0.0.0:7447"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
