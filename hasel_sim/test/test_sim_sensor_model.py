"""Sensor model: noise level, quantisation step, latency, range flags, config round trip."""
import math

import numpy as np
import pytest

from hasel_sim.sensor_model import ChannelConfig, DelayLine, SensorConfig, SensorModel


def test_defaults_give_documented_resolution_and_noise():
    c = SensorConfig()
    assert c.tip.lsb_si == pytest.approx(20.0 / 65536 * 2.5e-3)        # 0.76 um
    assert c.tip.noise_si_rms == pytest.approx(math.hypot(0.5e-6, 2.5e-6))
    assert c.voltage.lsb_si == pytest.approx(20.0 / 65536 * 1000.0)    # 0.31 V


def test_noise_and_quantisation_statistics():
    sm = SensorModel(SensorConfig(), seed=1)
    tips = np.array([sm.sample(k * 1e-3, tip_m=0.02, voltage_v=5000.0, current_a=0.0).tip_m
                     for k in range(4000)])
    lsb = sm.config.tip.lsb_si
    offs = (tips - sm.config.tip.offset_si) / lsb
    assert np.allclose(offs, np.round(offs), atol=1e-6)                  # on the ADC grid
    assert abs(tips.mean() - 0.02) < 3 * sm.config.tip.noise_si_rms / math.sqrt(4000) + lsb
    assert tips.std() == pytest.approx(math.hypot(sm.config.tip.noise_si_rms, lsb / math.sqrt(12)),
                                       rel=0.08)


def test_latency_delays_by_the_configured_time():
    cfg = SensorConfig.ideal()
    cfg = SensorConfig(tip=ChannelConfig(scale_si_per_v=1.0, adc_bits=0, latency_s=3e-3,
                                         input_range_v=1e9, valid_range_v=1e9),
                       voltage=cfg.voltage, current=cfg.current)
    sm = SensorModel(cfg)
    out = [sm.sample(k * 1e-3, tip_m=float(k), voltage_v=0.0, current_a=0.0).tip_m
           for k in range(10)]
    assert out[:4] == [0.0, 0.0, 0.0, 0.0] and out[4:] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_out_of_range_and_unwired_current_are_flagged():
    sm = SensorModel(SensorConfig(current_wired=False), seed=0)
    r = sm.sample(0.0, tip_m=0.05, voltage_v=0.0, current_a=1.0)     # beyond 41 mm
    assert not r.tip_valid and not r.current_valid
    sm.sample(5e-3, tip_m=0.01, voltage_v=0.0, current_a=0.0)
    assert sm.sample(10e-3, tip_m=0.01, voltage_v=0.0, current_a=0.0).tip_valid   # after latency
    sm.sample(15e-3, tip_m=math.nan, voltage_v=0.0, current_a=0.0)
    assert not sm.sample(20e-3, tip_m=math.nan, voltage_v=0.0, current_a=0.0).tip_valid


def test_flat_round_trip_and_validation():
    c = SensorConfig.from_flat({"tip_noise_v_rms": 2e-3, "current_wired": False})
    assert c.tip.noise_v_rms == 2e-3 and not c.current_wired
    assert SensorConfig.from_flat(c.to_flat()) == c
    with pytest.raises(KeyError, match="allowed"):
        SensorConfig.from_flat({"tip_nosie_v_rms": 1.0})
    with pytest.raises(ValueError, match="adc_bits"):
        ChannelConfig(scale_si_per_v=1.0, adc_bits=40)
    with pytest.raises(ValueError, match="> 0"):
        ChannelConfig(scale_si_per_v=0.0)
    with pytest.raises(LookupError):
        DelayLine(0.0).delayed(0.0)


def test_block_noise_draws_equal_one_draw_at_a_time():
    """The sensor model's block-wise noise gives exactly the readings of drawing each
    normal from the seeded generator in turn (as ChannelConfig.measure does when given
    the generator itself), across a block boundary."""
    cfg = SensorConfig()
    sm = SensorModel(cfg, seed=11)
    rng = np.random.default_rng(11)
    lines = {name: DelayLine(getattr(cfg, name).latency_s)
             for name in ("tip", "voltage", "current")}
    for k in range(3000):          # 3 channels x 2 draws: > 4096 draws
        t = k * 1e-3
        vals = {"tip": 0.01 + 1e-5 * k, "voltage": 5.0 * k, "current": 1e-4}
        got = sm.sample(t, tip_m=vals["tip"], voltage_v=vals["voltage"], current_a=vals["current"])
        want = {}
        for name, v in vals.items():
            lines[name].push(t, v)
            want[name] = getattr(cfg, name).measure(lines[name].delayed(t), rng)
        assert (got.tip_m, got.tip_valid) == want["tip"]
        assert got.voltage_v == want["voltage"][0]
        assert (got.current_a, got.current_valid) == want["current"]
