"""Fixtures of the firmware tests; the helpers live in fwkit (a plain module, so test
files import it by a name no other conftest shadows)."""

from fwkit import build, sim, sim_id3  # noqa: F401  (fixtures)
