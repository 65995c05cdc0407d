"""A start from the data: truth base parameters drawn +-20 % away from nominal (seeded) are
recovered within their reported uncertainty from the data start; a truth up to 2x away too."""
import numpy as np
import pytest

from hasel_identification import FitSpec, identify, start
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

FIVE = ("K_b", "b", "L", "gamma1", "gamma2")


def _record(seed, spread):
    """Truth: each of the five times exp(U(-log spread, log spread)); 8 s of steps and chirp."""
    P = HaselParameters.default(1)
    f = np.exp(np.random.default_rng(200 + seed).uniform(-np.log(spread), np.log(spread), len(FIVE)))
    truth = P.replace(**{k: float(P.values[k][0]) * x for k, x in zip(FIVE, f, strict=True)})
    t, v = excitation(8.0, 2e-3, seed=seed, chirp_share=0.3, f1_hz=3.0)
    return P, truth, synthetic_dataset(truth, t, v, noise_m=5e-6, seed=seed, dt_sim_s=0.005)


def test_gain_factor_is_the_least_squares_scale():
    s = np.linspace(0, 1, 50)
    assert start.gain_factor(2.5 * s, s) == pytest.approx(2.5)
    assert start.gain_factor(-s, s) == 1.0                   # undefined: no move


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("seed", [0, 1, 4])
def test_truth_drawn_20_percent_away_is_recovered_within_its_uncertainty(seed):
    P, truth, ds = _record(seed, 1.2)
    res = identify([ds], FitSpec(base=P), workers=2, start="data")
    info = res.identifiability["start"]
    assert info["policy"] == "data" and info["start_cost"] <= info["nominal_cost"]
    for n in FIVE:
        tv = float(truth.values[n][0])
        assert abs(res.values[n] - tv) < 4.0 * res.std_errors[n], (n, res.values[n], tv, res.std_errors[n])


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_truth_twice_as_far_is_recovered_from_the_data_start_and_by_default():
    """Truth up to a factor 2 away (gain 0.51 of nominal). Measured: the whitened search alone from
    the nominal start walked the K_b-b-gamma1 valley to the K_b edge (refused) before LM was made to
    go on in z when the whitened search stalls; the data start recovers it directly."""
    P, truth, ds = _record(3, 2.0)
    for how in ("data", "auto"):
        res = identify([ds], FitSpec(base=P), workers=2, start=how)
        if how == "data":
            assert res.identifiability["start"]["gain_factor"] == pytest.approx(0.51, abs=0.05)
        for n in FIVE:
            tv = float(truth.values[n][0])
            assert abs(res.values[n] - tv) < 4.0 * res.std_errors[n], (how, n, res.values[n], tv)
