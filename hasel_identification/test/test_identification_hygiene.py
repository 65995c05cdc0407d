"""Data hygiene: invalid samples and gaps masked (never interpolated and scored), known inputs
replayed or excluded, non-uniform sampling, paired single-column files, one reader and one error
type for both CLIs."""
import argparse

import numpy as np
import pytest

from hasel_identification import DataError, Dataset, UnitError, io, replay
from hasel_identification.simulation import simulate_tip
from hasel_model import HaselModel, HaselParameters
from hasel_model.fast import FastSimulator

DT = 1e-3


def _args(**kw):
    a = io.add_input_arguments(argparse.ArgumentParser()).parse_args([])
    for k, v in kw.items():
        setattr(a, k, v)
    return a


def _record(rng):
    """6 s at 1 kHz: steps, a torque disturbance 1.5-2.2 s, a laser dropout 2.6-3.1 s."""
    P = HaselParameters.default(2)
    t = np.arange(6001) * DT
    v = 8000.0 * (t >= 0.2) - 3000.0 * (t >= 1.0) + 4000.0 * (t >= 2.8)   # a jump inside the dropout
    du_t, du_v = np.array([0.0, 1.5, 2.2]), np.array([0.0, -0.004, 0.0])
    run = FastSimulator(P, (), rtol=1e-8).simulate(t, (t, v), d_u=(du_t, du_v))
    tip = run.tip_m + 5e-6 * rng.standard_normal(t.size)
    valid = ~((t >= 2.6) & (t < 3.1))
    tip = np.where(valid, tip, np.nan)
    ds = Dataset(t_s=t, voltage_v=v, tip_m=tip, valid=valid, name="gappy",
                 known_inputs={"d_u_nm": (du_t, du_v)})
    return P, ds, run.tip_m


def test_gap_and_disturbance_window_score_only_real_modelled_samples(tmp_path):
    rng = np.random.default_rng(7)
    P, ds, clean = _record(rng)
    bag = io.write_bag(tmp_path / "b", ds)
    r = io.load(bag)
    # the bag keeps the dropout as masked samples with their voltage, and the disturbance
    assert r.meta["invalid_tip"] == 500 and int(np.sum(~r.valid)) == 500
    assert "d_u_nm" in r.known_inputs and r.meta["disturbance_messages"] == 3
    np.testing.assert_array_equal(r.voltage_v, ds.voltage_v)          # a jump, not a ramp
    assert not np.any(r.scored & ~r.valid)
    # replayed: at the truth the scored residual is the sensor noise, and none is a masked sample
    rep = replay(r, HaselModel(P))
    res = rep.residual_m[r.scored]
    assert np.all(np.isfinite(res)) and res.size == 6001 - 500
    assert np.std(res) == pytest.approx(5e-6, rel=0.15)
    # without the disturbance the same window would be scored as model error
    bare = r.replace(known_inputs={})
    assert np.max(np.abs(replay(bare, HaselModel(P)).residual_m[bare.scored])) > 50 * 5e-6
    # excluded instead: the window and its settling time are masked, the rest is noise
    ex = io.load_records([bag], _args(known_inputs="exclude"))[0]          # settle 2 s
    assert ex.meta["known_inputs"]["policy"] == "excluded" and not ex.known_inputs
    t = ex.t_s
    assert not np.any(ex.scored & (t >= 1.5) & (t < 4.2)) and np.all(ex.scored[t >= 4.2])
    assert np.sum(ex.scored) == 6001 - 500 - int(np.sum((t >= 1.5) & (t < 4.2) & r.valid))
    res = replay(ex, HaselModel(P)).residual_m[ex.scored]
    assert np.std(res) == pytest.approx(5e-6, rel=0.15)
    h = ex.hygiene()
    assert h["invalid_tip"] == 500 and h["known_inputs"]["policy"] == "excluded"
    assert "excluded" in ex.hygiene_text() and "masked" in ex.hygiene_text()


def test_resample_never_interpolates_across_invalid_samples_or_gaps():
    rng = np.random.default_rng(1)
    _P, ds, _clean = _record(rng)
    r = ds.resample(2e-3)
    bad = (r.t_s >= 2.6 - 2e-3) & (r.t_s < 3.1)
    assert not np.any(r.valid[(r.t_s > 2.6) & (r.t_s < 3.1)])
    assert np.all(np.isnan(r.tip_m[~r.valid])) and not np.any(r.scored[bad & ~r.valid])
    # a time gap (samples missing, as a dropped stream): held voltage, masked tip, settling unscored
    keep = (ds.t_s < 2.6) | (ds.t_s >= 3.1)
    g = Dataset(t_s=ds.t_s[keep], voltage_v=ds.voltage_v[keep], tip_m=ds.tip_m[keep], name="g",
                gap_settle_s=0.2)
    assert g.gaps() == [(pytest.approx(2.599), pytest.approx(3.1))]
    assert not np.any(g.scored & (g.t_s >= 3.1) & (g.t_s < 3.3)) and g.scored[-1]
    rg = g.resample(1e-3)
    in_gap = (rg.t_s > 2.6) & (rg.t_s < 3.1)
    assert not np.any(rg.valid[in_gap])
    assert np.all(rg.voltage_v[in_gap] == g.voltage_v[np.searchsorted(g.t_s, 2.599)])  # held, no ramp


def test_non_uniform_sampling_is_simulated_at_the_recorded_times():
    P = HaselParameters.default(1)
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 2000))
    t -= t[0]
    v = 7000.0 * (t > 0.3)
    ds = Dataset(t_s=t, voltage_v=v, tip_m=np.zeros_like(t), name="nu")
    assert not ds.is_uniform
    tip, _ = simulate_tip(HaselModel(P), ds)
    ref = FastSimulator(P, (), rtol=1e-9).simulate(t, (t, v)).tip_m
    np.testing.assert_allclose(tip, ref, atol=5e-6)


def test_paired_single_column_files_with_an_explicit_rate(tmp_path):
    n = 600
    x_mm = 5.0 * (1 - np.exp(-np.arange(n) / 30.0))
    u = np.full(n, 6000.0)
    (tmp_path / "pos.txt").write_text("\n".join(f"{x:.6f}" for x in x_mm) + "\n")
    (tmp_path / "volt.txt").write_text("# voltage in V\n" + "\n".join(f"{x:.1f}" for x in u) + "\n")
    spec = f"tip_m={tmp_path / 'pos.txt'},voltage_v={tmp_path / 'volt.txt'}"
    ds = io.load_records([spec], _args(rate=100.0, scale="tip_m=1e-3"))[0]
    assert ds.n_samples == n and ds.t_s[-1] == pytest.approx((n - 1) / 100.0)
    np.testing.assert_allclose(ds.tip_m, x_mm * 1e-3, rtol=1e-5, atol=1e-12)
    assert any("100 Hz" in a for a in ds.meta["assumed"])
    assert any("times 0.001" in line for line in io.describe(ds))
    with pytest.raises(DataError, match="--rate"):
        io.load_records([spec], _args(scale="tip_m=1e-3"))
    with pytest.raises(UnitError, match="millimetres"):       # mm without --scale: said so
        io.load_records([spec], _args(rate=100.0))
    (tmp_path / "short.txt").write_text("1\n2\n")
    with pytest.raises(DataError, match="differ in length"):
        io.load({"tip_m": tmp_path / "short.txt", "voltage_v": tmp_path / "volt.txt"}, rate_hz=100.0)


def test_diagnosis_reader_is_identifications_reader(tmp_path):
    from hasel_diagnosis import data as ddata

    assert ddata.DataError is DataError                      # one error type
    t = np.arange(400) * 1e-3
    v = 8.0 * (t > 0.1)                                      # kV, as a DAQ column might hold
    tip = 0.01 * (t > 0.12)
    f = tmp_path / "rig.csv"
    f.write_text("# rig export\ntime;U_kV;x_mm\n" + "\n".join(
        f"{a};{b};{c * 1e3}" for a, b, c in zip(t, v, tip, strict=True)) + "\n")
    with pytest.raises(UnitError, match="probably kV"):      # a clear message, not a ConvergenceError
        ddata.load_record(f, columns="t_s=time,voltage_v=U_kV,tip_m=x_mm", scale="tip_m=1e-3")
    rec = ddata.load_record(f, columns="t_s=time,voltage_v=U_kV,tip_m=x_mm",
                            scale="tip_m=1e-3,voltage_v=1e3")
    np.testing.assert_allclose([rec.voltage_v.max(), rec.tip_m.max()], [8000.0, 0.01])
    with pytest.raises(UnitError):                           # the same 0.2 m tip limit as identify
        ddata.Record(t, 1000 * v, np.full(t.size, 0.3))
