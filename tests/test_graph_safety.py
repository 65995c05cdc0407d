"""System test of the graph's safety: bad inputs and a dead controller.

Real processes (sim, truth stand-in, controller; lock-step sim time):

* bad setpoints (out of range, NaN) are refused with the reachable range;
* bad voltage commands (NaN, +-inf) are rejected by the sim's output guard, a
  huge one is clamped to the limit; bad state estimates (wrong array lengths,
  wrong n, NaN) are rejected by the controller -- each rejection is logged,
  nothing crashes and the applied voltage never leaves +-10 kV;
* the controller is killed: the sim's applied voltage reaches 0 V within the
  watchdog timeout plus the discharge ramp, and a watchdog fault is reported.
"""
from __future__ import annotations

import math
import os
import signal
import time

from graph_helpers import call_service, dump_logs, make_runner, sim_time_node
from ros_helpers import ros_context

WATCHDOG_S = 0.05
SLEW_V_PER_S = 1e5      # the sim's default effective slew (and discharge) rate
PERIOD_S = 0.005        # test sensor period


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_graph_rejects_bad_inputs_and_zeroes_without_controller(tmp_path, ros_env, ros_domain):
    from hasel_interfaces.msg import OutputStatus, StateEstimate, VoltageCommand
    from hasel_interfaces.srv import SetTipPosition

    runner = make_runner(tmp_path, ros_env, drop=("recorder",), overrides=[
        'sim.startup_subscribers=["/hasel/sim/ground_truth=2", "/clock=3"]',
        # the 50 ms of sim time the bounds below are written for (the default, 0.5 s, is
        # chosen for wall-clock jitter, which lock-step sim time does not have)
        f"sim.watchdog_timeout_s={WATCHDOG_S}"])
    truth, status, commands = [], [], []
    try:
        runner.start(only=["estimator", "controller"])
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "safety") as (node, ex):
            node.create_subscription(StateEstimate, "/hasel/sim/ground_truth", truth.append, 100)
            node.create_subscription(OutputStatus, "/hasel/output/status", status.append, 100)
            node.create_subscription(VoltageCommand, "/hasel/voltage_command",
                                     commands.append, 100)
            # --- bad setpoints are refused, a good one accepted
            for bad in (0.05, math.nan, -0.5):
                req = SetTipPosition.Request()
                req.tip_m = bad
                resp = call_service(node, ex, SetTipPosition,
                                    "/hasel/controller/set_tip_position", req)
                assert not resp.success and math.isnan(resp.equilibrium_voltage_v)
                assert "refused" in resp.message
            req = SetTipPosition.Request()
            req.tip_m = 0.02
            assert call_service(node, ex, SetTipPosition, "/hasel/controller/set_tip_position",
                                req).success
            runner.start()      # the sim

            def spin_until(pred, what, timeout=120.0, all_alive=True):
                deadline = time.monotonic() + timeout
                while not pred():
                    ex.spin_once(timeout_sec=0.05)
                    if all_alive:
                        assert runner.poll() is None, runner.poll() + "\n" + dump_logs(runner)
                    assert time.monotonic() < deadline, f"timeout: {what}\n{dump_logs(runner)}"

            spin_until(lambda: truth and truth[-1].voltage_v > 1000.0, "voltage > 1 kV")

            # --- bad voltage commands and bad estimates
            cmd_pub = node.create_publisher(VoltageCommand, "/hasel/voltage_command", 10)
            est_pub = node.create_publisher(StateEstimate, "/hasel/state_estimate", 10)
            # (the command topic's subscribers: the sim and this test's own subscription)
            spin_until(lambda: cmd_pub.get_subscription_count() >= 2
                       and est_pub.get_subscription_count() >= 1, "bad publishers matched")
            def publish_bad():
                for v in (math.nan, math.inf, -math.inf, 1e9):
                    c = VoltageCommand()
                    c.voltage_v = v
                    cmd_pub.publish(c)
                good = truth[-1]
                wrong_len = StateEstimate(n=4, theta_rad=list(good.theta_rad)[:3],
                                          l_p_m=list(good.l_p_m), p_nms=list(good.p_nms),
                                          phi_wb=list(good.phi_wb), q_c=list(good.q_c))
                wrong_n = StateEstimate(n=3, theta_rad=[0.0] * 3, l_p_m=[0.0] * 3, p_nms=[0.0] * 3,
                                        phi_wb=[0.0] * 3, q_c=[0.0] * 3)
                nan_est = StateEstimate(n=4, theta_rad=[math.nan] * 4, l_p_m=list(good.l_p_m),
                                        p_nms=list(good.p_nms), phi_wb=list(good.phi_wb),
                                        q_c=list(good.q_c))
                for m in (wrong_len, wrong_n, nan_est):
                    m.header.stamp = good.header.stamp
                    est_pub.publish(m)

            # Re-sent every second until counted: a publisher that sees its subscriber
            # matched can still lose its first messages while the subscriber's side of
            # discovery completes (seen once in a fresh-clone CI run under CPU load).
            last_sent = [0.0]

            def bad_counted():
                if time.monotonic() - last_sent[0] > 1.0:
                    publish_bad()
                    last_sent[0] = time.monotonic()
                # both receivers: the commands can arrive while the estimates are lost
                # (the controller's side of discovery is separate from the sim's)
                return (status and status[-1].rejected_commands >= 3 and any(
                    "rejected state estimate" in line for line in runner.output("controller")))

            spin_until(bad_counted, "the sim and the controller counted the rejected inputs")
            t_bad = _t(truth[-1].header.stamp)
            spin_until(lambda: _t(truth[-1].header.stamp) > t_bad + 0.05, "50 ms more sim time")
            ctl_log = "\n".join(runner.output("controller"))
            sim_log = "\n".join(runner.output("sim"))
            assert "rejected voltage command: non-finite" in sim_log
            assert "clamped" in sim_log
            assert ctl_log.count("rejected state estimate") >= 1
            assert "refused setpoint" in ctl_log
            assert runner.poll() is None

            # --- kill the controller: 0 V within watchdog + ramp
            ctl = next(c for c in runner.children if c.spec.name == "controller")
            v_before = truth[-1].voltage_v
            os.killpg(ctl.popen.pid, signal.SIGKILL)
            ctl.popen.wait(10)
            spin_until(lambda: truth[-1].voltage_v == 0.0 and status and status[-1].fault,
                       "0 V after the controller died", all_alive=False)
            assert all(c.popen.poll() is None for c in runner.children if c is not ctl)
            ex.spin_once(timeout_sec=0.1)
    finally:
        runner.stop()

    applied = [m.voltage_v for m in truth]
    assert all(math.isfinite(v) and abs(v) <= 10_000.0 for v in applied)
    last_cmd_t = max(_t(c.header.stamp) for c in commands if _t(c.header.stamp) > 0)
    t_zero = next(_t(m.header.stamp) for m in truth
                  if _t(m.header.stamp) > last_cmd_t and m.voltage_v == 0.0)
    # The ramp to 0 V starts from the voltage at the watchdog trip, which can exceed
    # v_before: the slew-limited output may still be moving towards the last command
    # while the watchdog runs (seen in a fresh-clone CI run: 80 ms against a bound of
    # 74 ms computed from v_before = 1.4 kV).
    v_trip = max([abs(m.voltage_v) for m in truth
                  if last_cmd_t <= _t(m.header.stamp) <= t_zero] + [abs(v_before)])
    # + 3 sensor periods of quantisation: the trip on the first tick with elapsed time
    # strictly above the timeout, the ramp rounded up to whole ticks, and a sample that
    # reports the voltage held over the period ending at it
    bound = WATCHDOG_S + v_trip / SLEW_V_PER_S + 3 * PERIOD_S
    assert t_zero - last_cmd_t <= bound, (t_zero - last_cmd_t, bound, v_trip)
    assert t_zero - last_cmd_t > WATCHDOG_S - 2 * PERIOD_S     # held until the watchdog fired
    assert "watchdog" in status[-1].fault_reason
