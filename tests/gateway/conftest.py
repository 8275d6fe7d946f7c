"""Fixtures of the gateway tests; the helpers live in gwkit (a plain module, so test
files import it by a name no other conftest shadows)."""

from gwkit import seen, sim_xbee  # noqa: F401  (fixtures)
