"""Dataset checks and derivations: NaN, time order, units, resampling, windows, splits."""
import numpy as np
import pytest

from hasel_identification import (
    DataError,
    Dataset,
    EmptyDataError,
    NaNSampleError,
    NonMonotonicTimeError,
    UnitError,
)


def _ds(n=101, dt=0.01, **kw):
    t = np.arange(n) * dt
    args = dict(t_s=t, voltage_v=8000 * (t > 0.2), tip_m=0.02 * (t > 0.25), name="d")
    args.update(kw)
    return Dataset(**args)


def test_nan_reports_channel_index_and_time():
    tip = 0.02 * np.ones(101)
    tip[37] = np.nan
    with pytest.raises(NaNSampleError, match=r"tip_m has 1 NaN.*#37 \(t=0\.37 s\)"):
        _ds(tip_m=tip)


def test_non_monotonic_time_says_where():
    t = np.arange(101) * 0.01
    t[50] = t[49]
    with pytest.raises(NonMonotonicTimeError, match=r"sample #50 .*sample #49"):
        _ds(t_s=t)


def test_shape_and_size_errors():
    with pytest.raises(EmptyDataError):
        Dataset(t_s=[0.0], voltage_v=[1.0], tip_m=[0.0])
    with pytest.raises(DataError, match="voltage_v has 3 samples"):
        Dataset(t_s=[0, 1, 2, 3], voltage_v=[1, 2, 3], tip_m=[0, 0, 0, 0])
    with pytest.raises(DataError, match="role"):
        _ds(role="training")


def test_unit_check_messages():
    _ds().check_units()  # plausible: kV and cm
    with pytest.raises(UnitError, match="probably millimetres"):
        _ds(tip_m=20.0 * np.ones(101)).check_units()
    with pytest.raises(UnitError, match="probably kV.*programming voltage.*gamma1"):
        _ds(voltage_v=8.0 * np.ones(101)).check_units()
    with pytest.raises(UnitError, match="millivolts"):
        _ds(voltage_v=8e6 * np.ones(101)).check_units()


def test_resample_uniform_and_interpolates():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 1, 200))
    d = Dataset(t_s=t, voltage_v=1000 * t, tip_m=0.01 * t)
    assert not d.is_uniform
    r = d.resample(0.005)
    assert r.is_uniform and r.dt_s == pytest.approx(0.005)
    assert r.t_s[0] == t[0] and r.t_s[-1] <= t[-1]
    np.testing.assert_allclose(r.tip_m, 0.01 * r.t_s, rtol=1e-9)  # linear data stays exact
    assert _ds().resample() is not None and _ds().resample().n_samples == 101
    with pytest.raises(DataError):
        d.resample(-1)


def test_window_keeps_warmup_and_split_scores_the_rest():
    d = _ds()
    w = d.window(0.3, 0.8)
    assert w.t_s[0] == 0.0 and w.t_s[-1] == pytest.approx(0.8)
    assert w.score_from_s == pytest.approx(0.3) and w.scored[0] == False  # noqa: E712
    w2 = d.window(0.3, 0.8, warmup=False)
    assert w2.t_s[0] == pytest.approx(0.3) and w2.score_from_s is None
    est, val = d.split(0.6)
    assert est.role == "estimation" and val.role == "validation"
    assert est.t_s[-1] == pytest.approx(0.6)
    assert val.t_s[0] == 0.0 and val.score_from_s == pytest.approx(0.6)
    assert np.sum(val.scored) + np.sum(est.scored) == d.n_samples + 1  # t=0.6 in both
    with pytest.raises(EmptyDataError):
        d.window(5.0, 6.0)
    with pytest.raises(DataError):
        d.split(1.5)
