"""The project's promise in the fast tier (issue 28): ``hasel-diagnose``, run as a user runs
it on a CSV file, names a hidden effect from a short record, and names nothing on a null.

The records come from tests/hidden_effects.py (the truth plant written independently of the
catalogue; 20 um noise, 5 um quantisation, the truth's base parameters drawn within +-20 %
of the nominal table from ``default_rng(seed + 1)``, as in test_diagnosis_hidden_effects.py).
A 10 s record with an amplifier of 3.3 Hz bandwidth (the seed of that file's 45 s case) is
named with a gain of about 11 NRMSE points; a 15 s null's baseline residual is white, so no
candidate is fitted. A few seconds each on 2 cores: not ``slow``. The long records, every
kind and the nulls with spread circuits are the slow tier's
(test_diagnosis_hidden_effects*.py, test_diagnosis_nulls_and_unknowns.py).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from diagnose_cli import worker_args
from hidden_effects import EFFECTS, draw_base, generate
from record_cache import cached, key

ROOT = Path(__file__).resolve().parents[1]
#: the minimum validation gain, NRMSE points (as test_diagnosis_hidden_effects.py).
MIN_GAIN_PP = 1.0


def _diagnose(tmp_path, kind, seed, duration_s, *extra):
    P, _ = draw_base(np.random.default_rng(seed + 1), 0.2)
    d = cached(generate, kind, seed=seed, duration_s=duration_s, P=P)
    csv = tmp_path / "measured.csv"
    np.savetxt(csv, np.column_stack([d["t_s"], d["voltage_v"], d["tip_m"]]), delimiter=",",
               header="t_s,voltage_v,tip_m", comments="", fmt="%.10g")
    js = tmp_path / "out.json"
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--json", str(js),
                           *extra, *worker_args()], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return d, json.loads(js.read_text())


def test_short_record_names_the_hidden_amplifier_bandwidth(tmp_path):
    kind = "amplifier_bandwidth"
    d, out = _diagnose(tmp_path, kind, 152720248, 10.0, "--report", str(tmp_path / "report"))
    lo, hi = EFFECTS[kind]["f_c_hz"]
    assert lo <= d["effect"]["f_c_hz"] <= hi                 # a realistic amplifier
    assert out["residual_white_before"] is False
    assert out["cause"] == kind and out["status"] == "named", (d["effect"], out["verdict"])
    assert out["gain_pct_points"] >= MIN_GAIN_PP
    assert out["fit_extended_pct"] > out["fit_baseline_pct"]
    assert out["misfit_remains"] is False
    got = out["candidates"][kind]["params"][f"{kind}.f_c_hz"]
    assert 0.5 * d["effect"]["f_c_hz"] <= got <= 2.0 * d["effect"]["f_c_hz"], (d["effect"], got)
    assert (tmp_path / "report" / "report.md").is_file()


def test_short_null_names_nothing(tmp_path):
    d, out = _diagnose(tmp_path, None, 7, 15.0)
    assert d["effect"] == {}
    assert out["cause"] is None, out["verdict"]
    assert out["gain_pct_points"] == 0.0
    assert out["fit_baseline_pct"] > 95.0                     # the base model explains it
    assert out["status"] in ("white", "no_candidate", "unexplained", "ambiguous",
                             "base_parameters")


@pytest.mark.parametrize("kind", [None, "amplifier_bandwidth"])
def test_short_records_are_what_the_generator_makes(kind):
    """The short records are plain draws of the project's generator: the same seed gives
    the same record (so the tests above are reproducible), and it stays outside the trap."""
    a = generate(kind, seed=11, duration_s=3.0)
    b = generate(kind, seed=11, duration_s=3.0)
    assert np.array_equal(a["tip_m"], b["tip_m"]) and a["trapped_fraction"] == 0.0


def test_cached_record_is_the_generated_one(tmp_path, monkeypatch):
    """tests/record_cache.py returns what the generator makes, keyed by every argument."""
    import record_cache

    monkeypatch.setenv(record_cache.ENV, str(tmp_path))
    P, _ = draw_base(np.random.default_rng(4), 0.2)
    fresh = generate("creep", seed=5, duration_s=3.0, P=P)
    first = cached(generate, "creep", seed=5, duration_s=3.0, P=P)     # made and stored
    again = cached(generate, "creep", seed=5, duration_s=3.0, P=P)     # read back
    assert len(list(tmp_path.glob("*.pkl"))) == 1
    for d in (first, again):
        assert d["effect"] == fresh["effect"] and d["kind"] == fresh["kind"]
        for k in ("t_s", "voltage_v", "tip_m", "tip_true_m"):
            assert np.array_equal(d[k], fresh[k])
    k0 = key(generate, "creep", seed=5, duration_s=3.0, P=P)
    assert key(generate, "creep", seed=6, duration_s=3.0, P=P) != k0
    assert key(generate, "creep", seed=5, duration_s=3.0, P=P.replace(K_b=P.K_b * 1.01)) != k0
    assert key(generate, "creep", seed=5, duration_s=3.0) != k0
