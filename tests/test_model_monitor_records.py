"""The model monitor at the graph's rates (issue 26, item 4): OK on records from the model
the estimator runs (nulls), WARN on records with a hidden effect.

The "measured" records come from tests/hidden_effects.py (the truth plant written
independently of the diagnosis catalogue; 20 um tip noise, 5 um quantisation), the
seeds and the effects drawn at random (master seed below). The filter (hasel_estimation,
base model, its shipped settings but the tip noise, set to the record's 20 um) runs on
every sample at 1 kHz (the sim's sensor rate) or on every other one at 500 Hz (the
driver's DAQ loop); the monitor takes each estimate and is evaluated once per second of
record, as the node's 1 Hz status does.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hidden_effects import generate
from record_cache import cached

from hasel_estimation.config import EstimatorConfig
from hasel_estimation.ekf import HaselEKF
from hasel_estimation.monitor import OK, WARN, InnovationMonitor
from hasel_model import HaselModel, HaselParameters

MODEL = HaselModel(HaselParameters.default(4))
DURATION_S = 20.0
#: the tip noise of hidden_effects.generate (20 um) with its 5 um quantisation
TIP_STD_M = float(np.hypot(2e-5, 5e-6 / np.sqrt(12.0)))
#: first evaluation counted: the filter's start from the first tip (its prior) is over
SETTLED_S = 2.0

_draw = np.random.default_rng(2026)
NULL_SEEDS = [int(s) for s in _draw.integers(1, 2**31, 3)]
#: the effects the monitor saw in at least 7 of 8 random draws at 1 kHz (docs/estimation.md,
#: "The model monitor", has the rates); friction, a tip offset and the lighter tip loads
#: the filter takes into its disturbance state within a few of its standard deviations
DETECTED = ("retention", "leakage", "creep", "amplifier_bandwidth", "slew_limit",
            "sensor_latency", "sensor_averaging")
EFFECT_DRAWS = [(str(k), int(s)) for k, s in zip(_draw.choice(DETECTED, 6),
                                                 _draw.integers(1, 2**31, 6), strict=True)]
#: of the 6 drawn effect records, at least this many must warn (measured per kind at 1 kHz:
#: 7 or 8 of 8 draws; 500 Hz sees less of the slow effects: docs/estimation.md)
MIN_WARNED = 4


def monitor_levels(d, decimate: int = 1) -> list:
    """The monitor's verdicts, once per second of record, on the filter at 1 kHz / decimate."""
    t, u, y = d["t_s"][::decimate], d["voltage_v"][::decimate], d["tip_m"][::decimate]
    dt = float(t[1] - t[0])
    ekf = HaselEKF(MODEL, EstimatorConfig(dt_s=dt, tip_std_m=TIP_STD_M))
    ekf.initialize_from_measurement(float(y[0]), float(u[0]))
    mon = InnovationMonitor()
    per = int(round(1.0 / dt))
    out = []
    for k in range(t.size):
        mon.observe(ekf.step(float(t[k]), float(y[k]), True, float(u[k])))
        if (k + 1) % per == 0:
            v = mon.evaluate()
            if t[k] >= SETTLED_S:
                out.append(v)
    return out


@pytest.mark.parametrize("rate_hz", [1000, 500])
@pytest.mark.parametrize("seed", NULL_SEEDS)
def test_monitor_stays_ok_on_the_model_it_runs(seed, rate_hz):
    d = cached(generate, None, seed=seed, duration_s=DURATION_S)
    verdicts = monitor_levels(d, 1000 // rate_hz)
    assert len(verdicts) >= DURATION_S - SETTLED_S - 1
    bad = [(i, v.message) for i, v in enumerate(verdicts) if v.level != OK]
    assert not bad, bad


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz", [1000, 500])
def test_monitor_warns_on_hidden_effects(rate_hz):
    missed, warned = [], 0
    for kind, seed in EFFECT_DRAWS:
        d = cached(generate, kind, seed=seed, duration_s=DURATION_S)
        verdicts = monitor_levels(d, 1000 // rate_hz)
        hits = [v for v in verdicts if v.level >= WARN]
        assert {f for v in hits for f in v.failed} <= {"nis", "whiteness", "bias", "reacquired",
                                                      "disturbance"}
        if hits:
            warned += 1
        else:
            missed.append((kind, seed, d["effect"]))
    print(f"{rate_hz} Hz: {warned} of {len(EFFECT_DRAWS)} hidden-effect records warned; "
          f"missed {missed}")
    assert warned >= MIN_WARNED, missed
