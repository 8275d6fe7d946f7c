"""Site files and the run dir, without starting anything: each process's own
credentials, resuming an unfinished run."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from deploykit import write_site

from agents.config import ConfigError
from swarm import secure
from swarm.site import load_site
from swarm.supervise import resume_note


def _flag(argv: tuple[str, ...], name: str) -> str:
    return argv[argv.index(name) + 1]


def test_every_process_gets_only_its_own_credentials(tmp_path):
    site = load_site(write_site(tmp_path))
    full = secure.read_credentials(tmp_path / "credentials.txt")
    users = set()
    for p in site.processes:
        user = _flag(p.argv, "--user")
        path = _flag(p.argv, "--credentials")
        assert secure.read_credentials(path) == {user: full[user]}, f"{p.name} can read others' passwords"
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        users.add(user)
    assert users == {*(secure.robot_user(i) for i in range(6)), secure.WORLD_USER}
    assert site.operator is not None
    assert secure.read_credentials(site.operator[1]) == {"operator": full["operator"]}
    # The router alone reads the whole file, the site's own.
    assert str(tmp_path / "credentials.txt") in (site.run_dir / "router.json5").read_text()


def test_a_site_without_security_passes_no_credentials(tmp_path):
    site = load_site(write_site(tmp_path, secure_=False))
    assert all("--credentials" not in p.argv for p in site.processes)
    assert not (site.run_dir / "credentials").exists()


def test_resuming_an_unfinished_run_is_said_and_fresh_starts_anew(tmp_path):
    assert resume_note(tmp_path, fresh=False) is None
    (tmp_path / "world.ckpt").write_bytes(b"state")
    note = resume_note(tmp_path, fresh=False)
    assert note and "resuming" in note and "--fresh" in note and str(tmp_path / "world.ckpt") in note
    assert (tmp_path / "world.ckpt").exists()
    assert resume_note(tmp_path, fresh=True) is None
    assert not (tmp_path / "world.ckpt").exists()


def test_a_site_whose_scenario_cannot_run_fails_before_anything_starts(tmp_path):
    from swarmkit import SCENARIOS

    text = (SCENARIOS / "paper-2-one-target-obstacles.toml").read_text()
    home = next(line for line in text.splitlines() if line.startswith("home"))
    bad = tmp_path / "bad.toml"
    bad.write_text(text + f"\n[[obstacles]]\nrect = {home.split('=', 1)[1].strip()}\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: obstacles\[\d\]\.rect: .*overlaps the home region"):
        load_site(write_site(tmp_path, scenario=bad))
    assert not (tmp_path / "run").exists(), "files written for a site that cannot run"


HIL_SITE = """name = "hil"
run_dir = "{rd}"
[router]
listen = ["tcp/127.0.0.1:17447"]
[pose]
source = "{src}"
scenario = "{sc}"
arena = "{sc}"
camera = "0"
hil = true
"""


def test_a_hil_site_starts_the_world_with_its_firmware_and_the_gateway_on_its_coordinator(tmp_path):
    sc = Path(__file__).resolve().parents[1] / "scenarios" / "paper-1-one-target.toml"
    f = tmp_path / "site.toml"
    f.write_text(HIL_SITE.format(rd=tmp_path / "run", src="world", sc=sc))
    site = load_site(f)
    procs = {p.name: p.argv for p in site.processes}
    world, gateway = procs["world"], procs["gateway"]
    assert "--hil" in world and "--checkpoint" not in world  # firmware state cannot be resumed
    assert _flag(world, "--hil-build") == str(tmp_path / "run" / "firmware")
    assert _flag(gateway, "--port") == str(tmp_path / "run" / "world" / "ttyXBEE")  # the world's pty
    robots = Path(_flag(gateway, "--robots")).read_text()
    assert robots.count("[[robots]]") == 6 and 'mode = "unicast"' in robots
    f.write_text(HIL_SITE.format(rd=tmp_path / "run", src="tracker", sc=sc))
    with pytest.raises(ConfigError, match="needs the simulated world"):
        load_site(f)


@pytest.mark.parametrize(("edit", "key", "reason"), [
    (("[supervise]", "[supervise]\nbackof_first = 1.0"), "supervise.backof_first", "unknown key"),
    (("backoff_max = 2.0", "backoff_max = -2.0"), "supervise.backoff_max", "must be >= 0.0, got -2.0"),
    (('source = "world"', 'source = "camera"'), "pose.source", "must be one of"),
    (('source = "world"', 'source = "tracker"'), "pose.arena", "is required"),
    (('clock = "lockstep"', "clock = 1"), "pose.clock", "must be a string"),
    (("[supervise]", "[agents]\nids = [0, 6]\n[supervise]"), "agents.ids", "robot 6 is not below the 6 robots"),
    (('connect = []', 'connect = ["tcp/127.0.0.1:1"]'), "router.connect", "must use tls/ endpoints"),
    (('connect = []', 'connect = []\ncertificate = "c.pem"'), "router.private_key", "is required"),
    (("[supervise]", '[gateway]\nport = "loop://"\n[supervise]'), "gateway.robots", "is required"),
])
def test_a_bad_site_file_names_its_key_and_the_reason(tmp_path, edit, key, reason):
    path = write_site(tmp_path)
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as err:
        load_site(path)
    assert str(err.value).startswith(f"{path}: {key}: ") and reason in str(err.value), err.value
