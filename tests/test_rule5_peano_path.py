"""Rule 5 (hasel_diagnosis.rank.settle) decides on the Peano path too (issue 24): a candidate
that passes rules 1-4 is named only when it leaves a white residual and removes at least half
of the structured residual power; the verdict kind comes from rank's status, not its text.

Record: tests/peano_records.py's truth plant with hidden charge retention, read through a
trailing 0.4 s moving average; only ``sensor_averaging`` is offered. It passes rules 1-4 (rank
names it: ``partial``) but leaves a structured residual, so the verdict is "unexplained".
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peano_records import generate

peano = pytest.importorskip("hasel_model.peano")

SEED = 12345
WINDOW = 40          # samples at 100 Hz


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_rule5_unnames_a_candidate_that_leaves_structure():
    from hasel_diagnosis.peano_fit import PeanoData, diagnose_peano
    from hasel_diagnosis.rank import MIN_STRUCTURE_REMOVED

    d = generate("retention", seed=SEED, n_pulses=8)
    y = d["y_m"]
    pad = np.concatenate([np.full(WINDOW - 1, y[0]), y])
    cs = np.concatenate([[0.0], np.cumsum(pad)])
    y = (cs[WINDOW:] - cs[:-WINDOW]) / WINDOW
    n = y.size
    i = np.arange(n)
    split = int(round(2 * n / 3))
    data = PeanoData(float(d["t_s"][1] - d["t_s"][0]), d["voltage_v"], y,
                     (i >= WINDOW) & (i < split), i >= split, "retention behind an average")
    out = diagnose_peano(data, peano.PeanoParameters.published(), candidates=["sensor_averaging"],
                         max_nfev=15)
    s = out["scores"]["sensor_averaging"]
    # rules 1-4 hold: rank named it before rule 5 ...
    assert out["partial"] == "sensor_averaging", out["verdict"]
    assert not out["residual_white_before"] and s["power_reduction"] >= 0.3
    # ... and rule 5 does not: the residual after it is still structured
    assert out["structure_removed"] >= MIN_STRUCTURE_REMOVED      # the whiteness half decides
    assert out["cause"] is None and out["status"] == "unexplained"
    assert out["verdict_kind"] == "unexplained" and out["verdict"].startswith("Unexplained")
    assert out["fit_extended_pct"] == out["fit_baseline_pct"]      # no element adopted
    assert out["results"]["sensor_averaging"].fit_validation_pct > out["fit_baseline_pct"] + 1.0
