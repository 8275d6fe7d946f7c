"""Figures of a hardware-in-the-loop run for its summary: pure functions of what was logged."""

from __future__ import annotations

import time
from typing import Any

from gateway import payload as pl
from hil.bodies import BodyLog, FirmwareBodies
from hil.config import Dropout, HilConfig, Stall
from world.record import percentiles


def hil(cfg: HilConfig, bodies: FirmwareBodies, status: list[pl.Status | None], radio: dict[str, float],
        counts: dict[str, int], latencies: dict[str, list[float]], gateway: dict[str, float]) -> dict[str, Any]:
    """The summary's `hil` block (docs/hil.md)."""
    resets = bodies.resets()
    return {
        "radio_mode": cfg.mode, "radio": radio, **counts,
        "robots": [robot(st, lg, r) for st, lg, r in zip(status, bodies.log, resets, strict=True)],
        "dropouts": [dropout(d, bodies.log[d.robot]) for d in cfg.dropouts],
        "stalls": [stall(st, bodies.log[st.robot]) for st in cfg.stalls],
        "latency_ms": {k: percentiles(v) for k, v in latencies.items()},
        "cpu": {"firmware_s": round(sum(sim.cpu_seconds() for sim in bodies.sims), 3),
                "world_s": round(time.process_time(), 3)},
        "gateway": gateway,
    }


def robot(st: pl.Status | None, log: BodyLog, resets: int) -> dict[str, Any]:
    """One robot's firmware figures: its own counts of frames it rejected, from its last status."""
    return {
        "frames_rejected": 0 if st is None else st.bad_checksum + st.bad_length + st.bad_type,
        "bad_checksum": 0 if st is None else st.bad_checksum,
        "bad_length": 0 if st is None else st.bad_length,
        "bad_type": 0 if st is None else st.bad_type,
        "watchdog_resets": resets, "stalls_injected": len(log.stalls),
        "reflex_interrupts": log.pin_changes, "frames_in": log.frames_in,
    }


def dropout(d: Dropout, log: BodyLog) -> dict[str, Any]:
    """When the robot's motors stopped after its radio went, and ran again after it came back."""
    stop = next((t for t, still in log.stills if still and t >= d.at), None)
    back = next((t for t, still in log.stills if not still and t >= d.at + d.duration), None)
    return {"robot": d.robot, "at_s": d.at, "for_s": d.duration,
            "stopped_after_s": None if stop is None else round(stop - d.at, 4),
            "moving_again_after_s": None if back is None else round(back - d.at - d.duration, 4)}


def stall(st: Stall, log: BodyLog) -> dict[str, Any]:
    """When a hung robot's motors stopped (its watchdog reset it), and ran again."""
    stop = next((t for t, still in log.stills if still and t >= st.at), None)
    back = next((t for t, still in log.stills if not still and stop is not None and t > stop), None)
    return {"robot": st.robot, "at_s": st.at, "stopped_after_s": None if stop is None else round(stop - st.at, 4),
            "moving_again_after_s": None if back is None else round(back - st.at, 4)}
