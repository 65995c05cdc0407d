"""One SIGKILL of every node kind, and the graph's safe reaction (docs/driver.md, "Faults").

Sim graph (lock-step sim time, as tests/test_graph_safety.py; bounds in sim time):

* recorder killed: the hold goes on (the output stays armed, the voltage stays up);
* estimator killed: the controller stops the law and its command reaches 0 V (the
  output stage is still commanded, so it stays armed); the estimator started again:
  the hold comes back with no reset and no arm (recovery by design: the controller's
  own supervision never stopped);
* controller killed: the output reaches 0 V within the watchdog's promise (timeout +
  ramp) and latches a watchdog fault; the controller started again does NOT bring
  the voltage back (it reports the output down, 0 V stays): only reset + arm by the
  operator clears it;
* sim killed: the estimator and the controller stay up.

Emulator rig (hasel_daq_emulator with its device watchdog, hasel_driver):

* driver killed: the DAQ's own watchdog writes 0 V; a new driver starts disarmed;
* emulator killed: the driver stays up, faults, reconnects to the new emulator,
  writes 0 V and stays at 0 V until reset + arm;
* the DAQ's answers late (beyond the request timeout): the driver stays up.

No DAC write and no applied voltage leaves the limits anywhere.
"""
from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from graph_helpers import call_service, dump_logs, make_runner, sim_time_node
from ros_helpers import ros_context

pytestmark = pytest.mark.graph   # starts ROS processes / an rclpy context (conftest.py, tiers)

# The output's watchdog, sim time. Longer than the controller's stale timeout (50 ms) plus
# a period: a controller triggered by estimates sends nothing while it waits for the
# stale timeout, so a watchdog of 50 ms would fire before the controller's own reaction.
#: the sim's output watchdog: the shipped 0.5 s. A shorter one (0.1 s) raced the
#: lock-step sim: with the estimator dead nothing answers a tick, the sim runs on
#: without waiting (its lockstep_timeout_s) faster than real time, and the alive
#: controller's stale-timer commands (hold, ramp, 0 V; on sim time) arrived more than
#: 0.1 s of sim time late: a watchdog fault the real-time graph does not have
WATCHDOG_S = 0.5
SLEW_V_PER_S = 1e5       # the sim's default effective slew and discharge rate
PERIOD_S = 0.005         # test sensor period
CONTROL_PERIOD_S = 0.01  # the test graph's controller rate, 100 Hz (graph_helpers)
LIMIT_V = 10_000.0


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_kill_each_sim_graph_node(tmp_path, ros_env, ros_domain):
    from std_srvs.srv import Trigger

    from hasel_interfaces.msg import ControllerStatus, OutputStatus, StateEstimate, VoltageCommand
    from hasel_interfaces.srv import SetTipPosition

    # The restarted nodes talk over UDP only. Once in CI (of about ten runs) a controller
    # restarted after its SIGKILL came up, was matched by the sim, and received nothing
    # for 90 s (no estimate, no /clock): the symptom of Fast DDS 2.14's shared-memory
    # transport after a killed participant (eProsima/Fast-DDS#5053, #2811), which a
    # 25-restart loop here did not reproduce. docs/driver.md, "Faults", says so.
    env = dict(ros_env, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    runner = make_runner(tmp_path, env, overrides=[
        f"sim.watchdog_timeout_s={WATCHDOG_S}",
        # the controller's stall reaction short in sim time, within the watchdog (its
        # parameters where the controller has them; an undeclared override is ignored)
        "controller.stale_hold_s=0.04", "controller.stale_ramp_v_per_s=100000.0"])
    truth, status, commands, ctl, est = [], [], [], [], []
    child = {}

    def kill(name):
        c = child[name]
        os.killpg(c.popen.pid, signal.SIGKILL)
        c.popen.wait(10)

    def restart(name):
        runner.children.remove(child[name])
        runner.start(only=[name])
        child[name] = next(c for c in runner.children if c.spec.name == name)

    try:
        runner.start()
        child.update({c.spec.name: c for c in runner.children})
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "faults") as (node, ex):
            node.create_subscription(StateEstimate, "/hasel/sim/ground_truth", truth.append, 200)
            node.create_subscription(StateEstimate, "/hasel/state_estimate", est.append, 200)
            node.create_subscription(OutputStatus, "/hasel/output/status", status.append, 100)
            node.create_subscription(VoltageCommand, "/hasel/voltage_command", commands.append,
                                     200)
            node.create_subscription(ControllerStatus, "/hasel/controller/status", ctl.append,
                                     100)

            def spin_until(pred, what, timeout=90.0, alive=()):
                deadline = time.monotonic() + timeout
                while not pred():
                    ex.spin_once(timeout_sec=0.05)
                    for name in alive:
                        assert child[name].popen.poll() is None, f"{name} died\n{dump_logs(runner)}"
                    assert time.monotonic() < deadline, f"timeout: {what}\n{dump_logs(runner)}"

            def sim_now():
                return _t(truth[-1].header.stamp) if truth else 0.0

            def setpoint():
                req = SetTipPosition.Request()
                req.tip_m = 0.02
                assert call_service(node, ex, SetTipPosition,
                                    "/hasel/controller/set_tip_position", req, 90.0).success

            def holding():
                return bool(truth) and truth[-1].voltage_v > 1000.0 and bool(status) \
                    and status[-1].armed and not status[-1].fault

            setpoint()
            spin_until(holding, "the hold (voltage > 1 kV, armed)")

            # --- recorder: nothing else notices
            kill("recorder")
            t_kill = sim_now()
            spin_until(lambda: sim_now() > t_kill + 0.3, "0.3 s of sim time without a recorder",
                       alive=("sim", "estimator", "controller"))
            assert holding(), "the hold must not depend on the recorder"

            # --- estimator: the controller brings the command to 0 V, the output stays
            # armed; back, the hold returns without reset or arm
            v_before = truth[-1].voltage_v
            kill("estimator")
            spin_until(lambda: truth[-1].voltage_v == 0.0, "0 V after the estimator died",
                       alive=("sim", "controller"))
            last_est = max(_t(m.header.stamp) for m in est)
            t_zero = next(_t(c.header.stamp) for c in commands
                          if _t(c.header.stamp) > last_est and c.voltage_v == 0.0)
            # the controller's own reaction, on its clock: stale timeout (50 ms) + hold
            # (40 ms) + its ramp (at most V / 100 kV/s) + three control periods (its timer
            # quantises the stale detection, the end of the hold and of the ramp). (The output's
            # 0 V in the sim's time would also carry how far the controller's timer lags the
            # lock-step sim, which runs on without waiting once nothing answers a tick:
            # 0.17-0.21 s measured, not a property of the controller.)
            assert t_zero - last_est <= 0.05 + 0.04 + v_before / SLEW_V_PER_S + 3 * CONTROL_PERIOD_S
            assert status[-1].armed and not status[-1].fault, status[-1].fault_reason + dump_logs(runner)
            n_arm = len(status)
            restart("estimator")
            spin_until(holding, "the hold back after the estimator's restart",
                       alive=("sim", "controller"))
            assert not any(s.fault for s in status[n_arm:]), "no fault on the way back"

            # --- controller: 0 V within the watchdog's promise, latched; a restarted
            # controller does not re-arm
            v_before = truth[-1].voltage_v
            kill("controller")
            spin_until(lambda: truth[-1].voltage_v == 0.0 and status[-1].fault,
                       "0 V and a fault after the controller died", alive=("sim",))
            last_cmd = max(_t(c.header.stamp) for c in commands if _t(c.header.stamp) > 0)
            t_zero = next(_t(m.header.stamp) for m in truth
                          if _t(m.header.stamp) > last_cmd and m.voltage_v == 0.0)
            v_trip = max([abs(m.voltage_v) for m in truth
                          if last_cmd <= _t(m.header.stamp) <= t_zero] + [abs(v_before)])
            assert t_zero - last_cmd <= WATCHDOG_S + v_trip / SLEW_V_PER_S + 3 * PERIOD_S
            assert "watchdog" in status[-1].fault_reason + dump_logs(runner)
            n_ctl = len(ctl)
            restart("controller")
            spin_until(lambda: len(ctl) > n_ctl and ctl[-1].mode == "output_down",
                       "the restarted controller reports the output down", alive=("sim",))
            t_back = sim_now()
            spin_until(lambda: sim_now() > t_back + 0.3, "0.3 s of sim time", alive=("sim",))
            assert all(m.voltage_v == 0.0 for m in truth if _t(m.header.stamp) >= t_back)
            assert status[-1].fault, "the watchdog's fault stays latched"
            for srv in ("/hasel/output/reset", "/hasel/output/arm"):
                assert call_service(node, ex, Trigger, srv, Trigger.Request()).success
            # the operator's reset + arm clears it: the controller leaves output_down
            # (idle: a new controller has no setpoint until the operator sends one)
            spin_until(lambda: ctl[-1].mode != "output_down" and status[-1].armed,
                       "the output up after reset + arm", alive=("sim", "controller"))

            # --- sim: the others stay up
            kill("sim")
            t_wall = time.monotonic()
            while time.monotonic() < t_wall + 2.0:
                ex.spin_once(timeout_sec=0.05)
            for name in ("estimator", "controller"):
                assert child[name].popen.poll() is None, f"{name} died with the sim"
    finally:
        runner.stop()
    applied = [m.voltage_v for m in truth]
    assert applied and all(math.isfinite(v) and abs(v) <= LIMIT_V for v in applied)


# ------------------------------------------------------------------ emulator rig
ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DEVICE_WATCHDOG_S = 0.2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _emulator(tmp_path, port, n):
    log = tmp_path / f"writes_{n}.csv"
    out = open(tmp_path / f"emulator_{n}.log", "wb")
    p = subprocess.Popen([str(BIN / "hasel_daq_emulator"), "--port", str(port), "--plant",
                          "first-order", "--link-watchdog-s", str(DEVICE_WATCHDOG_S),
                          "--write-log", str(log), "--stdin-commands"], stdout=out,
                         stderr=subprocess.STDOUT, stdin=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 30
    while b"listening" not in (tmp_path / f"emulator_{n}.log").read_bytes():
        assert p.poll() is None and time.monotonic() < deadline, "emulator did not start"
        time.sleep(0.05)
    return p, log


def _writes(*logs):
    rows = []
    for log in logs:
        if log.exists():
            for line in log.read_text().splitlines()[1:]:
                t, _dac, volts, source = line.split(",")
                rows.append((float(t), float(volts), source))
    return sorted(rows)


class _Commander:
    """An in-test node on the emulator rig: streams voltage commands, keeps the output's
    statuses, waits and calls the output's services."""

    def __init__(self, ctx, name):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from hasel_interfaces.msg import OutputStatus, VoltageCommand
        from hasel_ros import names, qos

        self.node = rclpy.create_node(name, context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self._msg = VoltageCommand
        self.pub = self.node.create_publisher(VoltageCommand, names.VOLTAGE_COMMAND, 10)
        self.st: list = []
        self.node.create_subscription(OutputStatus, names.OUTPUT_STATUS, self.st.append,
                                      qos.OUTPUT_STATUS.sub)

    def stream(self, volts, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self._msg()
            m.header.stamp = self.node.get_clock().now().to_msg()
            m.voltage_v = volts
            self.pub.publish(m)
            self.ex.spin_once(timeout_sec=0.005)

    def until(self, pred, what, timeout=30.0, volts=None):
        deadline = time.monotonic() + timeout
        while not pred():
            assert time.monotonic() < deadline, f"timeout: {what}"
            if volts is None:
                self.ex.spin_once(timeout_sec=0.02)
            else:
                self.stream(volts, 0.02)

    def trigger(self, srv):
        from std_srvs.srv import Trigger

        return call_service(self.node, self.ex, Trigger, srv, Trigger.Request(), 15.0)


def _stop_emulator(emu):
    emu.send_signal(signal.SIGINT)
    try:
        emu.wait(15)
    except subprocess.TimeoutExpired:
        emu.kill()


def test_kill_driver_and_emulator(tmp_path, ros_domain, launch):
    from hasel_ros import names

    port = _free_port()
    emu, log0 = _emulator(tmp_path, port, 0)
    logs = [log0]
    args = ["--ros-args", "--params-file", str(ROOT / "hasel_driver" / "config" / "driver.yaml"),
            "-p", f"daq_port:={port}", "-p", "daq_timeout_s:=1.0", "-p", "reconnect_period_s:=0.2"]
    driver = launch(exe="hasel_driver", args=args, name="driver0")
    driver.wait_for_line("DAQ link up", timeout=30)
    try:
        with ros_context(ros_domain) as ctx:
            c = _Commander(ctx, "faults_rig")
            node, pub, st, stream, until, trigger = (c.node, c.pub, c.st, c.stream, c.until,
                                                     c.trigger)

            until(lambda: st and pub.get_subscription_count() > 0
                  and st[-1].command_publishers >= 1, "driver discovered")
            assert trigger(names.absolute(names.OUTPUT_ARM)).success
            until(lambda: _writes(*logs) and _writes(*logs)[-1][1] == 2000.0, "2 kV at the DAC",
                  volts=2000.0)

            # --- driver killed: the DAQ's own watchdog zeroes the DAC
            driver.popen.send_signal(signal.SIGKILL)
            driver.popen.wait(10)
            until(lambda: _writes(*logs)[-1][2] == "device_watchdog", "the device watchdog")
            rows = _writes(*logs)
            last_modbus = max(t for t, _, s in rows if s == "modbus")
            t_dev, v_dev, _ = rows[-1]
            assert v_dev == 0.0
            assert DEVICE_WATCHDOG_S <= t_dev - last_modbus <= DEVICE_WATCHDOG_S + 0.3
            n_before = len(st)
            driver = launch(exe="hasel_driver", args=args, name="driver1")
            driver.wait_for_line("DAQ link up", timeout=30)
            until(lambda: len(st) > n_before and st[-1].command_publishers >= 1, "new driver")
            assert not st[-1].armed, "a new driver starts disarmed"
            t_new = time.monotonic()
            stream(2000.0, 0.3)
            assert all(v == 0.0 for t, v, _ in _writes(*logs) if t >= t_new)
            assert trigger(names.absolute(names.OUTPUT_ARM)).success
            until(lambda: _writes(*logs)[-1][1] == 2000.0, "2 kV again", volts=2000.0)

            # --- emulator killed: the driver stays up, faults, reconnects, writes 0 V
            emu.send_signal(signal.SIGKILL)
            emu.wait(10)
            until(lambda: st[-1].fault, "the driver's link fault", volts=2000.0)
            emu, log1 = _emulator(tmp_path, port, 1)
            logs.append(log1)
            until(lambda: _writes(log1), "the driver's first write to the new emulator",
                  volts=2000.0)
            stream(2000.0, 0.5)
            assert driver.poll() is None, driver.output()
            assert all(v == 0.0 for _, v, _ in _writes(log1)), "0 V until reset + arm"
            assert st[-1].fault and not st[-1].armed
            assert not trigger(names.absolute(names.OUTPUT_ARM)).success   # fault latched

            # --- the DAQ answers 1.3 s late for 2 s (the driver's timeout here: 1 s): the
            # driver loses the link, reconnects into the same late answers, and stays up
            emu.stdin.write(b"delay 2.0 1.3\n")
            emu.stdin.flush()
            stream(0.0, 2.5)
            assert driver.poll() is None, driver.output()
            node.destroy_node()
    finally:
        driver.stop()
        _stop_emulator(emu)
    rows = _writes(*logs)
    assert rows and all(math.isfinite(v) and abs(v) <= LIMIT_V for _, v, _ in rows)


def test_driver_rides_through_one_late_daq_answer(tmp_path, ros_domain, launch):
    """One answer later than the request timeout (the shipped 0.1 s) is ridden through:
    no fault, the DAC keeps its value (no device-watchdog zero); answers late for longer
    are a lost link (hasel_driver.link, docs/driver.md "Riding through a late answer")."""
    from hasel_ros import names

    port = _free_port()
    emu, log = _emulator(tmp_path, port, 0)
    driver = launch(exe="hasel_driver", name="driver", args=[
        "--ros-args", "--params-file", str(ROOT / "hasel_driver" / "config" / "driver.yaml"),
        "-p", f"daq_port:={port}"])
    driver.wait_for_line("DAQ link up", timeout=30)
    try:
        with ros_context(ros_domain) as ctx:
            c = _Commander(ctx, "ride_through")
            st = c.st
            c.until(lambda: st and c.pub.get_subscription_count() > 0, "driver discovered")
            assert c.trigger(names.absolute(names.OUTPUT_ARM)).success
            c.until(lambda: _writes(log) and _writes(log)[-1][1] == 2000.0,
                    "2 kV never reached the DAC", volts=2000.0)
            t_late = time.monotonic()
            for _ in range(3):            # three single late answers, 0.4 s apart
                emu.stdin.write(b"delay 0.03 0.13\n")
                emu.stdin.flush()
                c.stream(2000.0, 0.4)
            assert driver.poll() is None and st[-1].armed and not st[-1].fault, \
                st[-1].fault_reason + driver.output()
            assert "DAQ answer late" in driver.output()
            after = [(v, s) for t, v, s in _writes(log) if t >= t_late]
            assert after and all(v == 2000.0 and s == "modbus" for v, s in after), after[:5]
            # late for a whole second: every retry is late as well -> a lost link
            emu.stdin.write(b"delay 1.0 0.13\n")
            emu.stdin.flush()
            c.stream(2000.0, 1.5)
            assert st[-1].fault and "backend" in st[-1].fault_reason
            c.node.destroy_node()
    finally:
        driver.stop()
        _stop_emulator(emu)
