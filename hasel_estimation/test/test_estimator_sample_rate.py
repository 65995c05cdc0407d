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


def _follow(rate, stamps, dt_s):
    """Feed stamps; returns the advised steps."""
    return feed(rate, stamps, dt_s)[1]


@pytest.mark.parametrize("dt0", [1e-3, 2e-3])
def test_a_jittery_stream_at_a_constant_rate_changes_the_step_at_most_once(dt0):
    # issue 27: 60 s of a 1 kHz stream, +-15 % jitter, runs of dropped samples (a loaded
    # subscriber) and now and then a late sample followed by an early one: the step in
    # use is changed once when it does not match, never when it does
    rng = np.random.default_rng(27)
    t, stamps = 0.0, []
    for k in range(60_000):
        t += 1e-3 * (1.0 + 0.15 * rng.uniform(-1, 1))
        late = 1e-3 * rng.exponential(0.3) if rng.uniform() < 0.02 else 0.0
        burst = (k // 700) % 3 == 1
        if not (burst and rng.uniform() < 0.5):
            stamps.append(t + late)
    advice = _follow(SampleRate(), np.maximum.accumulate(stamps), dt0)
    assert len(advice) == (0 if dt0 == 1e-3 else 1), advice
    assert all(a == pytest.approx(1e-3, rel=SampleRate().tolerance) for a in advice)


def _flapping_stream(seconds, period_s=1e-3, phase_s=2.0, skip=3):
    """A 1 kHz stream seen by an estimator that alternately keeps up (every sample) and
    falls behind (every ``skip``-th sample) for ``phase_s`` each."""
    stamps = []
    for k in range(int(seconds / period_s)):
        t = k * period_s
        behind = int(t / phase_s) % 2 == 1
        if not behind or k % skip == 0:
            stamps.append(t)
    return stamps


def test_a_flapping_stream_changes_the_step_a_bounded_number_of_times():
    # the churn's mechanism: behind at 1 ms steps, caught up at 3 ms, behind again...
    stamps = _flapping_stream(120.0)
    unbounded = _follow(SampleRate(hold_s=0.0, max_hold_s=0.0), stamps, 1e-3)
    assert len(unbounded) > 40             # without the hold the step flaps with the stream
    rate = SampleRate()
    bounded = _follow(rate, stamps, 1e-3)
    # each flap back doubles the hold (2 s .. 60 s): log2(60 / 2) + 120 / 60 + 1 changes
    assert 1 <= len(bounded) <= 9, bounded
    assert rate.changes == len(bounded) and rate.hold_s == rate.max_hold_s


def test_a_real_change_of_rate_is_followed_within_the_hold():
    # after a flap back the hold is long; a genuinely new rate resets it
    stamps = list(np.arange(1, 4001) * 1e-3)                        # 4 s at 1 kHz
    stamps += list(stamps[-1] + np.arange(1, 3001) * 2e-3)          # 6 s at 500 Hz
    stamps += list(stamps[-1] + np.arange(1, 5001) * 0.25e-3)       # 1.25 s at 4 kHz
    advice = _follow(SampleRate(), stamps, 1e-3)
    assert advice == [pytest.approx(2e-3), pytest.approx(0.25e-3)]


def test_bad_hold():
    with pytest.raises(ValueError, match="hold_s"):
        SampleRate(hold_s=5.0, max_hold_s=1.0)
