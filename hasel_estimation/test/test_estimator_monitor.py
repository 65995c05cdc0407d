"""The model monitor's tests on sequences whose statistics are known (no filter, no ROS):
white N(0, 1) passes, and each kind of departure fails its own test and only that one
where the others are untouched (scale: NIS; colour: whiteness; offset: bias)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hasel_estimation.ekf import Estimate
from hasel_estimation.monitor import ERROR, OK, WARN, InnovationMonitor, MonitorConfig, MonitorError

N = 1000


def _verdict(e, **cfg):
    mon = InnovationMonitor(MonitorConfig(**cfg))
    for v in e:
        mon.add(float(v))
    return mon.evaluate()


def test_white_unit_innovations_pass_every_window():
    rng = np.random.default_rng(11)
    mon = InnovationMonitor(MonitorConfig(window=N))
    levels = []
    for _ in range(200):                      # 200 windows of 1000: 200 s at 1 kHz
        for v in rng.standard_normal(N):
            mon.add(float(v))
        levels.append(mon.evaluate().level)
    assert levels.count(OK) == len(levels), levels
    v = mon.evaluate()
    assert v.values["window_samples"] == N and mon.accepted == 200 * N
    assert 0.85 < v.values["nis_mean"] < 1.15 and v.values["nis_low"] < 1 < v.values["nis_high"]


def test_each_departure_fails_its_own_test():
    rng = np.random.default_rng(5)
    w = rng.standard_normal(N)
    # innovations 1.5x larger than predicted: NIS only
    big = _verdict(1.5 * w)
    assert big.level == WARN and big.failed == ("nis",), big.message
    # a slow component (AR(1), unit variance): whiteness
    ar = np.zeros(N)
    for k in range(1, N):
        ar[k] = 0.6 * ar[k - 1] + math.sqrt(1 - 0.36) * w[k]
    col = _verdict(ar)
    assert col.level == WARN and "whiteness" in col.failed and "nis" not in col.failed
    assert col.values["autocorrelation_lag1"] > 0.5
    # an offset of 0.3 sigma: bias only
    off = _verdict(w - w.mean() + 0.3)
    assert off.level == WARN and off.failed == ("bias",), off.message
    assert off.values["bias_t"] > 5
    # too cautious a filter (innovations half the predicted sigma, or negatively correlated:
    # more process noise than the plant has) is no model mismatch: OK, and said so
    small = _verdict(0.5 * w)
    assert small.level == OK and small.values["filter_cautious"] is True
    assert small.values["nis_mean"] < small.values["nis_low"] and "cautious" in small.message
    neg = _verdict((w[1:] - 0.6 * w[:-1]) / math.sqrt(1.36))     # unit variance
    assert neg.level == OK and neg.values["autocorrelation_lag1"] < -0.3


def test_error_when_far_off_or_reacquiring():
    rng = np.random.default_rng(2)
    far = _verdict(4.0 * rng.standard_normal(N))          # NIS mean ~16 >= 10
    assert far.level == ERROR and "larger than predicted" in far.message
    mon = InnovationMonitor()
    for v in rng.standard_normal(N):
        mon.add(float(v))
    mon.reacquired += 1
    assert mon.evaluate().level == OK        # one alone is no sign (warn_reacquisitions = 2)
    mon.reacquired += 2
    twice = mon.evaluate()
    assert twice.level == WARN and twice.failed == ("reacquired",)
    assert mon.evaluate().level == OK        # counted since the last evaluation only
    mon.reacquired += 5
    assert mon.evaluate().level == ERROR     # error_reacquisitions = 5


def test_disturbance_estimate_far_from_zero_warns():
    mon = InnovationMonitor()
    for v in np.random.default_rng(4).standard_normal(N):
        mon.add(float(v))
    mon.observe(_estimate(float("nan"), "dropout", du=2e-3, du_std=1e-3))     # 2 sigma: fine
    assert mon.evaluate().level == OK
    mon.observe(_estimate(float("nan"), "dropout", du=-8e-3, du_std=1e-3))    # 8 sigma
    v = mon.evaluate()
    assert v.level == WARN and v.failed == ("disturbance",) and v.values["disturbance_nm"] == -8e-3
    off = InnovationMonitor(MonitorConfig(disturbance_z=0.0))
    off.observe(_estimate(float("nan"), "dropout", du=-8e-3, du_std=1e-3))
    assert off.evaluate().level == OK


def test_window_slides_and_collecting_is_ok():
    mon = InnovationMonitor(MonitorConfig(window=100, min_samples=50))
    for _ in range(49):
        mon.add(0.0)
    v = mon.evaluate()
    assert v.level == OK and "collecting" in v.message
    for _ in range(500):
        mon.add(3.0)        # the constant tail replaces every sample: a mean of 3
    assert np.array_equal(mon.window(), np.full(100, 3.0))
    mon.reset()
    assert mon.window().size == 0


def _estimate(nu, status="ok", diverged=False, du=0.0, du_std=1e-3):
    z = np.zeros(1)
    return Estimate(0.0, z, z, z, 0.0, 0.0, 0.0, du, du_std, nu * nu, status, diverged, z,
                    innovation_m=nu * 1e-5, normalized_innovation=nu)


def test_observe_counts_rejections_and_skips_dropouts():
    mon = InnovationMonitor()
    first = _estimate(0.5)
    mon.observe(first)
    mon.observe(first)          # the filter's answer to a re-sent sample: not twice
    mon.observe(_estimate(9.0, "outlier_rejected"))
    mon.observe(_estimate(float("nan"), "dropout"))
    mon.observe(_estimate(float("nan"), "dropout+diverged", diverged=True))
    assert (mon.accepted, mon.rejected, mon.reacquired) == (1, 1, 1)
    assert mon.window().tolist() == [0.5]
    mon.add_innovation(2e-5, 1e-10)
    assert mon.window()[-1] == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [dict(window=5), dict(min_samples=1), dict(warn_z=0.5),
                                 dict(error_nis_ratio=1.0), dict(lag=0),
                                 dict(disturbance_z=0.5), dict(error_reacquisitions=0),
                                 dict(window=100, min_samples=200)])
def test_bad_settings_are_refused_with_the_allowed_range(bad):
    with pytest.raises(MonitorError, match="must be|need 1 <="):
        MonitorConfig(**bad)


def test_filter_reports_its_normalised_innovation():
    from hasel_estimation.config import EstimatorConfig
    from hasel_estimation.ekf import HaselEKF
    from hasel_model import HaselModel, HaselParameters

    model = HaselModel(HaselParameters.default(4))
    for compiled in (True, False):
        ekf = HaselEKF(model, EstimatorConfig(), compiled=compiled)
        ekf.initialize_from_measurement(0.0, 0.0)
        ekf.step(1e-3, 0.0, True, 0.0)
        est = ekf.step(2e-3, 3e-5, True, 0.0)       # 30 um above the predicted tip
        assert est.innovation_m > 0 and est.normalized_innovation > 0
        assert est.normalized_innovation ** 2 == pytest.approx(est.nis)
        gone = ekf.step(3e-3, float("nan"), False, 0.0)
        assert math.isnan(gone.normalized_innovation) and math.isnan(gone.innovation_m)
