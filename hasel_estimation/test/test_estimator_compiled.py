"""The compiled step of the fast filter (hasel_estimation.compiled) against the numpy
reference, the reuse of the discretisation, and the kernels' numba cache (issue 27)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from estimation_helpers import MODEL
from scipy.linalg import expm as scipy_expm

from hasel_estimation import compiled as ck
from hasel_estimation.config import EstimatorConfig
from hasel_estimation.ekf import REUSE_THETA_RAD, HaselEKF
from hasel_model import EquilibriumSolver
from hasel_model.fast import FastSimulator

needs_numba = pytest.mark.skipif(not ck.HAVE_NUMBA, reason="numba is not installed")
DT = 1e-3


def random_trajectory(seed, K=600, dt=DT):
    """A fast-path truth from an equilibrium through random voltage levels (100 ms each),
    and its samples: noisy tips with dropouts, glitches, a 5-sample gap and jittery
    stamps (intervals that are not whole steps)."""
    rng = np.random.default_rng(seed)
    fs = FastSimulator(MODEL.params)
    levels = rng.uniform(3000.0, 9500.0, K // 100 + 1)
    u = np.repeat(levels, 100)[:K]
    t = np.arange(K + 1) * dt
    eq = EquilibriumSolver(MODEL).at_voltage(float(u[0]))
    run = fs.simulate(t, (t[:-1], u), x0=fs.from_full(MODEL, eq.state))
    cfg = EstimatorConfig(dt_s=dt)
    samples = []
    for k in range(1, K + 1):
        if 300 <= k < 305:
            continue                                    # a gap: 5 samples missing
        stamp = t[k] + (0.3 * dt * rng.uniform(-1, 1) if 400 <= k < 450 else 0.0)
        tip = run.tip_m[k] + cfg.tip_std_m * rng.normal()
        valid = rng.uniform() > 0.03
        if k % 97 == 0:
            tip += 2e-3                                 # a glitch, gated out
        samples.append((stamp, tip if valid else math.nan, valid,
                        u[k - 1] + cfg.voltage_std_v * rng.normal()))
    return run, samples


@needs_numba
@pytest.mark.parametrize("seed, reuse", [(4, 1), (5, 1), (6, 10)])
def test_compiled_step_matches_the_reference(seed, reuse):
    run, samples = random_trajectory(seed)
    cfg = EstimatorConfig(dt_s=DT, linearization_reuse_steps=reuse)
    ref = HaselEKF(MODEL, cfg, compiled=False)
    com = HaselEKF(MODEL, cfg, compiled=True)
    assert com.compiled and not ref.compiled
    for f in (ref, com):
        f.initialize_from_measurement(run.tip_m[0], samples[0][3], time_s=0.0)
    worst = np.zeros(4)
    statuses = set()
    for s in samples:
        a, b = ref.step(*s), com.step(*s)
        assert a.status == b.status, (s, a.status, b.status)
        statuses.add(a.status)
        sd = a.std_dev
        worst = np.maximum(worst, [np.max(np.abs(a.x - b.x) / sd),
                                   np.max(np.abs(a.std_dev - b.std_dev) / sd),
                                   abs(a.tip_m - b.tip_m) / a.tip_std_m,
                                   abs(a.disturbance_nm - b.disturbance_nm) / a.disturbance_std_nm])
        assert abs(a.tip_std_m - b.tip_std_m) <= 1e-6 * a.tip_std_m
        np.testing.assert_allclose(b.full_covariance, a.full_covariance, rtol=1e-4,
                                   atol=1e-4 * np.sqrt(np.outer(np.diag(a.full_covariance),
                                                                np.diag(a.full_covariance))).max())
    # the trajectory went through the rejection, dropout and multi-step paths
    assert {"ok", "dropout", "outlier_rejected"} <= statuses, statuses
    assert ref.counts == com.counts
    # round-off, amplified only by the adaptive integrator's discrete decisions (step
    # acceptance, Newton iterations) to its tolerance: far below one std dev
    assert np.all(worst < 1e-4), worst


@needs_numba
@pytest.mark.parametrize("scale", [1e-4, 0.02, 0.3, 1.5, 4.0, 40.0])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(int(scale * 1e4))
    A = rng.normal(size=(18, 18))
    A *= scale / np.abs(A).sum(axis=0).max()
    ref = scipy_expm(A)
    np.testing.assert_allclose(ck.expm(A), ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@needs_numba
def test_lift_geometry_matches_the_model():
    rng = np.random.default_rng(2)
    B = FastSimulator(MODEL.params).B
    th = np.concatenate([[0.0, 1e-9, -1e-9], rng.uniform(-0.05, 0.6, 40)])
    lp = MODEL.params.L_p[0] * rng.uniform(0.7, 1.0, th.size)
    lp[:3] = MODEL.params.L_p[0]                       # at rest: the asin knee, l_e = 0
    for k in range(th.size):
        geo = MODEL.geometry.evaluate(np.full(MODEL.n, th[k]), np.full(MODEL.n, lp[k]))
        got = ck._geometry(th[k], lp[k], 0, B)
        np.testing.assert_allclose(got, (geo.C[0], geo.C_theta[0], geo.C_lp[0], geo.d[0]),
                                   rtol=1e-12, atol=1e-300)


def _hold_samples(K, seed=7):
    eq = EquilibriumSolver(MODEL).at_voltage(8862.0)
    rng = np.random.default_rng(seed)
    cfg = EstimatorConfig()
    return eq, [((k + 1) * DT, eq.tip_m + cfg.tip_std_m * rng.normal(), True,
                 8862.0 + cfg.voltage_std_v * rng.normal()) for k in range(K)]


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_the_discretisation_is_reused_on_a_hold_and_renewed_in_a_transient(compiled):
    reuse = EstimatorConfig().linearization_reuse_steps
    assert reuse > 1
    eq, hold = _hold_samples(1000)
    ekf = HaselEKF(MODEL, EstimatorConfig(), x0=eq.state, compiled=compiled)
    for s in hold:
        ekf.step(*s)
    c = ekf.counts
    assert c["steps"] == len(hold)
    # renewed at least every `reuse` steps, and on a hold not much more often
    assert math.ceil(c["steps"] / reuse) <= c["discretizations"] <= 1.5 * c["steps"] / reuse + 5
    # a voltage step from rest: the state moves by far more than the limits per step,
    # so (almost) every step of the first 60 ms has its own discretisation
    fs = FastSimulator(MODEL.params)
    t = np.arange(61) * DT
    run = fs.simulate(t, 8862.0)
    ekf = HaselEKF(MODEL, EstimatorConfig(), compiled=compiled)
    for k in range(1, t.size):
        ekf.step(t[k], run.tip_m[k], True, 8862.0)
    assert np.max(np.abs(np.diff(run.states[:, 0, :], axis=0))) > 5 * REUSE_THETA_RAD
    assert ekf.counts["discretizations"] >= 0.8 * ekf.counts["steps"], ekf.counts


@needs_numba
def test_reusing_the_discretisation_keeps_the_accuracy():
    """On a step from rest and a 3 kV chirp, the default reuse against a new
    discretisation every step: the same tip to a small fraction of the laser noise."""
    fs = FastSimulator(MODEL.params)
    K = 1500
    t = np.arange(K + 1) * DT
    chirp = 5000.0 + 3000.0 * np.sin(2 * np.pi * (0.2 * t[:-1] + 1.6 * t[:-1] ** 2))
    for u in (np.where(t[:-1] >= 0.02, 8862.0, 0.0), chirp):
        run = fs.simulate(t, (t[:-1], u))
        out = {}
        for reuse in (1, EstimatorConfig().linearization_reuse_steps):
            cfg = EstimatorConfig(dt_s=DT, linearization_reuse_steps=reuse)
            ekf = HaselEKF(MODEL, cfg)
            rng = np.random.default_rng(3)
            est = [ekf.step(t[k], run.tip_m[k] + cfg.tip_std_m * rng.normal(), True,
                            u[k - 1] + cfg.voltage_std_v * rng.normal()) for k in range(1, K + 1)]
            out[reuse] = (np.array([e.tip_m for e in est]), np.array([e.tip_std_m for e in est]),
                          ekf.counts["discretizations"])
        (tip1, sd1, n1), (tip2, sd2, n2) = out.values()
        assert n2 < n1 == K
        assert np.sqrt(np.mean((tip2 - tip1) ** 2)) < 0.01 * cfg.tip_std_m
        assert np.max(np.abs(sd2 / sd1 - 1)) < 0.01


@needs_numba
def test_the_kernels_cache_is_stamped_with_the_model_kernel_sources():
    # numba keys a cached function by its own file; these kernels compile hasel_model's
    # kernel into themselves, so a change there must invalidate their cache too
    import hashlib
    h = hashlib.sha1()
    for path in ck._DEPENDENCIES:
        with open(path, "rb") as f:
            h.update(f.read())
    assert any(p.endswith("fast/kernel.py") for p in ck._DEPENDENCIES)
    for fn in (ck.predict, ck.lift, ck.tip_update, ck.discretize, ck.expm, ck.jacobian):
        assert fn._cache._cache_file._source_stamp[1] == h.hexdigest()


def test_without_numba_the_filter_takes_the_reference_path(monkeypatch):
    monkeypatch.setattr(ck, "HAVE_NUMBA", False)
    assert not HaselEKF(MODEL, EstimatorConfig()).compiled
    assert not HaselEKF(MODEL, EstimatorConfig(prediction="fitted_dg"), compiled=True).compiled

