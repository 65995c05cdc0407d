"""The estimator core: convergence, consistency (NEES), dropouts, outliers, divergence.

Every statistical test runs on the full-state filter (``fitted_dg``) and on the
reduced fast-path filter (``fast``, the default), with the same assertions."""
from __future__ import annotations

import numpy as np
import pytest
from estimation_helpers import MODEL, filter_run, truth_run
from scipy.stats import chi2

from hasel_estimation.config import ConfigError, EstimatorConfig
from hasel_estimation.ekf import EstimatorInputError, HaselEKF
from hasel_estimation.initial import slow_manifold_charge
from hasel_model import EquilibriumSolver

DT = 2e-3          # 500 Hz keeps the tests short; the filter is run at the same rate
U_STEP = 8862.0    # 2 cm steady (default reading)
TH = MODEL.layout.slices["theta"]
PHI = MODEL.layout.slices["phi"]


def _cfg(**kw):
    return EstimatorConfig(dt_s=DT, prediction=kw.pop("prediction", "fitted_dg"), **kw)


@pytest.fixture(scope="module")
def step_truth():
    """Rest, then 8.86 kV from 20 ms on, for 0.8 s."""
    return truth_run(lambda k: U_STEP if k * DT >= 0.02 else 0.0, 0.8, DT)


@pytest.mark.slow
@pytest.mark.parametrize("prediction", ["exponential_euler", "fitted_dg", "fast"])
def test_converges_from_wrong_initial_state(step_truth, prediction):
    t, X, tips, V = step_truth
    cfg = _cfg(prediction=prediction)
    x0 = MODEL.rest_state()
    x0[TH] = 0.04                       # ~1.5 cm of tip where the truth is at rest
    x0[PHI] = 1e4                       # and a drift flux where the truth has none
    ekf = HaselEKF(MODEL, cfg, x0=x0)
    est = filter_run(ekf, t, tips, V, np.random.default_rng(1), cfg)
    th_err = np.array([e.x[TH] for e in est]) - X[1:, TH]
    tip_err = np.array([e.tip_m for e in est]) - tips[1:]
    assert np.abs(x0[TH] - X[0, TH]).max() > 0.03        # it really started wrong
    late = slice(int(0.5 / DT), None)
    assert np.sqrt(np.mean(tip_err[late] ** 2)) < 2 * cfg.tip_std_m
    assert np.abs(th_err[late]).max() < 0.2 * np.abs(x0[TH] - X[0, TH]).max()
    assert np.abs(th_err[late].mean(axis=1)).max() < 2e-3      # the common mode
    assert not any(e.diverged for e in est[late])
    # the reported tip std is of the size of the errors, not orders away
    tip_std = np.array([e.tip_std_m for e in est[late]])
    assert 0.2 < np.sqrt(np.mean(tip_err[late] ** 2)) / np.mean(tip_std) < 3.0


@pytest.mark.slow
@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_nees_consistent_with_reported_std_devs(prediction):
    """Truth and filter share the noise model (initial error drawn from the prior,
    voltage-monitor noise as input noise, laser noise; no torque noise, since the
    model's integrator does not converge on every step of a random-walk torque).

    Checked: the normalised estimation error squared of each of theta_i, phi_i
    against the standard deviations the filter reports (what the message
    carries), averaged over seeds and spaced instants, is near 1 (chi-square
    band over the samples, widened x2 because components are correlated).
    The full-covariance NEES is not used: the slow manifold (theta tied to phi
    and U) makes the covariance nearly singular in a few directions, where
    second-order model errors dominate it (docs/estimation.md)."""
    cfg = _cfg(prediction=prediction, estimate_disturbance=False, torque_noise_nm_rt_s=0.0,
               flux_noise_wb_per_rt_s=0.0, initial_theta_std_rad=3e-3,
               initial_phi_std_wb=2e3)
    instants = [int(s / DT) for s in (0.15, 0.3, 0.45, 0.6)]
    x_eq = EquilibriumSolver(MODEL).at_voltage(7000.0).state
    t, X, tips, V = truth_run(lambda k: 7000.0, 0.6, DT, x0=x_eq)
    sq = []
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        ekf = HaselEKF(MODEL, cfg, x0=x_eq)
        # the filter starts at a draw from its own prior around the truth
        z = rng.multivariate_normal(np.zeros(ekf.nz), ekf.P, method="eigh")
        xh = x_eq.copy()
        xh[TH] += z[TH]
        xh[PHI] += z[PHI]
        ekf.reset(xh)
        ekf.x[MODEL.layout.slices["Q"]] = slow_manifold_charge(MODEL, ekf.x, 7000.0)
        est = filter_run(ekf, t, tips, V, rng, cfg)
        for k in instants:
            e = est[k - 1]
            for sl in (TH, PHI):
                sq.extend(((e.x[sl] - X[k, sl]) / e.std_dev[sl]) ** 2)
    sq = np.array(sq)
    m = sq.size
    lo, hi = chi2.ppf(0.0005, m) / m, chi2.ppf(0.9995, m) / m
    lo, hi = 1 - 2 * (1 - lo), 1 + 2 * (hi - 1)
    assert lo <= sq.mean() <= hi, f"mean normalised error squared {sq.mean():.2f} not in [{lo:.2f}, {hi:.2f}]"


@pytest.mark.slow
@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_laser_dropout_of_100ms_recovers(step_truth, prediction):
    t, X, tips, V = step_truth
    cfg = _cfg(prediction=prediction)
    valid = np.ones(len(t), bool)
    drop = (t >= 0.05) & (t < 0.15)       # during the step's transient
    valid[drop] = False
    ekf = HaselEKF(MODEL, cfg)
    est = filter_run(ekf, t, tips, V, np.random.default_rng(2), cfg, tip_valid=valid)
    tip_err = np.array([e.tip_m for e in est]) - tips[1:]
    tip_std = np.array([e.tip_std_m for e in est])
    in_drop = drop[1:]
    assert all("dropout" in e.status for e, d in zip(est, in_drop, strict=False) if d)
    # uncertainty grows while blind and shrinks back afterwards
    k0, k1 = np.flatnonzero(in_drop)[[0, -1]]
    assert tip_std[k1] > 3 * tip_std[k0 - 1]
    after = slice(k1 + 1 + int(0.1 / DT), None)
    assert np.sqrt(np.mean(tip_err[after] ** 2)) < 2 * cfg.tip_std_m
    assert tip_std[after].max() < 2 * cfg.tip_std_m
    # the prediction alone (the model) tracked the transient within its reported band
    assert np.all(np.abs(tip_err[in_drop]) < 4 * tip_std[in_drop] + 3 * cfg.tip_std_m)
    assert not any(e.diverged for e in est)


@pytest.mark.slow
@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_injected_outliers_are_rejected(step_truth, prediction):
    t, X, tips, V = step_truth
    cfg = _cfg(prediction=prediction)
    rng = np.random.default_rng(3)
    offset = np.zeros(len(t))
    glitch = rng.choice(np.arange(int(0.1 / DT), len(t)), size=20, replace=False)
    offset[glitch] = rng.choice([-1, 1], size=glitch.size) * rng.uniform(5e-4, 5e-3, glitch.size)
    ekf = HaselEKF(MODEL, cfg)
    est = filter_run(ekf, t, tips, V, np.random.default_rng(4), cfg, tip_offset=offset)
    ekf_clean = HaselEKF(MODEL, cfg)
    clean = filter_run(ekf_clean, t, tips, V, np.random.default_rng(4), cfg)
    rejected = np.array(["outlier_rejected" in e.status for e in est])
    assert rejected[glitch - 1].all()
    assert rejected.sum() <= glitch.size + 3          # almost nothing else is rejected
    tip = np.array([e.tip_m for e in est])
    tip_clean = np.array([e.tip_m for e in clean])
    late = slice(int(0.1 / DT), None)
    assert np.abs(tip[late] - tip_clean[late]).max() < 5 * cfg.tip_std_m
    assert not any(e.diverged for e in est)


@pytest.mark.slow
@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_persistent_jump_is_flagged_and_reacquired(step_truth, prediction):
    """A laser re-zeroed by 3 mm is no outlier: after max_consecutive_rejections the
    filter flags divergence, re-inflates its covariance and follows the new value."""
    t, X, tips, V = step_truth
    cfg = _cfg(prediction=prediction)
    offset = np.where(t >= 0.5, 3e-3, 0.0)
    ekf = HaselEKF(MODEL, cfg)
    est = filter_run(ekf, t, tips, V, np.random.default_rng(5), cfg, tip_offset=offset)
    k_jump = int(0.5 / DT) - 1
    settled = int(0.15 / DT)
    assert not any(e.diverged for e in est[settled:k_jump])
    assert any(e.diverged for e in est[k_jump:k_jump + 20])
    tail = est[-20:]
    assert np.mean([abs(e.tip_m - (tips[-1] + 3e-3)) for e in tail]) < 5 * cfg.tip_std_m


@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_bad_samples_do_not_break_the_filter(step_truth, prediction):
    t, X, tips, V = step_truth
    cfg = _cfg(prediction=prediction)
    ekf = HaselEKF(MODEL, cfg)
    ekf.step(t[1], tips[1], True, V[1])
    e = ekf.step(t[2], float("nan"), True, float("inf"))
    assert "voltage_invalid" in e.status and "dropout" in e.status
    assert np.all(np.isfinite(e.x))
    before = ekf.x.copy()
    e = ekf.step(t[2], tips[2], True, V[2])          # same stamp: no prediction
    assert np.all(np.isfinite(e.x)) and e.x.shape == before.shape
    with pytest.raises(EstimatorInputError, match="finite"):
        ekf.step(float("nan"), tips[3], True, V[3])


@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_a_repeated_sample_is_not_used_twice(step_truth, prediction):
    # a lock-step sim re-sends a sample nobody answered (hasel_sim.schedule): the filter
    # must not count the same measurement twice (it would shrink the covariance)
    t, X, tips, V = step_truth
    ekf = HaselEKF(MODEL, _cfg(prediction=prediction))
    for k in range(1, 20):
        ekf.step(t[k], tips[k], True, V[k])
    first = ekf.step(t[20], tips[20], True, V[20])
    again = ekf.step(t[20], float(tips[20]), True, float(V[20]), float("nan"), False)
    assert again is first
    np.testing.assert_array_equal(again.std_dev, first.std_dev)
    # the same stamp with another reading is a new measurement: it is used
    other = ekf.step(t[20], tips[20] + 2e-5, True, V[20])
    assert other is not first and other.tip_std_m < first.tip_std_m
    assert other.tip_m != first.tip_m


@pytest.mark.parametrize("prediction", ["fitted_dg", "fast"])
def test_a_new_step_goes_on_from_the_state(step_truth, prediction):
    # the node's rate follower changes dt_s mid-run: the filter must go on (same
    # estimate, same uncertainty), then track at the new step as well as before
    t, X, tips, V = step_truth
    ekf = HaselEKF(MODEL, _cfg(prediction=prediction))
    for k in range(1, 200):
        e = ekf.step(t[k], tips[k], True, V[k])
    nxt = ekf.continued(ekf.cfg.replace(dt_s=2 * DT))
    np.testing.assert_allclose(nxt.x, ekf.x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(nxt.P, ekf.P, rtol=1e-9, atol=1e-30)
    assert nxt.d_u == ekf.d_u and nxt.time_s == ekf.time_s and nxt.last is e
    errs = []
    for k in range(200, len(t), 2):                 # every other sample at the 2x step
        errs.append(abs(nxt.step(t[k], tips[k], True, V[k]).tip_m - MODEL.tip_m(X[k])))
    assert max(errs) < 1e-4, max(errs)
    with pytest.raises(EstimatorInputError, match="restart"):
        ekf.continued(ekf.cfg.replace(estimate_disturbance=not ekf.cfg.estimate_disturbance))


@pytest.fixture(scope="module")
def fine_truth():
    """8.86 kV from 20 ms, 4 kV from 0.4 s, on a 0.5 ms grid for 0.7 s: samples can be
    taken at irregular multiples of 0.5 ms."""
    return truth_run(lambda k: 0.0 if k * 5e-4 < 0.02 else (8862.0 if k * 5e-4 < 0.4 else 4000.0),
                     0.7, 5e-4)


def test_a_jittery_stream_is_predicted_to_each_sample_time(fine_truth):
    # a polled DAQ at ~500 Hz (intervals 1.5-2.5 ms) against dt_s = 1 ms: whole steps
    # would predict 2 ms over every 1.5 ms interval (and 3 over 2.5); the fast
    # prediction ends each interval at the sample's own time instead
    t, X, tips, V = fine_truth
    rng = np.random.default_rng(2)
    idx, k = [1], 1
    while True:
        k += int(rng.integers(3, 6))                 # 1.5, 2.0 or 2.5 ms
        if k >= t.size:
            break
        idx.append(k)
    ekf = HaselEKF(MODEL, EstimatorConfig(dt_s=1e-3, prediction="fast"))
    errs, status = [], set()
    for k in idx:
        e = ekf.step(t[k], tips[k] + rng.normal(0, 1e-5), True, V[k])
        status |= set(e.status.split("+"))
        if t[k] > 0.1 and not 0.4 <= t[k] < 0.45:     # settled, away from the two steps
            errs.append(abs(e.tip_m - MODEL.tip_m(X[k])))
    assert "diverged" not in status and ekf.lin.h <= 1e-3
    assert max(errs) < 1e-4, max(errs)


def test_config_is_validated():
    with pytest.raises(ConfigError, match=r"tip_std_m = -1 m is out of range"):
        EstimatorConfig(tip_std_m=-1.0)
    with pytest.raises(ConfigError, match="prediction must be one of"):
        EstimatorConfig(prediction="rk4")
    assert EstimatorConfig().prediction == "fast"
    with pytest.raises(ConfigError, match="unknown estimator setting"):
        EstimatorConfig.from_dict({"tip_noise": 1.0})
    with pytest.raises(ConfigError, match="must be true or false"):
        EstimatorConfig(use_current="yes")
    assert EstimatorConfig().replace(tip_std_m=2e-5).tip_std_m == 2e-5
