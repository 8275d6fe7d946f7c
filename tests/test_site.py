"""Site files and the run dir, without starting anything: each process's own
credentials, resuming an unfinished run."""

from __future__ import annotations

import os
import stat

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
