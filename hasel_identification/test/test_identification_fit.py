"""Recovery of the paper's five parameters from synthetic data, on several seeds.

The data are simulated from parameters perturbed from the defaults with the
same integrator step the fit uses (so the test checks the estimator, not the
integrator's discretisation error; that is test_discretisation_error's job),
plus white tip noise. Excitation: steps of both polarities and a chirp.
The fit starts from the default parameters.

Tolerances: every estimate must lie within 4 standard errors of the truth
(this checks the standard errors against the truth: the test fails when they
are too optimistic). The tip alone barely separates K_b, b and gamma1: scaling
K_b and b by a and gamma1 by sqrt(a) changes only the small l_p-spring and
gravity terms, so those three are strongly correlated and their individual
standard errors are several %. The combinations the data do fix,
gamma1^2/K_b (steady gain) and b/K_b (mechanical time constant), together with
L and gamma2, must have small relative standard errors (1 %; 3 % for L, whose
5 s drift the 2 s records show only in part) and lie within 4 of them of the
truth; and the fit must report the K_b-b-gamma1 correlation.
"""
import numpy as np
import pytest

from hasel_identification import Dataset, FitSpec, identify, simulate_tip
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselModel, HaselParameters

N_SUB = 1        # one subsystem: the same physics at a fraction of the cost
DT = 0.005       # fit and data step, s (10 ms: the integrator fails to converge on some inputs)
NOISE_M = 5e-6   # tip noise (std), m; the n = 1 tip spans ~2.6 mm
FIVE = ("K_b", "b", "L", "gamma1", "gamma2")


def _truth(seed):
    P = HaselParameters.default(N_SUB)
    f = np.random.default_rng(100 + seed).uniform(0.85, 1.2, len(FIVE))
    return P, P.replace(**{k: float(P.values[k][0]) * x for k, x in zip(FIVE, f, strict=False)})


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_the_five_parameters(seed):
    P, truth = _truth(seed)
    t, v = excitation(2.0, 5e-3, seed=seed)
    data = synthetic_dataset(truth, t, v, noise_m=NOISE_M, seed=seed, dt_sim_s=DT, name="est")
    tv, vv = excitation(1.5, 5e-3, seed=seed + 10)
    val = synthetic_dataset(truth, tv, vv, noise_m=NOISE_M, seed=seed + 10, dt_sim_s=DT,
                            name="val", role="validation")
    res = identify([data], FitSpec(base=P), validation=[val], dt_s=DT, workers=2)
    assert res.success, res.message
    for name in FIVE:
        true = float(truth.values[name][0])
        est, sd = res.values[name], res.std_errors[name]
        assert abs(est - true) < 4 * sd, \
            f"{name}: {est:.6g} vs true {true:.6g} is {abs(est - true) / sd:.1f} sigma"
    # log-space covariance -> the identifiable combinations
    theta = np.array([res.values[n] for n in FIVE])
    true = np.array([float(truth.values[n][0]) for n in FIVE])
    cov_log = res.covariance / np.outer(theta, theta)
    # (weights on log K_b, b, L, gamma1, gamma2; largest allowed relative standard error)
    combos = {"gamma1^2/K_b": ([-1, 0, 0, 2, 0], 0.01), "b/K_b": ([-1, 1, 0, 0, 0], 0.01),
              "L": ([0, 0, 1, 0, 0], 0.03), "gamma2": ([0, 0, 0, 0, 1], 0.01)}
    for label, (w, sd_max) in combos.items():
        w = np.array(w, dtype=float)
        err = float(w @ (np.log(theta) - np.log(true)))
        sd = float(np.sqrt(w @ cov_log @ w))
        assert sd < sd_max, f"{label}: relative standard error {sd:.3g} above {sd_max}"
        assert abs(err) < 4 * sd, f"{label}: log error {err:.3g} is {abs(err) / sd:.1f} sigma"
    # the fit itself reports the near-degeneracy of K_b, b and gamma1
    pairs = {frozenset(p[:2]) for p in res.correlated_pairs}
    assert frozenset(("K_b", "gamma1")) in pairs and frozenset(("K_b", "b")) in pairs
    # the residual is the sensor noise, and the model explains the data
    assert res.residual_std_m == pytest.approx(NOISE_M, rel=0.1)
    assert res.fit_estimation_pct["est"] > 98.0 and res.fit_validation_pct["val"] > 98.0
    assert np.isfinite(res.condition_number) and res.correlation.shape == (5, 5)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_fixed_parameters_stay_and_bounds_hold():
    P, truth = _truth(5)
    t, v = excitation(1.0, 5e-3, seed=5, chirp_share=0.2, f1_hz=1.0)
    data = synthetic_dataset(truth, t, v, noise_m=NOISE_M, seed=5, dt_sim_s=DT)
    spec = FitSpec(base=P, free=["K_b", "gamma1"], bounds={"K_b": (0.1, 0.22)},
                   initial={n: float(truth.values[n][0]) for n in ("b", "L", "gamma2")})
    res = identify([data], spec, dt_s=DT, workers=1)
    assert res.method == "trf"
    assert 0.1 <= res.values["K_b"] <= 0.22
    for n in ("b", "L", "gamma2"):
        assert float(res.params.values[n][0]) == float(truth.values[n][0])
    if float(truth.K_b[0]) <= 0.22:
        assert res.values["K_b"] == pytest.approx(float(truth.K_b[0]), rel=0.02)
    else:  # the truth lies outside the bounds: the fit ends on the bound
        assert res.values["K_b"] == pytest.approx(0.22, rel=1e-3)


def test_discretisation_error():
    """The fit's coarse step must cost less accuracy than the sensor noise (20 µm)."""
    model = HaselModel(HaselParameters.default(N_SUB))
    t = np.arange(0, 1.0 + 1e-9, 2.5e-3)
    v = 6000.0 + 3000.0 * np.sin(2 * np.pi * 1.0 * t) * np.minimum(t / 0.3, 1.0)  # smooth, ramped in
    ds = Dataset(t, v, np.zeros_like(t))
    fine, _s = simulate_tip(model, ds, 2.5e-3)
    coarse, _s = simulate_tip(model, ds, DT)
    err = np.sqrt(np.mean((coarse - fine) ** 2))
    assert err < 20e-6 / 3, f"rms discretisation error {err * 1e6:.1f} um at dt = {DT * 1e3:g} ms"


def test_simulate_tip_dg_is_hasel_model_simulate_on_the_grid():
    """method="dg" simulates with hasel_model.simulate on every k-th sample, then interpolates."""
    from hasel_model import inputs, simulate

    model = HaselModel(HaselParameters.default(N_SUB))
    t = np.arange(0, 0.3 + 1e-9, 1e-3)
    v = np.where(t > 0.05, 7000.0, 0.0) + 1500.0 * np.sin(2 * np.pi * 3 * t)
    ds = Dataset(t, v, np.zeros_like(t))
    tip, steps = simulate_tip(model, ds, 0.01, method="dg")
    tg = t[::10]
    ref = simulate(model, tg, inputs.Samples(t, v, hold="zoh"), dt_s=0.01, energy=False)
    assert steps == ref.steps == 30
    np.testing.assert_allclose(tip[::10], ref.tip_m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tip, np.interp(t, tg, ref.tip_m), rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_simulate_tip_fast_agrees_with_the_dg_and_replays_smoothly():
    """The default fast path matches the DG at fine steps; replaying its step sequence
    reproduces it and gives finite differences that are smooth in a parameter."""
    from hasel_model import inputs, simulate

    model = HaselModel(HaselParameters.default(N_SUB))
    t = np.arange(0, 0.5 + 1e-9, 1e-3)
    v = np.where(t > 0.05, 7000.0, 0.0) + 1500.0 * np.sin(2 * np.pi * 3 * t)
    ds = Dataset(t, v, np.zeros_like(t))
    tip, steps, times = simulate_tip(model, ds, return_steps=True)
    ref = simulate(model, t, inputs.Samples(t, v, hold="zoh"), dt_s=2.5e-4, energy=False)
    assert np.max(np.abs(tip - ref.tip_m)) < 5e-6
    again, _ = simulate_tip(model, ds, steps=times)
    assert np.max(np.abs(again - tip)) < 1e-8
    P = model.params
    d = []
    for rel in (1e-3, 1e-4):
        pert = HaselModel(P.replace(K_b=P.K_b * (1 + rel)))
        d.append((simulate_tip(pert, ds, steps=times)[0] - again) / rel)
    assert np.linalg.norm(d[0] - d[1]) <= 0.01 * np.linalg.norm(d[1])
