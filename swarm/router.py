"""A Zenoh router hosted in Python (PyPI has no zenohd; a router-mode session is one)."""

from __future__ import annotations

import logging

from agents.bus import Stop, session_for
from agents.config import ZenohConfig

log = logging.getLogger(__name__)


def main(cfg: ZenohConfig) -> int:
    stop = Stop().install()
    with session_for(cfg) as s:
        log.info("router %s listening on %s", s.info.zid(), ", ".join(cfg.listen))
        while not stop:
            stop.event.wait(0.5)
    return 0
