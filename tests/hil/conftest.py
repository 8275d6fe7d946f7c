"""Fixtures of the hardware-in-the-loop tests: one firmware build per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil import robotsim as rs


@pytest.fixture(scope="session")
def hil_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The harness and robot 0's firmware, built once; runs build the other ids into the same place."""
    out = tmp_path_factory.mktemp("hilbuild")
    try:
        rs.check_toolchain()
        rs.build_harness(out)
        rs.build_robot(out, 0)
    except rs.BuildError as exc:
        pytest.fail(str(exc))
    return out
