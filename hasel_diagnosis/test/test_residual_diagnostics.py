"""Residual diagnostics detect what they claim to detect."""
import numpy as np

from hasel_diagnosis.fit import nrmse_fit_pct
from hasel_diagnosis.rank import MIN_GAIN_FLOOR_PP, MIN_GAIN_PP, min_gain_pp, rank
from hasel_diagnosis.residuals import diagnose_residual, lag_estimate


def _u(t):
    return np.where((t % 4) < 2, 8000.0, -5000.0) * (t > 0.5)


def test_white_noise_is_white_and_structure_is_not():
    rng = np.random.default_rng(3)
    t = np.arange(0, 40, 0.02)
    u = _u(t)
    y_sim = 0.02 * np.abs(u) / 8000
    white = diagnose_residual(t, u, y_sim + rng.normal(0, 2e-5, t.size), y_sim, noise_rms_m=2e-5)
    assert white["whiteness"]["white"]
    drift = 1e-3 * np.sign(u) * (1 - np.exp(-(t % 2) / 0.7))   # polarity-dependent creep
    bad = diagnose_residual(t, u, y_sim + drift + rng.normal(0, 2e-5, t.size), y_sim, noise_rms_m=2e-5)
    assert not bad["whiteness"]["white"]
    assert bad["cross_correlation"]["sign(U)"]["significant"]
    assert bad["by_polarity"]["U>0"]["mean_m"] > 0 > bad["by_polarity"]["U<0"]["mean_m"]
    assert abs(bad["plateau_trend"]["t_stat"]) < abs(bad["plateau_trend"]["rms_slope_m_per_s"]) * 1e9


def test_lag_estimate():
    t = np.arange(0, 20, 0.01)
    y = np.sin(2 * np.pi * 0.3 * t) + 0.3 * np.sin(2 * np.pi * 1.1 * t)
    delayed = np.interp(t - 0.035, t, y)
    assert abs(lag_estimate(t, delayed, y) - 0.035) < 0.004


def test_nrmse_hand_example():
    y = np.array([1.0, 2.0, 3.0])
    assert nrmse_fit_pct(y, np.array([1.0, 2.0, 4.0])) == 100 * (1 - 1 / np.sqrt(2))


class _F:
    def __init__(self, sse, fit, aic):
        self.sse_val, self.fit_validation_pct, self.aic, self.bic = sse, fit, aic, aic


def test_rank_rules():
    b = _F(1.0, 90.0, 0.0)
    clear = rank(b, {"a": _F(0.2, 95.0, -100), "b": _F(0.8, 91.0, -50)}, False)
    assert clear["cause"] == "a"
    tie = rank(b, {"a": _F(0.2, 95.0, -100), "b": _F(0.22, 94.9, -90)}, False)
    assert tie["cause"] is None and "Ambiguous" in tie["verdict"]
    assert rank(b, {"a": _F(0.2, 95.0, -100)}, True)["cause"] is None
    small = rank(b, {"a": _F(0.9, 90.1, -100)}, False)
    assert small["cause"] is None and small["plausible"] == []


def test_gain_bar_follows_the_headroom_above_the_noise_floor():
    # far from the floor: the fixed bar; near it: half the headroom, never below 0.1 pp
    assert min_gain_pp(95.0, 99.7) == MIN_GAIN_PP
    assert abs(min_gain_pp(99.45, 99.7) - 0.125) < 1e-12
    assert min_gain_pp(99.69, 99.7) == MIN_GAIN_FLOOR_PP
    assert min_gain_pp(99.8, 99.7) == MIN_GAIN_FLOOR_PP
    assert min_gain_pp(99.45, None) == MIN_GAIN_PP
    b = _F(1.0, 99.45, 0.0)
    # a 0.2 pp gain removing 60 % of the residual power: named near the floor only
    cand = {"a": _F(0.4, 99.65, -3000), "b": _F(0.95, 99.46, -20)}
    assert rank(b, cand, False)["cause"] is None
    near = rank(b, cand, False, noise_floor_pct=99.7)
    assert near["cause"] == "a" and near["min_gain_pp"] == 0.125
    # the floor bar still refuses a null-sized gain (< 0.05 pp measured on null records)
    tiny = {"a": _F(0.5, 99.49, -3000)}
    assert rank(b, tiny, False, noise_floor_pct=99.5)["cause"] is None
