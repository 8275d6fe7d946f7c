"""`swarm up` and `swarm down`: one host's share of a site, supervised.

`swarm up SITE.toml` starts this host's router, then the pose source (world or
tracker) and the gateway where the site has them, then one agent per robot of
this host, all as clients of the router (swarm/site.py says which, and how). A
process that dies is restarted after a backoff that doubles with each quick
death (agents.const RESTART_*); every restart is logged to the run dir's
supervise.log. The world ending its run (exit 0) brings the host down: the run
is over, and its summary is printed.

The run dir holds state.json (the supervisor's pid, every child's pid and
restarts, and how to reach the router), logs/ and, with security, the
router's generated config and each process's credentials. `swarm status`
(swarm/status.py) reads it and asks the bus what is alive; `swarm down`
signals the supervisor, which stops its children and removes state.json.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.bus import Stop
from agents.const import PROCESS_STOP_GRACE
from swarm.launch import Fleet, wait_port
from swarm.site import ProcSpec, Site

log = logging.getLogger(__name__)

STATE = "state.json"
CHECKPOINT = "world.ckpt"  # the world's, in the run dir (swarm/site.py passes it)
SUMMARY = Path("world") / "summary.json"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie has exited; only its parent has yet to reap it.
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    return True


def read_state(run_dir: Path) -> dict[str, Any] | None:
    try:
        return dict(json.loads((run_dir / STATE).read_text()))
    except (OSError, ValueError):
        return None


@dataclass
class _Watch:
    spec: ProcSpec
    pid: int = 0
    started: float = 0.0  # monotonic
    restarts: int = 0
    quick_deaths: int = 0
    last_exit: int | None = None
    due: float | None = None  # monotonic time of the pending restart


class Supervisor:
    def __init__(self, site: Site, fleet: Fleet) -> None:
        self.site, self.fleet = site, fleet
        self.watch = {p.name: _Watch(p) for p in (site.router, *site.processes)}

    def start(self, name: str) -> None:
        w = self.watch[name]
        if name in self.fleet.children:
            self.fleet.stop([name])  # already exited: reaps it and closes its log
        child = self.fleet.start(name, list(w.spec.argv), append=True)
        w.pid, w.started, w.due = child.proc.pid, time.monotonic(), None

    def write_state(self) -> None:
        s = self.site
        state = {"supervisor": os.getpid(), "site": str(s.source), "connect": s.connect,
                 "operator": list(s.operator) if s.operator else None, "started": time.time(),
                 "processes": {n: {"pid": w.pid, "restarts": w.restarts, "last_exit": w.last_exit,
                                   "waiting": w.due is not None} for n, w in self.watch.items()}}
        tmp = s.run_dir / (STATE + ".tmp")
        tmp.write_text(json.dumps(state, indent=1))
        os.replace(tmp, s.run_dir / STATE)

    def poll(self) -> bool:
        """Restart what died; False once the run is over."""
        now, changed = time.monotonic(), False
        for name, w in self.watch.items():
            child = self.fleet.children.get(name)
            if w.due is None and child is not None and (rc := child.proc.poll()) is not None:
                if rc == 0 and w.spec.ends_run:
                    log.info("%s finished the run", name)
                    return False
                lived = now - w.started
                w.quick_deaths = 0 if lived >= self.site.backoff.steady_after else w.quick_deaths + 1
                delay = self.site.backoff.delay(w.quick_deaths - 1 if w.quick_deaths else 0)
                w.last_exit, w.due = rc, now + delay
                log.warning("%s (pid %d) exited with %d after %.1f s; restart %d in %.2f s",
                            name, w.pid, rc, lived, w.restarts + 1, delay)
                changed = True
            if w.due is not None and now >= w.due:
                w.restarts += 1
                self.start(name)
                log.warning("%s restarted as pid %d (restart %d)", name, w.pid, w.restarts)
                changed = True
        if changed:
            self.write_state()
        return True


def resume_note(run_dir: Path, fresh: bool) -> str | None:
    """What the operator must be told before an earlier, unfinished run is resumed;
    with `fresh`, its checkpoint and summary are removed instead."""
    ckpt = run_dir / CHECKPOINT
    if not ckpt.exists():
        return None
    if fresh:
        ckpt.unlink()
        (run_dir / SUMMARY).unlink(missing_ok=True)
        return None
    saved = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ckpt.stat().st_mtime))
    return (f"swarm up: resuming the unfinished run in {run_dir} from its checkpoint {ckpt} (saved {saved}); "
            "`swarm up --fresh` starts a new run instead")


def up(site: Site, fresh: bool = False) -> int:
    stop = Stop().install()
    rd = site.run_dir
    rd.mkdir(parents=True, exist_ok=True)
    old = read_state(rd)
    if old is not None and _alive(int(old["supervisor"])):
        print(f"swarm up: already up in {rd} (supervisor pid {old['supervisor']}); swarm down first",
              file=sys.stderr)
        return 1
    note = resume_note(rd, fresh)
    if note:
        print(note, file=sys.stderr)
    handler = logging.FileHandler(rd / "supervise.log")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logging.getLogger().addHandler(handler)
    fleet = Fleet(log_dir=rd / "logs")
    sup = Supervisor(site, fleet)
    code = 0
    try:
        sup.start("router")
        log.info("router pid %d, waiting for %s", sup.watch["router"].pid, site.connect)
        wait_port(site.connect)
        for p in site.processes:
            sup.start(p.name)
        sup.write_state()
        log.info("up: %s", ", ".join(f"{n} pid {w.pid}" for n, w in sup.watch.items()))
        while not stop and sup.poll():
            stop.event.wait(0.05)
        if stop:
            log.info("stopping on request")
        else:
            _print_summary(rd)
    except TimeoutError as exc:
        log.error("%s", exc)
        code = 1
    finally:
        # The router last, so the others can still say goodbye through it.
        fleet.stop([n for n in fleet.children if n != "router"], PROCESS_STOP_GRACE)
        fleet.stop(["router"] if "router" in fleet.children else [], PROCESS_STOP_GRACE)
        (rd / STATE).unlink(missing_ok=True)
        logging.getLogger().removeHandler(handler)
        handler.close()
        log.info("down")
    return code


def _print_summary(run_dir: Path) -> None:
    from swarm.run import describe  # the same lines `swarm run` prints

    try:
        summary = json.loads((run_dir / SUMMARY).read_text())
        print(describe(summary, run_dir / SUMMARY.parent))
    except (OSError, ValueError, KeyError) as exc:
        print(f"swarm up: the run ended but its summary {run_dir / SUMMARY} is unreadable: {exc}",
              file=sys.stderr)


def down(run_dir: Path, timeout: float = 2 * PROCESS_STOP_GRACE + 5.0) -> int:
    state = read_state(run_dir)
    if state is None:
        print(f"swarm down: nothing up in {run_dir} (no {STATE})", file=sys.stderr)
        return 1
    pid = int(state["supervisor"])
    if _alive(pid):
        os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if _alive(pid):
        # The supervisor is stuck: end what it started ourselves.
        for proc in state["processes"].values():
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(int(proc["pid"]), signal.SIGKILL)
        os.kill(pid, signal.SIGKILL)
        (run_dir / STATE).unlink(missing_ok=True)
        print(f"swarm down: supervisor {pid} did not stop; killed it and its children", file=sys.stderr)
        return 1
    print(f"swarm down: stopped {len(state['processes'])} processes")
    return 0


