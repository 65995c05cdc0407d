"""The diagnosis finds a hidden measurement-chain or retention effect on synthetic
Peano-HASEL records, and names nothing on null records (issue 16, Tests). Since rule 5
applies on the Peano path (issue 24), "finds" is: named, or the leading partial
explanation of a residual it does not make white (never a wrong name), with the fitted
magnitude within x2 of the hidden one.

Records from tests/peano_records.py (a truth plant written independently of
hasel_model and hasel_diagnosis; base k, eps_r, b drawn within +-15 % of the
published stack, never the diagnosis's own start, which is the published set;
effect magnitudes drawn in the generator's realistic ranges). Seeds: numpy
default_rng(1616).integers(1 << 30), drawn in order, one per case, none left out.
Needs the Peano family of hasel_model (branch "model"): skipped without it.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peano_records import EFFECTS, generate
from record_cache import cached

peano = pytest.importorskip("hasel_model.peano")

CASES = [("sensor_averaging", 0), ("sensor_offset", 1), ("retention", 2), (None, 3), (None, 4)]
SEEDS = [int(s) for s in np.random.default_rng(1616).integers(1 << 30, size=len(CASES))]


def _diagnose(d):
    from hasel_diagnosis.peano_fit import PeanoData, diagnose_peano

    n = d["y_m"].size
    i = np.arange(n)
    split = int(round(2 * n / 3))
    data = PeanoData(float(d["t_s"][1] - d["t_s"][0]), d["voltage_v"], d["y_m"], (i >= 60) & (i < split),
                     i >= split, "synthetic", h_s=5e-4)   # the records ring at 8 Hz (FIT_STEP_S)
    return diagnose_peano(data, peano.PeanoParameters.published(), max_nfev=20)


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("kind,case", CASES)
def test_peano_hidden_effect_is_found_and_nothing_else_named(kind, case):
    d = cached(generate, kind, seed=SEEDS[case])
    for k, v in d["effect"].items():
        lo, hi = EFFECTS[kind][k]
        assert lo <= abs(v) <= hi
    out = _diagnose(d)
    if kind is None:
        assert out["cause"] is None, out["verdict"]
        return
    # rule 5 holds on the Peano path too (issue 24): the true cause is named, or, where its
    # fit still leaves a structured residual, it is the leading partial explanation and
    # the verdict names nothing; never another cause
    assert out["cause"] in (kind, None), (d["effect"], out["verdict"])
    if out["cause"] is None:
        assert out["status"] == "unexplained" and out["partial"] == kind, (d["effect"], out)
    assert out["scores"][kind]["gain_pct_points"] > 0, out["scores"][kind]
    fitted = out["results"][kind].params
    for k, v in d["effect"].items():           # the fitted magnitude is the hidden one's order
        assert 0.5 * abs(v) <= abs(fitted[f"{kind}.{k}"]) <= 2.0 * abs(v), (k, v, fitted)
