"""The controller's supervisor (hasel_control.supervisor): modes, staleness against the
measured input rate, dt clamp, decimation, output supervision. No ROS."""
import math

import numpy as np
import pytest

from hasel_control.supervisor import (
    RATE_WINDOW,
    Supervisor,
    SupervisorConfig,
    SupervisorConfigError,
    output_state,
)

PERIOD = 0.002   # 500 Hz


def run_stream(sup, times, period=PERIOD, setpoint=True):
    """Feed estimates stamped ``times`` (arriving at their stamps) and tick the timer every
    ``period`` as the node does; returns the decisions of the published commands made
    from the second estimate on (before it the input period is unknown)."""
    decisions = []
    events = sorted([(t, "est") for t in times]
                    + [(k * period, "tick") for k in range(int(times[-1] / period) + 2)])
    for t, kind in events:
        if kind == "est":
            if sup.estimate(t):
                decisions.append((t, sup.decide(t, setpoint)))
        elif sup.timer_due(t):
            decisions.append((t, sup.decide(t, setpoint)))
    return [d for t, d in decisions if t >= times[1]]


def flips(decisions):
    modes = [d.mode for d in decisions]
    return sum(1 for a, b in zip(modes, modes[1:], strict=False) if a != b)


def test_starts_stale_then_idle_then_running():
    sup = Supervisor(SupervisorConfig(rate_hz=500.0))
    d = sup.decide(0.0, has_setpoint=True)
    assert d.mode == "stale" and not d.run_law and "no state estimate yet" in d.reason
    assert sup.estimate(0.001)
    assert sup.decide(0.001, has_setpoint=False).mode == "idle"
    d = sup.decide(0.001, has_setpoint=True)
    assert d.mode == "running" and d.run_law and d.reason == "" and d.log.startswith("running")


@pytest.mark.parametrize("rate_hz", [1000.0, 200.0, 50.0, 10.0])
def test_a_steady_slower_stream_does_not_flap(rate_hz):
    """Issue 19: a slower estimate stream must not make the controller flap between stale
    and running; the stale timeout follows the measured input period."""
    sup = Supervisor(SupervisorConfig(rate_hz=500.0, stale_timeout_s=0.05, stale_periods=5.0))
    rng = np.random.default_rng(7)
    dt_in = 1.0 / rate_hz
    times = np.cumsum(dt_in * (1.0 + 0.2 * rng.uniform(-1, 1, size=int(4.0 * rate_hz))))
    decisions = run_stream(sup, list(times))
    # from the second estimate on (the period is then known) the mode stays running
    assert {d.mode for d in decisions} == {"running"}, {d.mode for d in decisions}
    assert sup.input_period_s == pytest.approx(dt_in, rel=0.1)
    assert sup.stale_timeout_s == pytest.approx(max(0.05, 5 * sup.input_period_s))


def test_the_fixed_timeout_alone_would_flap():
    """The property above is the rule's doing: with the fixed 50 ms the 15 Hz stream flaps."""
    times = [k / 15.0 for k in range(1, 60)]
    fixed = Supervisor(SupervisorConfig(stale_periods=1e-9))       # timeout = 50 ms always
    assert flips(run_stream(fixed, times)) > 50
    relative = Supervisor(SupervisorConfig())
    assert flips(run_stream(relative, times)) == 0


def test_a_stream_that_stops_is_stale_after_the_timeout():
    sup = Supervisor(SupervisorConfig(stale_timeout_s=0.05))
    times = [k * 0.001 for k in range(1, 501)]            # 1 kHz for 0.5 s, then nothing
    run_stream(sup, times)
    t_last = times[-1]
    assert not sup.timer_due(t_last + 0.049)
    assert sup.timer_due(t_last + 0.051)
    d = sup.decide(t_last + 0.051, True)
    assert d.mode == "stale" and d.reset and "ms old" in d.reason
    # one gap does not stretch the timeout: the median ignores it
    sup.estimate(t_last + 0.3)
    assert sup.stale_timeout_s == pytest.approx(0.05)


def test_input_period_is_a_median_of_the_recent_intervals():
    sup = Supervisor()
    assert sup.input_period_s is None
    t = 0.0
    for _ in range(RATE_WINDOW + 10):
        t += 0.01
        sup.estimate(t)
    for _ in range(RATE_WINDOW // 2 - 1):                 # a minority of long gaps
        t += 0.5
        sup.estimate(t)
    assert sup.input_period_s == pytest.approx(0.01)
    sup.estimate(t - 1.0)                                  # an older stamp: no interval
    assert sup.input_period_s == pytest.approx(0.01)


def test_dt_is_the_stamp_interval_clamped_to_half_and_two_periods():
    sup = Supervisor(SupervisorConfig(rate_hz=500.0))
    dts = []
    for t in (0.0, 0.002, 0.0045, 0.0047, 0.020):          # 2, 2.5, 0.2, 15.3 ms
        sup.estimate(t)
        dts.append(sup.decide(t, True).dt_s)
    assert dts == pytest.approx([PERIOD, 0.002, 0.0025, 0.5 * PERIOD, 2 * PERIOD])


def test_estimate_trigger_decimates_on_the_period_grid():
    sup = Supervisor(SupervisorConfig(rate_hz=500.0, trigger="estimate"))
    stamps = [k * 0.001 for k in range(20)]                # 1 kHz -> every second one
    due = [sup.estimate(t) for t in stamps]
    assert due == [k % 2 == 0 for k in range(20)]
    timer = Supervisor(SupervisorConfig(trigger="timer"))
    assert not timer.estimate(0.0) and timer.timer_due(0.0)


def test_rejected_estimate_is_invalid_until_a_valid_one_and_resets_the_integral():
    sup = Supervisor()
    sup.estimate(0.0)
    assert sup.decide(0.0, True).mode == "running"
    sup.reject("rejected state estimate: estimate has n = 3")
    assert sup.timer_due(0.001)
    d = sup.decide(0.001, True)
    assert d.mode == "invalid_state" and d.reset and "n = 3" in d.reason and not d.run_law
    d = sup.decide(0.002, True)
    assert d.mode == "invalid_state" and not d.reset and d.log == ""
    sup.estimate(0.003)
    assert sup.decide(0.003, True).mode == "running"


def test_a_law_failure_replaces_the_running_decision():
    sup = Supervisor()
    sup.estimate(0.0)
    d = sup.decide(0.0, True)
    d2 = sup.law_failed(d, "non-finite state")
    assert d2.mode == "invalid_state" and d2.reset and not d2.run_law
    assert sup.decide(0.001, True).mode == "invalid_state"
    sup.estimate(0.002)
    assert sup.decide(0.002, True).mode == "running"


@pytest.mark.parametrize("flags, state", [((True, False, False), "armed"),
                                          ((False, False, False), "disarmed"),
                                          ((True, True, False), "faulted"),
                                          ((False, True, True), "estop")])
def test_output_state(flags, state):
    assert output_state(*flags) == state


def test_output_down_stops_the_law_until_armed_again():
    """Issue 19: the controller reports the output's state, stops integrating while the
    output is down, and runs again only once the output reports armed (an explicit call)."""
    sup = Supervisor()
    sup.estimate(0.0)
    assert sup.output == "unknown"
    assert sup.decide(0.0, True).mode == "running"          # unknown: the law runs
    sup.output_status(armed=True, fault=False, estop_latched=False)
    assert sup.decide(0.001, True).mode == "running"
    sup.output_status(armed=False, fault=True, estop_latched=False, reason="watchdog")
    sup.estimate(0.002)
    d = sup.decide(0.002, True)
    assert d.mode == "output_down" and d.reset and not d.run_law
    assert "faulted" in d.reason and "watchdog" in d.reason
    # a fault is still reported while the estimates keep coming; reset alone is not enough
    for k, (armed, fault) in enumerate([(False, True), (False, False)]):
        sup.output_status(armed=armed, fault=fault, estop_latched=False)
        sup.estimate(0.004 + 0.002 * k)
        assert sup.decide(0.004 + 0.002 * k, True).mode == "output_down"
    sup.output_status(armed=True, fault=False, estop_latched=False)   # the user armed it
    sup.estimate(0.010)
    d = sup.decide(0.010, True)
    assert d.mode == "running" and d.run_law and not d.reset


def test_output_down_ranks_above_the_estimate_modes():
    sup = Supervisor()
    sup.output_status(armed=False, fault=False, estop_latched=True)
    assert sup.decide(0.0, True).mode == "output_down"        # also with no estimate yet
    sup.reject("bad")
    assert sup.decide(0.0, False).mode == "output_down"


def test_status_every_kth_command_and_on_every_mode_change():
    sup = Supervisor(SupervisorConfig(status_decimation=10))
    modes = ["stale"] * 25 + ["running"] * 25 + ["idle"]
    due = [k for k, m in enumerate(modes) if sup.commanded(m)]
    assert due == [0, 9, 19, 25, 29, 39, 49, 50]
    assert sup.commands == len(modes)


@pytest.mark.parametrize("kw", [{"rate_hz": 0.0}, {"stale_timeout_s": -1.0},
                                {"stale_periods": math.nan}, {"status_decimation": 0},
                                {"status_decimation": 2.0}, {"trigger": "sometimes"}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(SupervisorConfigError, match=next(iter(kw))):
        SupervisorConfig(**kw)


def _estimate(n=4, **override):
    from types import SimpleNamespace
    fields = {k: [0.01 * (i + 1) for i in range(n)] for k in
              ("theta_rad", "l_p_m", "p_nms", "phi_wb", "q_c")}
    fields.update(override)
    return SimpleNamespace(n=n, **fields)


def test_state_from_estimate_orders_the_blocks_and_rejects_bad_ones():
    from hasel_control.supervisor import EstimateError, state_from_estimate
    x = state_from_estimate(_estimate(), 4)
    assert x.shape == (20,) and x[0] == 0.01 and x[19] == 0.04
    with pytest.raises(EstimateError, match="n = 3"):
        state_from_estimate(_estimate(n=3), 4)
    with pytest.raises(EstimateError, match="theta_rad has 3 entries"):
        state_from_estimate(_estimate(theta_rad=[0.0] * 3), 4)
    with pytest.raises(EstimateError, match="q_c"):
        state_from_estimate(_estimate(q_c=[0.0, math.nan, 0.0, 0.0]), 4)
