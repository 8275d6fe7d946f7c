"""The Zenoh key space, defined once. No other module spells a key.

    swarm/frame               pose source -> all   every robot's pose and the target areas, one camera frame
    swarm/sensors/<robot>     robot body  -> agent left/front/right bits, reflex flag, last command applied
    swarm/cmd/<robot>         agent       -> body  wheel speeds with a sequence number
    swarm/gbest/<target>      agent      <-> agent a claim of a best position for a target (put)
    swarm/known/<robot>       agent       -> joiner the gBest that robot's agent holds (queryable, one vote)
    swarm/end                 world       -> all   the run is over (agents and `swarm run` then exit)
    swarm/camera              world       -> tracker a rendered overhead image, one a step (--hil --camera)
    swarm/stats/<process>     any process -> all   dropped-message counters (put + queryable)
    swarm/alive/<role>/<id>   liveliness tokens: agent/<robot>, world/0, tracker/0, gateway/0
"""

from __future__ import annotations

from typing import Final

ROOT: Final = "swarm"

FRAME: Final = f"{ROOT}/frame"
SENSORS_ALL: Final = f"{ROOT}/sensors/*"
CMD_ALL: Final = f"{ROOT}/cmd/*"
GBEST_ALL: Final = f"{ROOT}/gbest/*"
KNOWN_ALL: Final = f"{ROOT}/known/*"
END: Final = f"{ROOT}/end"
CAMERA: Final = f"{ROOT}/camera"
STATS_ALL: Final = f"{ROOT}/stats/**"
ALIVE_ALL: Final = f"{ROOT}/alive/**"
ALIVE_AGENTS: Final = f"{ROOT}/alive/agent/*"

ROLE_AGENT: Final = "agent"
ROLE_WORLD: Final = "world"
ROLE_TRACKER: Final = "tracker"
ROLE_GATEWAY: Final = "gateway"


def sensors_key(robot: int) -> str:
    return f"{ROOT}/sensors/{robot}"


def cmd_key(robot: int) -> str:
    return f"{ROOT}/cmd/{robot}"


def gbest_key(target: int) -> str:
    return f"{ROOT}/gbest/{target}"


def known_key(robot: int) -> str:
    return f"{ROOT}/known/{robot}"


def stats_key(role: str, ident: int | str) -> str:
    return f"{ROOT}/stats/{role}/{ident}"


def alive_key(role: str, ident: int | str) -> str:
    return f"{ROOT}/alive/{role}/{ident}"


def last_int(key: str) -> int:
    """The trailing integer of a per-robot or per-target key; ValueError otherwise."""
    tail = key.rsplit("/", 1)[-1]
    if not tail.isdigit():
        raise ValueError(f"key {key!r} does not end in an id")
    return int(tail)


def stats_process(key: str) -> str:
    """`role/id` of a stats key: who sent it, as far as the router's access control
    vouches (a payload's own name is whatever the sender wrote)."""
    return key.removeprefix(f"{ROOT}/stats/")


def alive_role_id(key: str) -> tuple[str, str]:
    """(role, id) of a liveliness key."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[1] != "alive":
        raise ValueError(f"not a liveliness key: {key!r}")
    return parts[2], parts[3]
