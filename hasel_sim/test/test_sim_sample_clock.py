"""The real-time sim's sample stamps: regular, strictly increasing, on ROS time."""
import numpy as np
import pytest

from hasel_sim.sample_clock import SampleClock

EPOCH_NS = 1_798_000_000 * 10**9


def test_a_preemption_between_the_clock_reads_does_not_move_a_stamp():
    # ticks due every 1 ms, run in bursts; the ROS clock is read up to 3 ms before the
    # monotonic one (a preemption between the two reads): the old formula
    # ros_now - (mono_now - due) then put a stamp before its predecessor
    rng = np.random.default_rng(0)
    clock, stamps, old = SampleClock(), [], []
    for k in range(20_000):
        due = 100.0 + 1e-3 * k
        mono = due + rng.uniform(0.0, 4e-3)             # run late, in bursts
        gap = rng.uniform(0.0, 3e-3) if rng.random() < 0.01 else 0.0
        ros_ns = EPOCH_NS + int((mono - gap) * 1e9)     # read `gap` before `mono`
        stamps.append(clock.stamp_ns(ros_ns, mono, due))
        old.append(ros_ns - int((mono - due) * 1e9))
    d = np.diff(np.array(stamps))
    assert (d > 0).all()
    assert np.allclose(d, 1e6, atol=1)                  # the due times: 1 ms apart (1 ns)
    assert (np.diff(np.array(old)) <= 0).any()         # the old formula did go back here
    assert clock.syncs == 1


def test_a_system_clock_step_resyncs_and_never_goes_back():
    clock = SampleClock(resync_s=0.05)
    a = clock.stamp_ns(EPOCH_NS + 10**9, 1.0, 1.0)
    b = clock.stamp_ns(EPOCH_NS + 2 * 10**9 - 10**9, 2.0, 2.0)   # ROS time stepped back 1 s
    assert clock.syncs == 2 and b == a + 1                         # not back: +1 ns
    c = clock.stamp_ns(EPOCH_NS + 3 * 10**9 - 10**9, 3.0, 3.0)
    assert c - b == pytest.approx(10**9, abs=2)                    # then regular again


def test_a_sample_outside_a_tick_is_stamped_now_and_due_is_never_in_the_future():
    clock = SampleClock()
    now = clock.stamp_ns(EPOCH_NS + 5 * 10**9, 5.0, None)
    assert now == EPOCH_NS + 5 * 10**9
    later = clock.stamp_ns(EPOCH_NS + 6 * 10**9, 6.0, 7.0)      # due after now: now
    assert later == EPOCH_NS + 6 * 10**9


def test_resync_must_be_positive():
    with pytest.raises(ValueError, match="resync_s"):
        SampleClock(resync_s=0.0)
