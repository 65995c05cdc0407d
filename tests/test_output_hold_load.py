"""benchmarks/output_hold.py's ``--load`` processes end by themselves, and its share of
the hold with the true tip in band is time-weighted (issue 27)."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def hold():
    spec = importlib.util.spec_from_file_location("output_hold", ROOT / "benchmarks" / "output_hold.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_busy_processes_stop_by_themselves(hold):
    procs = hold.start_load(2, 1.0)
    try:
        assert len(procs) == 2
        for p in procs:                    # bounded: they exit on their own, with 0
            assert p.wait(60) == 0
    finally:
        hold.stop_load(procs)


def test_stop_load_ends_them_early(hold):
    procs = hold.start_load(1, 600.0)
    hold.stop_load(procs)
    assert all(p.poll() is not None for p in procs)


def test_within_pct_is_time_weighted(hold):
    sp = 0.02
    # in band over [0, 1), out of band over [1, 4), in band again from 4 to the end (10)
    samples = [(0.0, sp), (1.0, sp + 1e-3), (4.0, sp - 2e-4)]
    assert math.isclose(hold.within_pct(samples, 0.0, 10.0, sp), 70.0)
    # only the window counts; the last sample holds to its end
    assert math.isclose(hold.within_pct(samples, 1.0, 10.0, sp), 100 * 6 / 9)
    assert math.isclose(hold.within_pct(samples, 0.0, 10.0, sp, tol=2e-3), 100.0)
    assert math.isnan(hold.within_pct([], 0.0, 1.0, sp))
