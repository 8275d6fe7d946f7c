"""A Zenoh router hosted in Python (PyPI has no zenohd; a router-mode session is one)."""

from __future__ import annotations

import logging
import re
import sys

import zenoh

from agents.bus import Stop, session_for
from agents.config import ZenohConfig

log = logging.getLogger(__name__)


def reason(exc: zenoh.ZError) -> str:
    """zenoh's error text without the Rust source locations it carries."""
    return re.sub(r" at /\S+\.rs:\d+\.?", "", str(exc)).strip()


def main(cfg: ZenohConfig) -> int:
    stop = Stop().install()
    try:
        with session_for(cfg) as s:
            log.info("router %s listening on %s", s.info.zid(), ", ".join(cfg.listen))
            while not stop:
                stop.event.wait(0.5)
    except zenoh.ZError as exc:  # a port in use, an unreadable certificate: say which, in one line
        print(f"swarm router: {reason(exc)}", file=sys.stderr)
        return 1
    return 0
