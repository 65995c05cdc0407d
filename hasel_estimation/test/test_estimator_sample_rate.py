"""hasel_estimation.sample_rate: the filter's step follows the measurement rate (issue 19)."""
import numpy as np
import pytest

from hasel_estimation.sample_rate import SampleRate


def feed(rate, stamps, dt_s):
    advice = []
    for t in stamps:
        new = rate.add(t, dt_s)
        if new is not None:
            advice.append(new)
            dt_s = new
    return dt_s, advice


@pytest.mark.parametrize("hz", [457.0, 200.0, 2000.0])
def test_dt_follows_a_jittery_stream_once(hz):
    rng = np.random.default_rng(3)
    stamps = np.cumsum((1.0 / hz) * (1.0 + 0.15 * rng.uniform(-1, 1, 3000)))
    dt, advice = feed(SampleRate(), stamps, 1e-3)
    assert dt == pytest.approx(1.0 / hz, rel=0.03)
    assert len(advice) == 1, advice       # one change, no hunting afterwards


def test_a_matching_rate_changes_nothing():
    stamps = np.arange(1, 2000) * 1e-3
    assert feed(SampleRate(), stamps, 1e-3) == (1e-3, [])


def test_dropouts_and_repeated_stamps_do_not_move_the_median():
    stamps = list(np.arange(1, 500) * 2e-3)
    stamps = stamps[:100] + stamps[100:] * 1          # repeated stamp ignored below
    noisy = []
    for k, t in enumerate(stamps):
        if k % 10 == 3:
            continue                                   # 10 % dropped samples
        noisy.append(t)
        if k % 7 == 0:
            noisy.append(t)                            # a stamp that does not advance
    dt, advice = feed(SampleRate(), noisy, 2e-3)
    assert advice == [] and dt == 2e-3


def test_no_advice_before_min_samples():
    rate = SampleRate(window=16, min_samples=8)
    advice = [rate.add(k * 5e-3, 1e-3) for k in range(9)]
    assert advice[:8] == [None] * 8 and advice[8] == pytest.approx(5e-3)
    assert rate.add(float("nan"), 1e-3) is None


@pytest.mark.parametrize("kw", [{"window": 4, "min_samples": 8}, {"tolerance": 0.0}])
def test_bad_settings(kw):
    with pytest.raises(ValueError):
        SampleRate(**kw)


def test_advice_comes_at_most_once_per_window():
    # a loaded machine: the interval wanders across the 10 % edge block by block; each
    # advice needs a fresh window (min_samples intervals) measured after the last one
    rng = np.random.default_rng(5)
    blocks = [np.full(20, 1e-3 * (1.0 + (0.25 if k % 2 else 0.0))) for k in range(100)]
    intervals = np.concatenate(blocks) * (1.0 + 0.02 * rng.uniform(-1, 1, 2000))
    stamps = np.cumsum(intervals)
    rate, dt, at = SampleRate(), 1e-3, []
    for k, t in enumerate(stamps):
        new = rate.add(t, dt)
        if new is not None:
            at.append(k)
            dt = new
    assert at, "a 25 % change is followed"
    assert np.all(np.diff(at) >= rate.min_samples), at


@pytest.mark.parametrize("drop_fraction", [0.3, 0.6])
def test_runs_of_dropped_samples_do_not_change_the_period(drop_fraction):
    # a subscriber that falls behind loses runs of samples: 2-4 ms gaps in a 1 kHz stream,
    # sometimes for most of a window; the period is still 1 ms
    rng = np.random.default_rng(11)
    t, stamps = 0.0, []
    for k in range(4000):
        t += 1e-3 * (1.0 + 0.02 * rng.uniform(-1, 1))
        burst = (k // 100) % 2 == 1                   # every other 100 ms: heavy drops
        if not (burst and rng.uniform() < drop_fraction):
            stamps.append(t)
    gaps = np.diff(stamps)
    # the stream really has runs of drops: a plain median over 64 intervals moves > 10 %
    plain = max(np.median(gaps[i:i + 64]) for i in range(0, gaps.size - 64, 16))
    assert plain > 1.1e-3 or drop_fraction < 0.5
    dt, advice = feed(SampleRate(), stamps, 1e-3)
    assert advice == [] and dt == 1e-3
