"""Honest verdicts (unexplained, ambiguous with an experiment, base parameters), the
measurement-chain stages and the separating experiments' signal files (issue 15)."""
import numpy as np
import pytest

from hasel_diagnosis.catalogue import CATALOGUE
from hasel_diagnosis.experiments import EXPERIMENTS, design, experiment_for, load_signal, write_signal
from hasel_diagnosis.rank import MIN_STRUCTURE_REMOVED, rank, settle
from hasel_diagnosis.residuals import diagnose_residual, time_in_plateau, whiteness_sentence


class _F:
    def __init__(self, sse, fit, aic):
        self.sse_val, self.fit_validation_pct, self.aic, self.bic = sse, fit, aic, aic


def _u(t):
    return np.where((t % 4) < 2, 8000.0, -5000.0) * (t > 0.5)


def _diag(extra, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 40, 0.02)
    u = _u(t)
    y_sim = 0.02 * np.abs(u) / 8000
    return diagnose_residual(t, u, y_sim + extra(t, u) + rng.normal(0, 2e-5, t.size), y_sim,
                             noise_rms_m=2e-5)


def test_a_cause_that_leaves_structure_is_unexplained():
    before = _diag(lambda t, u: 1e-3 * np.sign(u) * (1 - np.exp(-(t % 2) / 0.7)))
    still = _diag(lambda t, u: 0.8e-3 * np.sign(u) * (1 - np.exp(-(t % 2) / 0.7)), seed=2)
    clean = _diag(lambda t, u: 0.0 * t, seed=3)
    dec = rank(_F(1.0, 90.0, 0.0), {"a": _F(0.2, 95.0, -100), "b": _F(0.8, 91.0, -50)}, False)
    assert dec["cause"] == "a" and dec["status"] == "named"
    kept = settle(dec, before, clean, "nothing")
    assert kept["cause"] == "a" and not kept["misfit_remains"]
    assert kept["structure_removed"] >= MIN_STRUCTURE_REMOVED
    lost = settle(dec, before, still, "correlates with sign(U)")
    assert lost["cause"] is None and lost["status"] == "unexplained"
    assert lost["partial"] == "a" and lost["misfit_remains"]
    assert "Unexplained" in lost["verdict"] and "sign(U)" in lost["verdict"]


def test_ambiguity_lists_both_and_base_competitor_blocks_a_name():
    b = _F(1.0, 90.0, 0.0)
    tie = rank(b, {"leakage": _F(0.2, 95.0, -100), "retention": _F(0.22, 94.9, -90),
                   "creep": _F(0.9, 90.5, -20)}, False)
    assert tie["cause"] is None and tie["status"] == "ambiguous"
    assert tie["ambiguous_with"] == ["leakage", "retention"]
    assert "Ambiguous between leakage and retention" in tie["verdict"]
    circuit = rank(b, {"retention": _F(0.2, 95.0, -100), "creep": _F(0.9, 90.5, -20)}, False,
                   competitor=_F(0.22, 94.9, -90))
    assert circuit["cause"] is None and circuit["status"] == "base_parameters"
    named = rank(b, {"retention": _F(0.2, 95.0, -100), "creep": _F(0.9, 90.5, -20)}, False,
                 competitor=_F(0.9, 91.0, -10))
    assert named["cause"] == "retention"


@pytest.mark.parametrize("a,b,expected", [
    ("leakage", "retention", "long_hold_reversal"),
    ("creep", "retention", "long_hold_reversal"),
    ("sensor_latency", "amplifier_bandwidth", "high_rate_chirp"),
    ("sensor_averaging", "sensor_latency", "high_rate_chirp"),
    ("slew_limit", "amplifier_bandwidth", "amplitude_step_train"),
    ("creep", "friction", "amplitude_step_train")])
def test_experiment_for_close_pairs(a, b, expected):
    assert experiment_for(a, b) == expected == experiment_for(b, a)


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_signal_file_roundtrip_and_limits(tmp_path, name):
    t, v = design(name)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert v[0] == 0.0 and v[-1] == 0.0 and np.max(np.abs(v)) <= 10e3
    p = write_signal(tmp_path / f"{name}.csv", name, why="test")
    assert p.read_text().startswith("# hasel experiment")
    sig = load_signal(p)
    mid = 0.5 * (t[1:] + t[:-1])
    assert np.allclose([sig(x) for x in mid[::50]], v[:-1][::50])
    if name == "long_hold_reversal":   # holds long enough for a 3.4 s retention (10 tau)
        assert np.max(np.diff(t)) >= 30.0 and np.any(v[:-1] * np.roll(v, -1)[:-1] < 0)
    if name == "amplitude_step_train":
        assert len({abs(x) for x in v if x}) >= 4


def test_signal_file_rejects_bad_input(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t_s,voltage_v\n0,0\n1,12000\n2,0\n")
    with pytest.raises(ValueError, match="exceeds 10 kV"):
        load_signal(p)
    p.write_text("time,u\n0,0\n")
    with pytest.raises(ValueError, match="header"):
        load_signal(p)


def test_measurement_chain_stages():
    t = np.arange(0, 2, 0.02)
    y = np.where(t >= 1.0, 1e-3, 0.0)
    avg = CATALOGUE["sensor_averaging"](window_s=0.1).apply(t, y)
    # the moving average of the interpolated step: half-way 0.05 s after the ramp's middle
    k = np.searchsorted(t, 1.0)
    assert avg[k - 1] == 0.0 and np.isclose(avg[k + 5], 1e-3)
    assert np.isclose(np.sum(avg - y) * 0.02, -0.05 * 1e-3, rtol=1e-6)
    off = CATALOGUE["sensor_offset"](offset_m=-2e-4).apply(t, y)
    assert np.allclose(off - y, -2e-4)
    gain = CATALOGUE["sensor_gain"](gain=0.95).apply(t, y)
    assert np.allclose(gain, 0.95 * y)
    for name in ("sensor_averaging", "sensor_offset", "sensor_gain"):
        cls = CATALOGUE[name]
        assert cls.kind == "output" and cls.__doc__ and "Physics" in __import__(cls.__module__,
                                                                               fromlist=["x"]).__doc__


def test_whiteness_wording_states_the_tests_and_numbers():
    bad = _diag(lambda t, u: 1e-3 * np.sign(u) * (1 - np.exp(-(t % 2) / 0.7)))
    txt = whiteness_sentence(bad)
    assert txt.startswith("not white") and "Ljung-Box" in txt and "µm" in txt
    assert f"{bad['whiteness']['ljung_box_p']:.2g}" in txt
    # structure below the practical threshold: said so, never plain "white"
    small = _diag(lambda t, u: 4e-6 * np.sign(u), seed=5)
    if not small["whiteness"]["statistically_white"]:
        assert "practical purposes only" in whiteness_sentence(small)


def test_plateaus_found_in_a_noisy_voltage():
    rng = np.random.default_rng(0)
    t = np.arange(0, 40, 0.02)
    u = _u(t) + rng.normal(0, 20.0, t.size)     # an amplifier monitor's noise
    assert np.max(time_in_plateau(u, 0.02)) > 1.9
    y_sim = 0.02 * np.abs(u) / 8000
    d = diagnose_residual(t, u, y_sim + 1e-4 * (t % 2), y_sim, noise_rms_m=2e-5)
    tr = d["plateau_trend"]
    assert tr["n_plateaus"] >= 15 and abs(tr["mean_slope_m_per_s"] - 1e-4) < 2e-5
    assert d["cross_correlation"]["t_in_plateau"]["max_abs_corr"] > 0.9
