"""Pure tests of the output safety core (no ROS). Each safety rule has a test."""

import math

import numpy as np
import pytest

from hasel_driver.safety import (
    STATUS_ERROR,
    STATUS_OK,
    STATUS_WARN,
    GuardConfig,
    OutputGuard,
)

DT = 1e-3


def run(guard, t0, t1, cmd=None, dt=DT):
    """Step the guard from t0 to t1, commanding `cmd` each step if given."""
    t = t0
    out = []
    while t < t1 - 1e-12:
        t += dt
        if cmd is not None:
            guard.command(cmd, t)
        out.append(guard.update(t))
    return t, out


def armed_guard(**cfg):
    g = OutputGuard(GuardConfig(**cfg))
    assert g.arm(0.0)[0]
    g.update(0.0)
    return g


# ---------------------------------------------------------------- config
def test_config_defaults_match_the_rig():
    c = GuardConfig()
    assert c.voltage_limit_v == 10_000
    assert c.amplifier_range_v == 10_000
    assert c.current_limit_a == 2e-3
    # 0.5 s, not 50 ms: command gaps of 0.26-0.34 s measured under plain ros2 run on a
    # loaded 2-core machine (docs/driver.md, "Watchdog timeout")
    assert c.watchdog_timeout_s == 0.5


def test_limit_may_not_exceed_amplifier_range():
    with pytest.raises(ValueError, match="exceeds the amplifier"):
        GuardConfig(voltage_limit_v=12_000, amplifier_range_v=10_000)
    GuardConfig(voltage_limit_v=5_000, amplifier_range_v=10_000)


@pytest.mark.parametrize("field", ["voltage_limit_v", "slew_limit_v_per_s", "current_limit_a",
                                   "load_capacitance_f", "watchdog_timeout_s",
                                   "discharge_ramp_v_per_s"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "1", True])
def test_config_rejects_bad_values(field, bad):
    with pytest.raises(ValueError):
        GuardConfig(**{field: bad})


def test_effective_slew_is_bounded_by_current_limit():
    c = GuardConfig(slew_limit_v_per_s=1e9, current_limit_a=2e-3, load_capacitance_f=1e-8)
    assert c.effective_slew_v_per_s == pytest.approx(2e5)
    c = GuardConfig(slew_limit_v_per_s=1e4, current_limit_a=2e-3, load_capacitance_f=1e-8)
    assert c.effective_slew_v_per_s == pytest.approx(1e4)
    c = GuardConfig(discharge_ramp_v_per_s=1e9, current_limit_a=2e-3, load_capacitance_f=1e-8)
    assert c.effective_discharge_v_per_s == pytest.approx(2e5)


# ---------------------------------------------------------------- arming
def test_starts_disarmed_and_outputs_zero():
    g = OutputGuard()
    s = g.status()
    assert not s.armed and not s.fault and not s.estop_latched
    assert g.command(5000.0, 0.001).accepted
    _, out = run(g, 0.0, 0.2, cmd=5000.0)
    assert max(abs(v) for v in out) == 0.0
    assert not g.faulted  # no watchdog while disarmed


def test_start_armed_flag_for_the_sim():
    g = OutputGuard(start_armed=True, now_s=10.0)
    assert g.armed
    g.command(100.0, 10.001)
    assert g.update(10.002) > 0


def test_arm_refused_while_estop_latched():
    g = OutputGuard()
    g.estop()
    ok, msg = g.arm(0.0)
    assert not ok and "emergency stop" in msg
    assert not g.armed


def test_arm_refused_while_fault_active():
    g = OutputGuard()
    g.fault("comms lost")
    ok, msg = g.arm(0.0)
    assert not ok and "comms lost" in msg
    g.reset()
    assert g.arm(0.0)[0]


def test_arm_starts_from_zero_target_not_a_stale_request():
    g = OutputGuard()
    g.command(8000.0, 0.0)  # while disarmed
    g.arm(0.01)
    assert g.update(0.02) == 0.0


# ---------------------------------------------------------------- limits
@pytest.mark.parametrize("cmd", [2e4, 1e300, -1e300, 10_000.0001])
def test_clamped_to_voltage_limit(cmd):
    g = armed_guard(voltage_limit_v=6000, slew_limit_v_per_s=1e9, load_capacitance_f=1e-12)
    res = g.command(cmd, 0.001)
    assert res.accepted and "clamped" in res.reason
    _, out = run(g, 0.001, 0.03, cmd=cmd)
    assert max(abs(v) for v in out) == pytest.approx(6000)
    assert all(abs(v) <= 6000 for v in out)
    assert g.status().level == STATUS_WARN


def test_slew_limit():
    g = armed_guard(slew_limit_v_per_s=1e5, load_capacitance_f=1e-12)
    _, out = run(g, 0.0, 0.04, cmd=10_000.0)
    steps = np.diff([0.0] + out)
    assert steps.max() == pytest.approx(1e5 * DT)
    assert out[9] == pytest.approx(1000.0)  # 10 ms at 100 kV/s
    assert out[-1] == pytest.approx(4000.0)


def test_slew_limit_derived_from_current_limit():
    # 2 mA into 100 nF: at most 20 kV/s although the configured slew is 1 MV/s.
    g = armed_guard(slew_limit_v_per_s=1e6, current_limit_a=2e-3, load_capacitance_f=1e-7)
    _, out = run(g, 0.0, 0.04, cmd=10_000.0)
    steps = np.diff([0.0] + out)
    assert steps.max() <= 2e4 * DT + 1e-9
    assert out[-1] == pytest.approx(800.0)
    assert g.status().slew_limit_v_per_s == pytest.approx(2e4)


def test_large_dt_still_respects_average_slew():
    g = armed_guard(slew_limit_v_per_s=1e5, load_capacitance_f=1e-12, watchdog_timeout_s=1.0)
    g.command(10_000.0, 0.0)
    assert g.update(0.02) == pytest.approx(2000.0)


def test_time_going_backwards_does_not_move_output():
    g = armed_guard(watchdog_timeout_s=1.0)
    g.command(5000.0, 0.01)
    v = g.update(0.01)
    assert g.update(0.005) == v


# ---------------------------------------------------------------- rejection
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, float("nan"),
                                 np.float64("nan"), True, False, np.bool_(True), "100",
                                 None, [100.0], (100.0,), 1 + 2j, {"v": 1}, b"1"])
def test_rejects_non_finite_and_wrong_types(bad):
    g = armed_guard()
    g.command(1000.0, 0.001)
    res = g.command(bad, 0.002)
    assert not res.accepted and res.reason
    assert g.status().rejected_commands == 1
    assert g.status().requested_voltage_v == 1000.0


def test_accepts_ints_and_numpy_floats():
    g = armed_guard()
    assert g.command(100, 0.001).accepted
    assert g.command(np.float32(200.0), 0.002).accepted
    assert g.status().requested_voltage_v == 200.0


def test_rejected_commands_do_not_feed_the_watchdog():
    g = armed_guard(watchdog_timeout_s=0.05)
    g.command(1000.0, 0.001)
    t = 0.001
    while t < 0.1:
        t += DT
        g.command(math.nan, t)
        g.update(t)
    assert g.faulted and "watchdog" in g.status().fault_reason


def test_single_publisher_policy():
    g = armed_guard(single_publisher_only=True)
    g.set_command_publishers(2)
    res = g.command(100.0, 0.001)
    assert not res.accepted and "2 publishers" in res.reason
    g.set_command_publishers(1)
    assert g.command(100.0, 0.002).accepted
    g2 = armed_guard(single_publisher_only=False)
    g2.set_command_publishers(3)
    assert g2.command(100.0, 0.001).accepted
    assert g2.status().command_publishers == 3


# ---------------------------------------------------------------- watchdog
def test_watchdog_ramps_to_zero_and_faults():
    g = armed_guard(watchdog_timeout_s=0.05, slew_limit_v_per_s=1e5, load_capacitance_f=1e-12)
    t, _ = run(g, 0.0, 0.05, cmd=3000.0)  # reaches 3000 V at 30 ms
    assert g.output_v == pytest.approx(3000.0)
    last_cmd = t
    out = []
    while t < last_cmd + 0.2:
        t += DT
        out.append((t, g.update(t)))
    # Held until the timeout, then ramped (not jumped) down to 0.
    held = [v for (tt, v) in out if tt <= last_cmd + 0.05 - 1e-9]
    assert all(v == pytest.approx(3000.0) for v in held)
    assert g.faulted and "watchdog" in g.status().fault_reason
    assert g.status().level == STATUS_ERROR
    volts = [v for _, v in out]
    assert np.abs(np.diff(volts)).max() <= 1e5 * DT + 1e-9
    t_zero = next(tt for tt, v in out if v == 0.0)
    assert t_zero - last_cmd == pytest.approx(0.05 + 0.03, abs=2.5e-3)
    assert not g.armed
    assert not g.arm(t)[0]


def test_watchdog_does_not_trip_with_regular_commands():
    g = armed_guard(watchdog_timeout_s=0.05)
    run(g, 0.0, 1.0, cmd=500.0, dt=0.02)
    assert not g.faulted and g.armed


def test_watchdog_starts_at_the_first_command_after_arming():
    # Arming starts the watchdog; it times from the first valid command after the arm
    # (issue 19: a controller that starts 0.4-0.8 s after the output is armed found it
    # faulted at t = 1 ms). Until then the armed output holds 0 V.
    g = armed_guard(watchdog_timeout_s=0.05)
    _, out = run(g, 0.0, 2.0)
    assert not g.faulted and g.armed and not g.watchdog_running
    assert max(abs(v) for v in out) == 0.0
    g.command(1000.0, 2.0)
    assert g.watchdog_running
    g.update(2.049)
    assert not g.faulted
    g.update(2.051)
    assert g.faulted and "watchdog" in g.status().fault_reason and g.output_v < 1000.0


def test_start_armed_waits_for_the_first_command_too():
    g = OutputGuard(GuardConfig(watchdog_timeout_s=0.05), start_armed=True, now_s=0.0)
    run(g, 0.0, 1.0)
    assert g.armed and not g.faulted
    g.command(500.0, 1.0)
    run(g, 1.0, 1.2)
    assert g.faulted and g.output_v == 0.0


def test_rejected_commands_after_arming_do_not_start_the_watchdog():
    g = armed_guard(watchdog_timeout_s=0.05)
    for t in (0.01, 0.02):
        assert not g.command(math.nan, t).accepted
    g.update(0.5)
    assert not g.watchdog_running and not g.faulted and g.output_v == 0.0


def test_rearming_waits_for_a_new_first_command():
    # a disarm/arm cycle must not carry the old command time into the new arm: the
    # watchdog would otherwise fault at once on re-arming
    g = armed_guard(watchdog_timeout_s=0.05)
    run(g, 0.0, 0.1, cmd=1000.0)
    g.disarm()
    run(g, 0.1, 1.0)
    assert g.arm(1.0)[0] and not g.watchdog_running
    g.update(1.5)
    assert not g.faulted
    # a command received while disarmed does not start it either
    g.disarm()
    g.command(1000.0, 1.6)
    g.arm(1.7)
    g.update(2.5)
    assert not g.faulted and g.output_v == 0.0


def test_late_command_does_not_revive_after_timeout():
    g = armed_guard(watchdog_timeout_s=0.05)
    g.command(1000.0, 0.001)
    res = g.command(1000.0, 0.2)  # no update() in between
    assert g.faulted and res.applied_target_v == 0.0


# ---------------------------------------------------------------- e-stop
def test_estop_is_immediate_latched_and_reset():
    g = armed_guard(watchdog_timeout_s=1.0)
    t, _ = run(g, 0.0, 0.05, cmd=4000.0)
    assert g.output_v > 1000
    g.estop()
    assert g.output_v == 0.0
    assert g.update(t) == 0.0  # immediate, not ramped
    assert g.status().estop_latched and g.status().level == STATUS_ERROR
    _, out = run(g, t, t + 0.1, cmd=4000.0)
    assert max(out) == 0.0
    assert not g.arm(t + 0.1)[0]
    g.reset()
    s = g.status()
    assert not s.estop_latched and not s.armed and s.level in (STATUS_OK, STATUS_WARN)
    assert g.arm(t + 0.2)[0]


def test_disarm_ramps_down():
    g = armed_guard(watchdog_timeout_s=1.0, slew_limit_v_per_s=1e5, load_capacitance_f=1e-12,
                    discharge_ramp_v_per_s=5e4)
    t, _ = run(g, 0.0, 0.03, cmd=3000.0)
    g.disarm()
    v1 = g.update(t + 0.01)
    assert v1 == pytest.approx(2500.0)
    assert g.update(t + 0.1) == 0.0
    assert not g.faulted


def test_fault_keeps_reason_and_reset_clears():
    g = armed_guard()
    g.fault("backend: connection lost")
    s = g.status()
    assert s.fault and s.fault_reason == "backend: connection lost" and not s.armed
    g.reset()
    s = g.status()
    assert not s.fault and s.fault_reason == "backend: connection lost"  # last reason kept


def test_nonfinite_time_faults_and_zeroes():
    g = armed_guard(watchdog_timeout_s=1.0)
    run(g, 0.0, 0.02, cmd=1000.0)
    assert g.update(math.nan) == 0.0
    assert g.faulted


def test_reconfigure_only_while_disarmed():
    g = armed_guard()
    ok, _ = g.reconfigure(GuardConfig(voltage_limit_v=1000))
    assert not ok
    g.disarm()
    assert g.reconfigure(GuardConfig(voltage_limit_v=1000))[0]
    assert g.config.voltage_limit_v == 1000


def test_status_fields_match_output_status_msg():
    from pathlib import Path
    msg = Path(__file__).resolve().parents[2] / "hasel_interfaces" / "msg" / "OutputStatus.msg"
    names = set()
    for line in msg.read_text().splitlines():
        line = line.split("#")[0].strip()
        if not line or "=" in line:
            continue
        typ, name = line.split()[:2]
        if name != "header":
            names.add(name)
    from dataclasses import fields
    assert {f.name for f in fields(OutputGuard().status())} == names
    assert OutputGuard().status().level == STATUS_OK
