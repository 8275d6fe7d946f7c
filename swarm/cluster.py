"""Trials on a Dask distributed cluster: `swarm experiment --executor dask://HOST:PORT`.

Why Dask rather than Ray: a trial is one plain Python call of a few seconds, and
Dask distributed is pure Python (one wheel, no daemon of its own to install), its
scheduler and workers start with one command each, and it already re-runs a task
whose worker died (the scheduler reassigns it; `distributed.scheduler.allowed-failures`
deaths, 3 by default, before it gives up on that trial). Ray brings a multi-hundred-MB
runtime with its own object store and raylet for features a sweep does not use.

Each trial is one task. The client sends the trial's finished scenario text, so a
worker needs the package but not the sweep's files; the worker runs it in-process
and returns the summary, and the client writes result.json and results.csv as the
local pool does, so resume and Ctrl-C behave the same.
"""

from __future__ import annotations

import tempfile
import uuid
from collections.abc import Generator
from pathlib import Path
from typing import Any

from agents.config import ConfigError
from swarm.sweep import Trial

SCHEME = "dask://"


def address(executor: str) -> str:
    """dask://HOST:PORT -> the scheduler's tcp address."""
    if not executor.startswith(SCHEME) or not executor[len(SCHEME):]:
        raise ConfigError(f"--executor {executor!r}: expected local or {SCHEME}HOST:PORT")
    return "tcp://" + executor[len(SCHEME):]


def remote_trial(text: str) -> dict[str, Any]:
    """On a worker: one in-process trial from its scenario text; its summary."""
    from world.local import run_local
    from world.scenario import load_scenario

    with tempfile.TemporaryDirectory(prefix="swarm-trial-") as d:
        path = Path(d) / "scenario.toml"
        path.write_text(text)
        return run_local(load_scenario(path))[0]


def stream(executor: str, jobs: list[tuple[Trial, str]], connect_timeout: float = 30.0
           ) -> Generator[tuple[Trial, dict[str, Any] | None, str], None, None]:
    """(trial, summary or None, error text) as trials finish, in any order. Closing the
    generator (Ctrl-C in the caller) cancels what has not run and closes the client."""
    from distributed import Client, as_completed

    try:
        client = Client(address(executor), timeout=connect_timeout, set_as_default=False)
    except OSError as exc:  # distributed raises OSError (TimeoutError among them) for no scheduler
        raise ConfigError(f"--executor {executor}: cannot reach the scheduler: {exc}") from None
    futures = {}
    try:
        for trial, text in jobs:
            # a fresh key per submission: a resumed sweep never meets a cancelled task of its own
            f = client.submit(remote_trial, text, key=f"trial-{trial.folder}-{uuid.uuid4().hex[:8]}", pure=False)
            futures[f.key] = (trial, f)
        for f in as_completed([f for _, f in futures.values()], loop=client.loop):
            trial = futures[f.key][0]
            try:
                yield trial, f.result(), ""
            except Exception as exc:  # the trial raised, or its workers kept dying (KilledWorker)
                yield trial, None, f"{exc.__class__.__name__}: {exc}"
    finally:
        client.cancel([f for _, f in futures.values()], force=True)
        client.close()
