"""Plausible ranges and model-family mismatch: a record the curling HASEL cannot represent is refused."""
import numpy as np
import pytest

from hasel_identification import (
    Dataset,
    FitSpec,
    ModelMismatchError,
    PlausibilityError,
    identify,
    plausibility,
)
from hasel_identification.synthetic import excitation
from hasel_model import HaselParameters


def test_every_default_free_parameter_has_a_range_with_unit_and_reason():
    P = HaselParameters.default(1)
    for n in ("K_b", "b", "L", "gamma1", "gamma2", "R", "r_L", "K", "m"):
        lo, hi, unit, reason = plausibility.range_of(n)
        assert 0 < lo < hi and unit and len(reason) > 20
        assert lo < float(P.values[n][0]) < hi                  # the paper's actuator is plausible
    assert plausibility.range_of("K_b[2]") == plausibility.range_of("K_b")
    assert plausibility.range_of("leak.G") is None              # extensions: not range-checked


def test_lag1_autocorrelation_tells_noise_from_structure():
    rng = np.random.default_rng(0)
    assert abs(plausibility.lag1_autocorrelation(rng.standard_normal(5000))) < 0.05
    assert plausibility.lag1_autocorrelation(np.sin(np.linspace(0, 20, 5000))) > 0.99
    assert plausibility.mismatch_reason(95.0, np.sin(np.linspace(0, 20, 500))) is None  # a good fit
    assert "cannot represent" in plausibility.mismatch_reason(20.0, np.sin(np.linspace(0, 20, 500)))


def test_a_start_outside_the_range_is_refused_before_simulating():
    t = np.arange(200) * 1e-3
    ds = Dataset(t_s=t, voltage_v=8000.0 * (t > 0.05), tip_m=0.01 * (t > 0.06))
    with pytest.raises(PlausibilityError, match=r"K_b = 50 .*plausible 0.001 to 10"):
        identify([ds], FitSpec(base=HaselParameters.default(1), initial={"K_b": 50.0}), workers=1)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_first_order_system_is_refused_with_the_mismatch_message():
    """A linear first-order lag (tip follows +-U with one sign): no curling HASEL curls both ways."""
    t, v = excitation(10.0, 1e-3, seed=5, chirp_share=0.3, f1_hz=2.0)
    tau, k = 0.3, 2e-6
    y = np.zeros_like(t)
    for i in range(1, t.size):
        y[i] = y[i - 1] + (k * v[i - 1] - y[i - 1]) * (t[i] - t[i - 1]) / tau
    y += 10e-6 * np.random.default_rng(0).standard_normal(t.size)
    ds = Dataset(t_s=t, voltage_v=v, tip_m=y, name="first_order").check_units()
    seen = []
    with pytest.raises(ModelMismatchError, match="cannot represent this record") as info:
        identify([ds], FitSpec(base=HaselParameters.default(1)), workers=1,
                 progress=lambda i: seen.append(dict(i["values"], stage=i["stage"])))
    assert "no fit is reported" in str(info.value) or "No parameter values" in str(info.value)
    # no simulation ever ran on absurd parameters: every simulated point was plausible
    for s in seen:
        if s["stage"] != "implausible":
            assert not plausibility.outside(s, ["K_b", "b", "L", "gamma1", "gamma2"])
