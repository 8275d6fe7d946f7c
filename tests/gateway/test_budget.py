"""Link-budget arithmetic: frame sizes, air time, and the 20-robot goal."""

from __future__ import annotations

import pytest

from gateway import budget, relay
from gateway import payload as pl


@pytest.fixture(scope="module")
def sizes() -> budget.Sizes:
    return budget.measure_sizes(30)


def test_measured_sizes_count_escaping(sizes: budget.Sizes):
    # 0x00 TX64: 3 header + 11 frame bytes + 7 payload + checksum = 22 unescaped; escapes only add
    assert 22 <= sizes.command < 24
    assert 7 <= sizes.tx_status < 7.5
    assert 1 + 2 + 11 + pl.STATUS_LEN + 1 <= sizes.report < 30
    # one broadcast of 5 + 2n bytes: 3 + 11 + 5 + 40 + 1 = 60 for 20 robots
    assert 60 <= sizes.packed[20] < 63


def test_air_time():
    assert budget.air_time(100, unicast=False) < budget.air_time(100, unicast=True)
    # 7-byte command: 128 + 192 + (6 + 23 + 7) * 32 + 640 + 192 + 352 us
    assert budget.air_time(7, True) == pytest.approx(2656e-6)


def test_load_grows_with_robots(sizes: budget.Sizes):
    loads = [budget.load(relay.PACKED, n, 38400, 5, sizes).worst()[0] for n in (1, 10, 20, 30)]
    assert loads == sorted(loads)


@pytest.mark.parametrize("baud", [38400, 115200])
def test_packed_serves_twenty_robots_unicast_does_not(sizes: budget.Sizes, baud: int):
    firmware_reports = 1000 / pl.STATUS_PERIOD_MS
    n_packed, _ = budget.max_robots(relay.PACKED, baud, firmware_reports, sizes)
    n_unicast, _ = budget.max_robots(relay.UNICAST, baud, firmware_reports, sizes)
    assert n_packed >= 20 > n_unicast
