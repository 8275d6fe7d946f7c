"""One handler per subcommand of `swarm` (swarm/cli.py): build the config, call main.

Handlers import their process's modules lazily: `swarm status` must not pay
for OpenCV or matplotlib.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from agents.config import ConfigError, ZenohConfig

DEMO_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper-1-one-target.toml"


def zenoh_of(a: argparse.Namespace) -> ZenohConfig:
    password = ""
    if a.user:
        from swarm.secure import password_for

        if a.credentials is None:
            raise ConfigError("--user needs --credentials FILE")
        password = password_for(a.credentials, a.user)
    return ZenohConfig(mode=a.mode, connect=tuple(a.connect), listen=tuple(getattr(a, "zlisten", ())),
                       user=a.user, password=password, root_ca=a.tls_ca, config_file=a.config)


def run(a: argparse.Namespace) -> int:
    from swarm import run as run_mod
    from swarm.overrides import materialise

    scenario = materialise(a.scenario, a.sets, a.out / "scenario.toml")
    return run_mod.main(run_mod.RunConfig(scenario, a.out, a.seed, a.clock, a.port, a.record, a.per_process,
                                          a.in_process, a.hil, a.hil_config, a.hil_build, a.camera))


def experiment(a: argparse.Namespace) -> int:
    from swarm import experiment as ex
    from swarm.overrides import apply
    from swarm.sweep import dump_toml

    path = a.sweep
    if a.sets:
        from agents.config import read_toml

        data = apply(read_toml(path).data, a.sets)
        # The copy lives in --out: its scenario names must still find the files beside the original.
        if isinstance(data.get("scenarios"), list):
            data["scenarios"] = [str((path.parent / n).resolve()) if isinstance(n, str) else n
                                 for n in data["scenarios"]]
        folder = a.out or Path(tempfile.mkdtemp(prefix="swarm-plan-"))  # --plan needs no --out
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "sweep.toml"
        path.write_text(f"# {a.sweep} with --set {' --set '.join(a.sets)}\n" + dump_toml(data))
    sw = ex.load_sweep(path, a.mode)
    if a.plan:
        from swarm.plan import plan

        print(plan(sw, a.out, a.pilot, a.detect, a.power, 0.05, a.jobs or os.cpu_count() or 1))
        return 0
    if a.out is None:
        raise ConfigError("swarm experiment: --out is required (unless --plan)")
    return ex.main(sw, a.out, a.jobs, a.executor)


def compare(a: argparse.Namespace) -> int:
    from agents import registry
    from swarm import compare as cm

    if a.from_trials:
        return cm.render_saved(a.from_trials, a.out)
    scenarios = tuple(a.scenarios or ())
    if a.suite is not None:
        try:
            scenarios += cm.suite(a.suite)
        except ValueError as exc:
            raise ConfigError(f"--suite: {exc}") from None
    controllers = tuple(n.strip() for n in a.controllers.split(",") if n.strip())
    for n in controllers:
        try:
            registry.resolve(n)
        except registry.ControllerNotFound as exc:
            raise ConfigError(f"--controllers: {exc}") from None
    return cm.main(cm.CompareConfig(a.seeds, a.out, a.pictures, a.workers, scenarios or cm.PAPER, controllers,
                                    a.first_seed))


def check_controller(a: argparse.Namespace) -> int:
    from agents import contract

    return contract.main(a.controller)


def scenario(a: argparse.Namespace) -> int:
    from swarm.overrides import materialise
    from world.scenario import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        path = materialise(a.file, a.sets, Path(tmp) / a.file.name)
        try:
            sc = load_scenario(path)
        except ConfigError as exc:  # name the user's file, not the temporary copy
            if path == a.file:
                raise
            raise ConfigError(str(exc).replace(str(path), f"{a.file} (with --set)")) from None
    lim, ctl = sc.limits, sc.controller
    moving = sum(bool(t.path) for t in sc.targets)
    print(f"{a.file}: ok: {sc.name}, arena {lim.width:g} x {lim.height:g} cm, {sc.robots} robots, "
          f"{len(sc.targets)} target(s) ({moving} moving), {len(sc.obstacles)} obstacle(s), "
          f"{ctl.name} controller (w {ctl.w:g}, c1 {ctl.c1:g}, c2 {ctl.c2:g}), {sc.clock} clock, "
          f"time limit {sc.time_limit:g} s, seed {sc.seed}")
    return 0


def agent(a: argparse.Namespace) -> int:
    from agents import host
    from agents.config import load_agent_config

    try:
        ids = host.parse_ids(a.ids) if a.ids is not None else [a.id]
    except ValueError as exc:
        raise ConfigError(f"--ids: {exc}") from None
    return host.main([load_agent_config(a.scenario, i, zenoh_of(a), a.seed) for i in ids], a.stay)


def world(a: argparse.Namespace) -> int:
    from world import node as world_node
    from world.scenario import load_scenario

    sc = load_scenario(a.scenario, a.seed, a.clock)
    if a.camera and not a.hil:
        raise ConfigError("--camera runs with --hil")
    if a.hil:
        from hil import world as hil_world
        from hil.config import load_hil_config

        if a.out is None:
            raise ConfigError("--hil needs --out")
        return hil_world.main(hil_world.HilWorldConfig(
            sc, zenoh_of(a), a.out, load_hil_config(a.hil_config, sc.robots), a.hil_build or a.out / "firmware",
            camera=a.camera))
    return world_node.main(world_node.WorldConfig(sc, zenoh_of(a), a.out, a.wait_agents, checkpoint=a.checkpoint,
                                                  allow_missing=a.allow_missing))


def router(a: argparse.Namespace) -> int:
    from swarm import router as router_mod

    if not a.zlisten and not a.config:
        a.zlisten = ["tcp/127.0.0.1:7447"]
    return router_mod.main(zenoh_of(a))


def up(a: argparse.Namespace) -> int:
    from swarm import site, supervise

    return supervise.up(site.load_site(a.site, a.run_dir), a.fresh)


def status(a: argparse.Namespace) -> int:
    from swarm import status as status_mod

    return status_mod.status(a.run_dir, a.json)


def down(a: argparse.Namespace) -> int:
    from swarm import supervise

    return supervise.down(a.run_dir)


def tracker(a: argparse.Namespace) -> int:
    from tracker import calibrate
    from tracker import node as tracker_node

    if a.action == "calibrate":
        board = calibrate.BoardSpec(calibrate.parse_squares(a.squares), a.square_size, a.marker_size,
                                    a.board_dictionary)
        return calibrate.main(calibrate.CalibrateConfig(a.camera, a.calibration, board))
    return tracker_node.main(tracker_node.load_config(a.camera, a.arena, a.calibration, zenoh_of(a), a.dump,
                                                      a.preview, a.video_out, a.pace))


def gateway(a: argparse.Namespace) -> int:
    from gateway import node as gateway_node
    from gateway.config import load_gateway_config

    return gateway_node.main(load_gateway_config(a.robots, a.port, zenoh_of(a)))


def _needs_router(a: argparse.Namespace) -> None:
    if a.mode == "client" and not a.connect and not a.config:
        raise ConfigError("needs --connect ENDPOINT: the router of the run, e.g. tcp/127.0.0.1:7447")


def view(a: argparse.Namespace) -> int:
    from swarm import view as view_mod

    _needs_router(a)
    return view_mod.main(view_mod.ViewConfig(zenoh_of(a), *view_mod.host_port(a.serve), a.scenario, a.rate))


def replay(a: argparse.Namespace) -> int:
    from agents.bus import Stop, session_for
    from swarm import recording

    with session_for(zenoh_of(a)) as s:
        stop = Stop().install()
        sent = recording.replay(s, a.recording, a.speed, stop)
    print(f"replayed {sent} messages from {a.recording}" + (" (interrupted)" if stop else ""))
    return 130 if stop else 0


def plot(a: argparse.Namespace) -> int:
    from swarm import recording

    try:
        made = recording.plot(a.recording, a.out or recording.plot_folder(a.recording), a.scenario)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    print("wrote " + ", ".join(map(str, made)))
    return 0


def echo(a: argparse.Namespace) -> int:
    from swarm import topics

    _needs_router(a)
    return topics.echo(zenoh_of(a), a.key, a.count)


def hz(a: argparse.Namespace) -> int:
    from swarm import topics

    _needs_router(a)
    return topics.hz(zenoh_of(a), a.key, a.count, a.window)
