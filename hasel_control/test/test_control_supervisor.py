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
    # the law was running: the first reaction is the hold (issue 27), the integral kept
    assert d.mode == "hold" and not d.reset and not d.run_law and "ms old" in d.reason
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
                                {"stale_hold_s": -0.1}, {"stale_hold_s": math.inf},
                                {"stale_ramp_v_per_s": 0.0},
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


# ---------------------------------------------------------------- riding through a stall
HOLD_S, RAMP = 0.5, 2000.0


def _running_at(t_end=0.1, voltage=8000.0, period=0.001, **cfg):
    """A supervisor that ran the law on 1 kHz estimates up to ``t_end`` (last command
    ``voltage``); returns it and the last stamp."""
    sup = Supervisor(SupervisorConfig(stale_hold_s=HOLD_S, stale_ramp_v_per_s=RAMP, **cfg))
    t = 0.0
    for k in range(int(round(t_end / period)) + 1):
        t = k * period
        if sup.estimate(t):
            d = sup.decide(t, True)
            assert d.mode == "running"
            sup.commanded(d.mode, voltage)
    return sup, t


def _stall(sup, t_last, until_s, tick=0.002):
    """Timer ticks after the last estimate up to ``t_last + until_s``: the decisions."""
    out = []
    t = t_last
    while t < t_last + until_s:
        t += tick
        if sup.timer_due(t):
            d = sup.decide(t, True)
            sup.commanded(d.mode, d.voltage_v)
            out.append((t - t_last, d))
    return out


@pytest.mark.parametrize("voltage", [8000.0, -3000.0, 0.0])
def test_a_short_stall_holds_the_last_command_and_freezes_the_integral(voltage):
    """Issue 27: a stale estimate within the hold repeats the law's last voltage (no 0 V
    step), does not reset the integral and counts one hold episode."""
    sup, t_last = _running_at(voltage=voltage)
    decisions = _stall(sup, t_last, HOLD_S - 0.01)
    assert decisions, "the timer must command while the estimate is stale"
    assert {d.mode for _, d in decisions} == {"hold"}
    assert all(d.voltage_v == voltage and not d.run_law and not d.reset for _, d in decisions)
    assert "holding the last command" in decisions[0][1].reason
    assert decisions[0][1].log == "", "a ride-through is counted, not logged"
    assert sup.episodes["hold"] == 1 and sup.episodes["stale"] == 0
    # the stream comes back: running, integral kept (no reset), dt clamped to 2 periods
    sup.estimate(t_last + HOLD_S)
    d = sup.decide(t_last + HOLD_S, True)
    assert d.mode == "running" and d.run_law and not d.reset and d.log == ""
    assert d.dt_s == pytest.approx(2 * PERIOD)


@pytest.mark.parametrize("voltage", [8000.0, -3000.0])
def test_a_longer_stall_ramps_down_at_the_safe_rate_then_stale(voltage):
    """Beyond the hold the command moves to 0 V at stale_ramp_v_per_s (no step), never
    away from 0 V, then 'stale' at 0 V with the integral reset."""
    sup, t_last = _running_at(voltage=voltage)
    ramp_s = abs(voltage) / RAMP
    decisions = _stall(sup, t_last, HOLD_S + ramp_s + 0.1)
    modes = [d.mode for _, d in decisions]
    # hold, then ramp_down, then stale, each once, in that order
    assert [m for k, m in enumerate(modes) if k == 0 or modes[k - 1] != m] == \
        ["hold", "ramp_down", "stale"]
    ramp = [(s, d) for s, d in decisions if d.mode == "ramp_down"]
    for since, d in ramp:
        expected = abs(voltage) - RAMP * (since - HOLD_S)
        assert abs(d.voltage_v) == pytest.approx(expected, abs=1e-6)
        assert math.copysign(1.0, d.voltage_v) == math.copysign(1.0, voltage)
        assert not d.reset
    volts = [abs(d.voltage_v) for _, d in decisions]
    assert all(b <= a for a, b in zip(volts, volts[1:], strict=False)), "never away from 0 V"
    steps = np.diff(volts)
    assert np.max(np.abs(steps)) <= RAMP * 0.002 + 1e-6, "no step: the rate is the limit"
    first_stale = next(d for _, d in decisions if d.mode == "stale")
    assert first_stale.voltage_v == 0.0 and first_stale.reset
    assert sup.episodes["hold"] == sup.episodes["ramp_down"] == sup.episodes["stale"] == 1


@pytest.mark.parametrize("late_age_s", [0.06, 0.3])
def test_late_estimates_do_not_stretch_the_hold(late_age_s):
    """Estimates that keep arriving late (each older than the stale timeout) update the
    newest stamp but never run the law: the hold still ends stale_hold_s after the estimate
    the held voltage came from (the bound of the safety contract)."""
    sup, t_last = _running_at()
    t, ramp_seen, seen = t_last, False, set()
    while t < t_last + HOLD_S + 0.2:
        t += 0.002
        if t - late_age_s > t_last:                 # a newer estimate, late_age_s old
            sup.estimate(t - late_age_s)
        d = sup.decide(t, True) if sup.timer_due(t) else None
        if d is None:                               # (still within the stale timeout)
            continue
        sup.commanded(d.mode, d.voltage_v)
        assert not d.run_law
        if abs(t - t_last - HOLD_S) < 1e-6:        # the boundary itself: either
            assert d.mode in ("hold", "ramp_down")
        elif t - t_last > HOLD_S:
            assert d.mode == "ramp_down", (t - t_last, d.mode)
            ramp_seen = True
        else:
            assert d.mode == "hold"
        seen.add(d.mode)
    assert ramp_seen and seen == {"hold", "ramp_down"}
    assert sup.age_s(t) == pytest.approx(late_age_s, abs=0.003)   # the stream did arrive


@pytest.mark.parametrize("first", ["idle", "stale", "invalid_state", "output_down"])
def test_nothing_to_hold_is_stale_at_0_v(first):
    """Only a running law is held: a stall after idle, after no estimate, after a rejected
    estimate or with the output down gives 0 V at once."""
    sup = Supervisor(SupervisorConfig(stale_hold_s=HOLD_S))
    if first != "stale":
        sup.estimate(0.0)
    if first == "invalid_state":
        sup.reject("bad")
    if first == "output_down":
        sup.output_status(armed=False, fault=True, estop_latched=False)
    d0 = sup.decide(0.0, first != "idle")
    assert d0.mode == first
    sup._invalid = ""
    sup.output_status(armed=True, fault=False, estop_latched=False)
    d = sup.decide(0.1, True)
    assert d.mode == "stale" and d.voltage_v == 0.0 and not d.run_law


def test_invalid_state_during_a_hold_resets_and_commands_0_v():
    sup, t_last = _running_at()
    assert _stall(sup, t_last, 0.1)[-1][1].mode == "hold"
    sup.reject("rejected state estimate: non-finite")
    d = sup.decide(t_last + 0.12, True)
    assert d.mode == "invalid_state" and d.voltage_v == 0.0 and d.reset


def test_no_hold_with_a_zero_hold_time():
    sup, t_last = _running_at(stale_timeout_s=0.05)
    sup.config = SupervisorConfig(stale_hold_s=0.0, stale_ramp_v_per_s=RAMP)
    modes = {d.mode for _, d in _stall(sup, t_last, 0.2)}
    assert "hold" not in modes and "ramp_down" in modes


def test_estimate_age_is_never_negative():
    """Issue 27: under sim time /clock can trail the newest estimate's stamp by a period;
    the age is then 0 s, not -1 ms."""
    sup = Supervisor()
    sup.estimate(1.000)
    assert sup.age_s(0.999) == 0.0
    d = sup.decide(0.999, True)
    assert d.age_s == 0.0 and d.mode == "running"
    assert sup.age_s(1.010) == pytest.approx(0.010)
    assert Supervisor().age_s(1.0) == math.inf
