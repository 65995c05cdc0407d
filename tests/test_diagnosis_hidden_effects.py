"""hasel-diagnose names a hidden effect from the data alone, and nothing on a null (issue 9).

The "measured" records come from tests/hidden_effects.py: a truth plant written
independently of the catalogue, magnitudes drawn in realistic ranges from the
seeds, sensor noise 20 um and 5 um quantisation. The CLI sees only a CSV file.
The minimum validation gain is 1 NRMSE point (the effects drawn here move the
tip by 0.1-1 mm against a 20 um noise; rank.py's own bar is 0.3 pp). The
benchmark benchmarks/discovery_rate.py reports the rates over every kind.

Issue 15: the truth's base parameters (K_b, b, L, gamma1, gamma2) are drawn
away from the nominal table, the diagnosis's own start: each a factor in
[0.8, 1.2] drawn from ``default_rng(seed + 1)`` (hidden_effects.draw_base).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from diagnose_cli import worker_args
from hidden_effects import draw_base, generate
from record_cache import cached

from hasel_diagnosis.data import Record

ROOT = Path(__file__).resolve().parents[1]
#: a diagnosis takes 30-60 s on a quiet machine and several minutes on a loaded one
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]
MIN_GAIN_PP = 1.0
#: relative spread of the truth's base parameters around the nominal table.
BASE_SPREAD = 0.2


def _diagnose(tmp_path, kind, seed, duration_s=40.0):
    P, _ = draw_base(np.random.default_rng(seed + 1), BASE_SPREAD)
    d = cached(generate, kind, seed=seed, duration_s=duration_s, P=P)
    csv = tmp_path / "measured.csv"
    Record(d["t_s"], d["voltage_v"], d["tip_m"]).save_csv(csv)
    js = tmp_path / "out.json"
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--report",
                           str(tmp_path / "report"), "--json", str(js), *worker_args()],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return d, json.loads(js.read_text())


#: (kind, seed, record length). The signal-chain seeds are the first random draws of
#: benchmarks/discovery_rate.py (master seed 2024, 45 s records); these kinds were
#: named in 2 of 2 draws there. Leakage, tip load and friction have their own random
#: draws in tests/test_hidden_effects_found.py.
CASES = [("retention", 99152950, 40.0), ("creep", 11, 40.0),
         ("amplifier_bandwidth", 152720248, 45.0), ("slew_limit", 84530898, 45.0),
         ("sensor_latency", 194158091, 45.0)]


@pytest.mark.parametrize("kind,seed,duration_s", CASES)
def test_hidden_effect_is_named(tmp_path, kind, seed, duration_s):
    d, out = _diagnose(tmp_path, kind, seed, duration_s)
    assert out["cause"] == kind, (d["effect"], out["verdict"])
    assert out["gain_pct_points"] >= MIN_GAIN_PP
    assert out["fit_extended_pct"] > out["fit_baseline_pct"]
    assert out["residual_white_before"] is False
    assert out["status"] == "named" and out["misfit_remains"] is False
    for c in out["candidates"].values():
        assert {"fit_validation_pct", "aic", "params"} <= set(c)
    assert (tmp_path / "report" / "report.md").is_file()
    assert (tmp_path / "report" / "residual_before.png").is_file()


def test_null_gives_no_discovery(tmp_path):
    _, out = _diagnose(tmp_path, None, 7)
    assert out["cause"] is None
    assert abs(out["gain_pct_points"]) == 0.0
    assert out["fit_baseline_pct"] > 99.0
    assert out["status"] in ("white", "no_candidate", "unexplained", "ambiguous",
                             "base_parameters")


def test_generator_is_independent_of_the_catalogue():
    src = (ROOT / "tests" / "hidden_effects.py").read_text()
    assert "hasel_diagnosis" not in src.split('"""', 2)[2]
    d0 = generate(None, seed=3, duration_s=8.0)
    d1 = generate("sensor_latency", effect={"delay_s": 0.05}, seed=3, duration_s=8.0)
    k = int(0.05 / 1e-3)
    # the truth's latency is exactly a shift of the true tip
    assert np.allclose(d1["tip_true_m"][k:], d0["tip_true_m"][:-k], atol=1e-9)
