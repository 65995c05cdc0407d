"""hasel-diagnose names a hidden leakage, tip load and friction from the data alone (issue 9).

The kinds tests/test_diagnosis_hidden_effects.py lacked: found in 0/2 (leakage, tip
load) and 1/2 (friction) benchmark draws before the candidate fits got their second
start (the nominal parameters) and the tip load its inertia (docs/diagnosis.md).
The records come from tests/hidden_effects.py (truth plant written independently of
the catalogue, 20 um noise, 5 um quantisation); the CLI sees only a CSV file.

The seeds are random draws (numpy default_rng(2026), two per kind, the draws in
order, none left out); each seed also draws the effect's magnitude in the realistic
range of hidden_effects.EFFECTS. None of these seeds was used while the diagnosis
was being changed. The minimum validation gain is per kind (docs/diagnosis.md,
"Detectable range"): a tip load is mostly absorbed by a stiffer K_b and gains only
~0.04-0.06 pp per gram on these records (0.19-0.30 pp at 5 g, two seeds), so its
minimum is 0.15 pp, above the diagnosis' own smallest bar (0.1 pp, rank.py); leakage
and friction gain >= 1 pp at the weak ends of their ranges, and are asked 0.5 pp.

Issue 15: the draws are made with the truth's base parameters away from the nominal
table (each of K_b, b, L, gamma1, gamma2 a factor in [0.8, 1.2] from
``default_rng(seed + 1)``), ``test_hidden_effect_is_named_base_spread``: the table is the
diagnosis's own start, so a truth at the table tested a start that knows the answer. The
same draws at the table's base ran here too until the spread versions passed; they were
removed as the weaker duplicates, except for the two draws still missed with the spread
(xfail, strict). docs/diagnosis.md ("Polish from both starts") gives the verdicts.
(File renamed from test_hidden_effects_found.py: the diagnosis's tests are test_diagnos*.)
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hasel_model import HaselParameters

sys.path.insert(0, str(Path(__file__).resolve().parent))
from diagnose_cli import worker_args
from hidden_effects import EFFECTS, draw_base, generate
from record_cache import cached

ROOT = Path(__file__).resolve().parents[1]
#: a diagnosis takes 30-60 s on a quiet machine and several minutes on a loaded one
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]
#: minimum validation gain (NRMSE points) the test requires, per kind.
MIN_GAIN_PP = {"leakage": 0.5, "tip_load": 0.15, "friction": 0.5}
#: (kind, seed): default_rng(2026).integers(1 << 30), six draws in this order.
CASES = [("leakage", 914669162), ("leakage", 192129793), ("tip_load", 28365615),
         ("tip_load", 687101529), ("friction", 392428666), ("friction", 501725625)]
DURATION_S = 45.0


def _diagnose(tmp_path, d):
    csv = tmp_path / "measured.csv"
    np.savetxt(csv, np.column_stack([d["t_s"], d["voltage_v"], d["tip_m"]]), delimiter=",",
               header="t_s,voltage_v,tip_m", comments="", fmt="%.10g")
    js = tmp_path / "out.json"
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--report",
                           str(tmp_path / "report"), "--json", str(js), *worker_args()],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(js.read_text())


#: effect parameters that are torques (or make one): the record determines them only relative
#: to K_b. Scaling K_b, b and gamma1^2 by a leaves the tip nearly unchanged (the valley of
#: docs/identification.md), and a torque F must scale with them, so only F / K_b (an angle)
#: is pinned. With the base spread the baseline ends anywhere along the valley (friction
#: 392428666: K_b 4.1x the truth, F_c 2.4x, F_c/K_b 0.59x), so the magnitude is checked as
#: F * K_b_true / K_b_fitted.
_TORQUES = {"friction": ("F_c",), "tip_load": ("m_L",)}


def _check(tmp_path, kind, d, P):
    for k, v in d["effect"].items():            # the draw is inside the documented range
        lo, hi = EFFECTS[kind][k]
        assert lo <= v <= hi
    # the truth stayed out of the base model's straight-configuration trap (docs/model.md),
    # which no smooth model fits; the benchmark reports such draws separately
    assert d["trapped_fraction"] == 0.0
    out = _diagnose(tmp_path, d)
    assert out["cause"] == kind, (d["effect"], out["verdict"])
    assert out["gain_pct_points"] >= MIN_GAIN_PP[kind], (d["effect"], out["gain_pct_points"])
    assert out["fit_extended_pct"] > out["fit_baseline_pct"]
    assert out["residual_white_before"] is False
    fitted = out["candidates"][kind]["params"]
    for k, v in d["effect"].items():            # the fitted magnitude is the hidden one's order
        got = fitted[f"{kind}.{k}"]
        if k in _TORQUES.get(kind, ()):         # ... in the combination the record determines
            got *= float(np.ravel(P.values["K_b"])[0]) / fitted["K_b"]
        assert 0.5 * v <= got <= 2.0 * v, (k, v, got, fitted)


#: missed at +-20 % base spread (measured, docs/diagnosis.md "Polish from both starts").
#: Before the candidate fits were polished from both starts (fit.fit_candidate) all draws
#: but friction 501725625 were missed; now the two tip loads are. 687101529: "ambiguous
#: between sensor_latency and sensor_averaging"; its tip-load fit reaches 99.60 %
#: (estimation) in the 6-evaluation polish, the truth's parameters give 99.78 %. Freeing
#: K_b in the candidate's step 2 names it, but then a chain inertia (outside the
#: catalogue) is named tip_load too, so that was reverted.
#: Tip load 28365615 (8.1 g) sits on the edge: given as a Record in memory it is named
#: (+0.49 pp, 86 % of the residual power, m_L 8.05 g); read back from the CSV this test
#: writes (10 significant digits) the fits take another path and no candidate passes.
_MISSED_WITH_SPREAD = {("tip_load", 687101529), ("tip_load", 28365615)}


@pytest.mark.parametrize("kind,seed", [
    pytest.param(k, s, marks=pytest.mark.xfail(strict=True, reason="a tip load at +-20 % base "
                                               "spread: see docs/diagnosis.md"))
    if (k, s) in _MISSED_WITH_SPREAD else (k, s) for k, s in CASES])
def test_hidden_effect_is_named_base_spread(tmp_path, kind, seed):
    P, _ = draw_base(np.random.default_rng(seed + 1), 0.2)
    _check(tmp_path, kind, cached(generate, kind, seed=seed, duration_s=DURATION_S, P=P), P)


@pytest.mark.parametrize("kind,seed", sorted(_MISSED_WITH_SPREAD))
def test_missed_draw_is_named_at_the_tables_base(tmp_path, kind, seed):
    """A draw missed with the base spread, at the table's base: named. So its miss is the
    spread's, not an effect too small to find. (The other draws ran at the table's base too
    until their spread versions passed; those duplicates were removed.)"""
    _check(tmp_path, kind, cached(generate, kind, seed=seed, duration_s=DURATION_S),
           HaselParameters.default(n=4))
