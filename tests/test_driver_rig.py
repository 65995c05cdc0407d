"""hasel_driver end to end: the driver as a separate process, over Modbus TCP, to
the DAQ emulator running in this test process. Every assertion about "the
hardware" reads the emulator's record of DAC writes.

Safety items covered here: starts disarmed, arm, command, watchdog expiry,
e-stop latch and reset, SIGTERM/SIGINT -> 0 V, a connection cut mid-run, the
single-publisher policy, and a fuzzed command stream in which every DAC write
must respect the voltage and slew limits.
"""
from __future__ import annotations

import math
import os
import random
import signal
import time
from pathlib import Path

import pytest
from ros_helpers import ros_context

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from hasel_driver.emulator import DaqEmulator, FirstOrderPlant  # noqa: E402
from hasel_driver.modbus_daq import DaqConfig  # noqa: E402
from hasel_interfaces.msg import OutputStatus, RigMeasurement, VoltageCommand  # noqa: E402
from hasel_ros import names, qos  # noqa: E402

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

ARM_SERVICE, ESTOP_SERVICE, RESET_SERVICE = names.OUTPUT_ARM, names.OUTPUT_ESTOP, names.OUTPUT_RESET
COMMAND_TOPIC, MEASUREMENT_TOPIC, STATUS_TOPIC = (names.VOLTAGE_COMMAND, names.MEASUREMENT,
                                                  names.OUTPUT_STATUS)
STATUS_QOS = qos.OUTPUT_STATUS.sub

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "hasel_driver" / "config" / "driver.yaml"
DAQ_YAML = ROOT / "hasel_driver" / "config" / "labjack_t7.yaml"
SLEW = 100_000.0  # default effective slew of driver.yaml, V/s
# Watchdog timeout used in these tests. The default (50 ms) is what the benchmark
# measures; here a longer one keeps a Python test publisher, starved on a loaded
# 2-core CI machine, from tripping it (correctly, but unintentionally) mid-test.
WD = 0.3


class RigClient:
    """In-test ROS node: commands, status, measurements and the three services."""

    def __init__(self, ctx):
        self.node = rclpy.create_node("driver_test_client", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.pub = self.node.create_publisher(VoltageCommand, COMMAND_TOPIC, 10)
        self.status: OutputStatus | None = None
        self.statuses: list[OutputStatus] = []
        self.meas: list[RigMeasurement] = []
        self.node.create_subscription(OutputStatus, STATUS_TOPIC, self._on_status, STATUS_QOS)
        self.node.create_subscription(RigMeasurement, MEASUREMENT_TOPIC, self.meas.append, 50)
        self.cli = {name: self.node.create_client(Trigger, srv) for name, srv in
                    (("arm", ARM_SERVICE), ("estop", ESTOP_SERVICE), ("reset", RESET_SERVICE))}
        self.last_publish_s = None

    def _on_status(self, msg):
        self.status = msg
        self.statuses.append(msg)

    def spin_until(self, pred, timeout, what):
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.ex.spin_once(timeout_sec=0.02)

    def spin_for(self, duration):
        end = time.monotonic() + duration
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=max(0.0, min(0.02, end - time.monotonic())))

    def wait_ready(self, timeout=30.0):
        # both directions of discovery: we see the driver's subscription and services,
        # and the driver has counted our publisher (else the first commands after
        # arming may be lost and the watchdog trips)
        self.spin_until(lambda: self.status is not None and self.pub.get_subscription_count() > 0
                        and self.status.command_publishers >= 1
                        and all(c.service_is_ready() for c in self.cli.values()),
                        timeout, "driver status, command subscription and services")

    def call(self, name, timeout=15.0):
        fut = self.cli[name].call_async(Trigger.Request())
        self.spin_until(fut.done, timeout, f"{name} service")
        return fut.result()

    def publish(self, value):
        m = VoltageCommand()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.voltage_v = float(value)
        self.pub.publish(m)
        self.last_publish_s = time.monotonic()

    def stream(self, value, duration, rate_hz=200.0):
        """Publish ``value`` (or ``value(t)``) at ``rate_hz`` for ``duration`` s, spinning."""
        t0 = time.monotonic()
        period = 1.0 / rate_hz
        nxt = t0
        while True:
            now = time.monotonic()
            if now - t0 >= duration:
                return
            if now >= nxt:
                self.publish(value(now - t0) if callable(value) else value)
                nxt += period
            self.ex.spin_once(timeout_sec=max(0.0, min(nxt - time.monotonic(), 0.005)))

    def drive_to(self, emu, value, timeout=15.0):
        """Command ``value`` at 200 Hz until the emulated DAC holds it (slew takes time)."""
        t0 = time.monotonic()
        while True:
            self.stream(value, 0.05)
            ws = emu.writes()
            if ws and ws[-1].voltage_v == pytest.approx(value, abs=1e-3):
                return
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"DAC never reached {value} V (last "
                                     f"{ws[-1].voltage_v if ws else None})")

    def wait_status(self, pred, timeout=10.0, what="status"):
        self.spin_until(lambda: self.status is not None and pred(self.status), timeout, what)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.fixture
def emulator():
    emu = DaqEmulator(DaqConfig.from_yaml(DAQ_YAML), FirstOrderPlant(), port=0).start()
    yield emu
    emu.stop()


def start_driver(launch, emu, *params):
    # A generous request timeout: on a loaded 2-core CI machine a 100 ms stall of the
    # emulator would (correctly) fault the driver and break the test's sequence.
    args = ["--ros-args", "--params-file", str(PARAMS), "-p", f"daq_port:={emu.port}",
            "-p", "daq_timeout_s:=1.0", "-p", f"watchdog_timeout_s:={WD}"]
    for p in params:
        args += ["-p", p]
    proc = launch(exe="hasel_driver", args=args, name="hasel_driver")
    proc.wait_for_line(r"DAQ link up", timeout=30)
    return proc


@pytest.fixture
def rig(ros_domain, launch, emulator):
    """(emulator, driver process, client) with the driver connected and discovered."""
    proc = start_driver(launch, emulator)
    with ros_context(ros_domain) as ctx:
        client = RigClient(ctx)
        client.wait_ready()
        yield emulator, proc, client
        client.close()
    proc.stop()  # before the emulator goes away, so the driver's exit can write 0 V


def writes_after(emu, t):
    return [w for w in emu.writes() if w.t_s >= t]


def wait_for(pred, timeout, what, client=None):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        if client is not None:
            client.spin_for(0.01)
        else:
            time.sleep(0.01)


# --------------------------------------------------------------------- tests
def test_starts_disarmed_then_arm_and_command(rig):
    emu, _proc, client = rig
    assert client.status.armed is False and client.status.fault is False
    t0 = time.monotonic()
    client.stream(5000.0, 0.3)  # commands before arming do nothing
    early = writes_after(emu, t0)
    assert len(early) > 10, "driver is not writing the DAC at its loop rate"
    assert all(w.voltage_v == 0.0 for w in early)

    resp = client.call("arm")
    assert resp.success, resp.message
    client.wait_status(lambda s: s.armed, what="armed status")
    t_arm = time.monotonic()
    client.drive_to(emu, 3000.0)
    after = writes_after(emu, t_arm)
    assert after[-1].voltage_v == pytest.approx(3000.0, abs=1e-3)
    assert max(w.voltage_v for w in after) <= 3000.0 + 1e-3
    # slew: 3 kV at 100 kV/s takes 30 ms, so several intermediate values appear
    assert any(0 < w.voltage_v < 3000 for w in after)
    # measurement: the voltage monitor reads back what the DAC programs
    client.spin_until(lambda: len(client.meas) > 20, 5, "measurements")
    m = client.meas[-1]
    assert m.voltage_v == pytest.approx(3000.0, rel=1e-3) and m.tip_valid
    assert m.tip_m > 0 and m.current_valid
    client.stream(3000.0, 0.15)  # status is periodic (20 Hz): let a fresh one arrive
    assert client.status.output_voltage_v == pytest.approx(3000.0, abs=1e-3)


def test_watchdog_expiry_ramps_to_zero_and_faults(ros_domain, launch, emulator):
    # a slow discharge ramp (10 kV/s: 200 ms from 2 kV) so the ramp is visible even
    # when a loaded machine stretches the driver's loop period
    proc = start_driver(launch, emulator, "discharge_ramp_v_per_s:=10000.0")
    with ros_context(ros_domain) as ctx:
        client = RigClient(ctx)
        try:
            client.wait_ready()
            _watchdog_scenario(emulator, client)
        finally:
            client.close()
    proc.stop()


def _watchdog_scenario(emu, client):
    for _attempt in range(3):
        client.call("reset")
        assert client.call("arm").success
        client.drive_to(emu, 2000.0)
        t_reached = time.monotonic()
        client.stream(2000.0, 0.1)
        t_last = client.last_publish_s
        # this test process starved for longer than the timeout while publishing
        # (seen on a fully loaded CI machine) trips the watchdog early: try again
        if all(w.voltage_v == pytest.approx(2000.0, abs=1e-3)
               for w in writes_after(emu, t_reached) if w.t_s <= t_last):
            break
    else:
        pytest.fail("could not hold a 2 kV command stream without a gap > watchdog timeout")
    wait_for(lambda: any(w.voltage_v == 0.0 for w in writes_after(emu, t_last)), 10.0,
             "0 V at the DAC", client)
    ws = writes_after(emu, t_last)
    first_zero = next(w for w in ws if w.voltage_v == 0.0)
    delay = first_zero.t_s - t_last
    # never before timeout + 200 ms ramp (2 kV at 10 kV/s); the upper bound leaves room
    # for a loaded machine (benchmarks/driver_watchdog.py measures the real figure)
    # (the first ramp step spans the loop period before the trip: allow one period early)
    assert WD + 0.2 - 0.005 <= delay < WD + 0.2 + 1.0, delay
    assert all(w.voltage_v == pytest.approx(2000.0, abs=1e-3)
               for w in ws if w.t_s < t_last + WD - 0.005), "output must hold until the timeout"
    ramp = [w.voltage_v for w in ws if w.t_s <= first_zero.t_s]
    assert any(0 < v < 2000 for v in ramp), "watchdog must ramp, not jump"
    client.wait_status(lambda s: s.fault and "watchdog" in s.fault_reason, what="watchdog fault")
    assert client.status.level == OutputStatus.ERROR and not client.status.armed
    # refuses to re-arm until reset, and the output stays at 0 meanwhile
    assert not client.call("arm").success
    t1 = time.monotonic()
    client.stream(2000.0, 0.2)
    assert all(w.voltage_v == 0.0 for w in writes_after(emu, t1))
    assert client.call("reset").success
    assert client.call("arm").success


def test_estop_latches_immediately_until_reset(rig):
    emu, _proc, client = rig
    assert client.call("arm").success
    client.drive_to(emu, 4000.0)
    t_call = time.monotonic()
    resp = client.call("estop")
    t_resp = time.monotonic()
    assert resp.success
    client.spin_for(0.05)
    ws = writes_after(emu, t_call)
    # immediate: the first write after the call is already 0 (no ramp through 4 kV..0)
    first_after_resp = [w for w in ws if w.t_s >= t_resp]
    assert first_after_resp and all(w.voltage_v == 0.0 for w in first_after_resp)
    assert all(w.voltage_v in (0.0, pytest.approx(4000.0, abs=1e-3)) for w in ws)
    client.wait_status(lambda s: s.estop_latched and not s.armed, what="estop status")
    t1 = time.monotonic()
    client.stream(4000.0, 0.3)  # latched: commands do nothing
    assert all(w.voltage_v == 0.0 for w in writes_after(emu, t1))
    resp = client.call("arm")
    assert not resp.success and "emergency stop" in resp.message
    assert client.call("reset").success
    client.wait_status(lambda s: not s.estop_latched and not s.armed, what="reset status")
    assert client.call("arm").success
    client.drive_to(emu, 1000.0)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_drives_and_holds_zero_before_exit(rig, sig):
    emu, proc, client = rig
    assert client.call("arm").success
    client.drive_to(emu, 3000.0)
    t_sig = time.monotonic()
    os.kill(proc.pid, sig)
    # keep commanding 3 kV while it shuts down: nothing may be applied
    deadline = time.monotonic() + 10
    while proc.poll() is None and time.monotonic() < deadline:
        client.stream(3000.0, 0.05)
    rc = proc.poll()
    assert rc == 0, proc.output()
    ws = writes_after(emu, t_sig)
    zeros = [w for w in ws if w.voltage_v == 0.0]
    assert ws and ws[-1].voltage_v == 0.0, "last DAC value before exit must be 0 V"
    # held: 0 V is re-written for exit_hold_s (0.2 s) before the link is closed
    assert zeros[-1].t_s - zeros[0].t_s >= 0.15
    first_zero = zeros[0]
    assert all(w.voltage_v == 0.0 for w in ws if w.t_s >= first_zero.t_s)
    assert "output at 0 V" in proc.output()


@pytest.mark.parametrize("driving, rc", [(False, 0), (True, 2)])
def test_exit_when_the_link_goes_away_at_the_same_moment(ros_domain, launch, driving, rc):
    # Ctrl-C of a launch that stops the DAQ side too: no 0 V can be written at exit.
    # 0 V is confirmed only when it was the last value the DAC acknowledged (rc 0);
    # otherwise the driver says so and exits 2 (docs/driver.md).
    emu = DaqEmulator(DaqConfig.from_yaml(DAQ_YAML), FirstOrderPlant(), port=0).start()
    try:
        proc = start_driver(launch, emu)
        with ros_context(ros_domain) as ctx:
            client = RigClient(ctx)
            client.wait_ready()
            if driving:
                assert client.call("arm").success
                client.drive_to(emu, 3000.0)
            emu.cut()                 # the DAQ goes away for good ...
            os.kill(proc.pid, signal.SIGINT)   # ... at the moment of the Ctrl-C
            deadline = time.monotonic() + 15
            while proc.poll() is None and time.monotonic() < deadline:
                client.stream(3000.0, 0.05) if driving else client.spin_for(0.05)
            client.close()
        assert proc.poll() == rc, proc.output()
        if driving:
            assert "0 V NOT confirmed" in proc.output()
        else:
            assert "last value it acknowledged was 0 V" in proc.output()
    finally:
        emu.stop()


def test_connection_cut_mid_run(ros_domain, launch):
    # A device watchdog (as a T7 can be configured) zeroes the DAC 250 ms after
    # the host goes silent; the driver faults, reconnects and writes 0 V.
    emu = DaqEmulator(DaqConfig.from_yaml(DAQ_YAML), FirstOrderPlant(), port=0,
                      link_watchdog_s=0.25).start()
    try:
        proc = start_driver(launch, emu, "reconnect_period_s:=0.1")
        with ros_context(ros_domain) as ctx:
            client = RigClient(ctx)
            client.wait_ready()
            assert client.call("arm").success
            client.drive_to(emu, 3000.0)
            conns = emu.connection_count
            emu.cut(0.6)  # returns once the listener and connections are closed
            t_cut = time.monotonic()
            client.stream(3000.0, 0.3)
            client.wait_status(lambda s: s.fault and "backend" in s.fault_reason,
                               what="link-loss fault")
            assert not client.status.armed
            during = writes_after(emu, t_cut)
            assert [w.source for w in during] == ["device_watchdog"]
            assert during[0].voltage_v == 0.0 and during[0].t_s - t_cut < 0.6
            # back online: the driver reconnects and writes 0 V, still faulted
            wait_for(lambda: emu.connection_count > conns, 5.0, "reconnect", client)
            t_back = time.monotonic()
            client.stream(3000.0, 0.3)
            back = writes_after(emu, t_back)
            assert back and all(w.voltage_v == 0.0 and w.source == "modbus" for w in back)
            assert client.status.fault and not client.status.armed
            assert proc.poll() is None, "driver must survive a lost link"
            assert client.call("reset").success and client.call("arm").success
            client.drive_to(emu, 500.0)
            client.close()
        proc.stop()
    finally:
        emu.stop()


def test_single_publisher_policy_refuses_commands(ros_domain, launch, emulator):
    proc = start_driver(launch, emulator, "single_publisher_only:=true")
    with ros_context(ros_domain) as ctx:
        client = RigClient(ctx)
        client.wait_ready()
        intruder = client.node.create_publisher(VoltageCommand, COMMAND_TOPIC, 10)
        client.wait_status(lambda s: s.command_publishers == 2, timeout=5,
                           what="2 publishers counted")
        assert client.call("arm").success
        t0 = time.monotonic()
        client.stream(3000.0, 0.3)
        assert all(w.voltage_v == 0.0 for w in writes_after(emulator, t0))
        # Every command is rejected, so none is valid: the output stays at 0 V, armed, and
        # the watchdog -- which times from the first valid command after arming (issue 19)
        # -- does not run. (Before that rule this waited for a watchdog fault here.)
        client.wait_status(lambda s: s.rejected_commands > 10 and s.armed and not s.fault,
                           what="rejections")
        assert all(w.voltage_v == 0.0 for w in writes_after(emulator, t0))
        # the intruder gone, the same stream drives the output, and when it stops the
        # watchdog (running since that first valid command) faults and zeroes it
        client.node.destroy_publisher(intruder)
        client.wait_status(lambda s: s.command_publishers == 1, timeout=5,
                           what="1 publisher counted")
        client.drive_to(emulator, 3000.0)
        client.wait_status(lambda s: s.fault and "watchdog" in s.fault_reason,
                           what="watchdog fault after the stream stopped")
        client.spin_until(lambda: emulator.writes()[-1].voltage_v == 0.0, 5, "0 V at the DAC")
        client.close()
    proc.stop()


def _check_limits(writes, limit, slew, jitter_s=0.02):
    assert writes
    worst = max(abs(w.voltage_v) for w in writes)
    assert worst <= limit * (1 + 1e-6), f"DAC written {worst} V beyond the {limit} V limit"
    for a, b in zip(writes, writes[1:], strict=False):
        dv = abs(b.voltage_v - a.voltage_v)
        assert dv <= slew * (b.t_s - a.t_s + jitter_s) + 1e-6, \
            f"slew violated: {a.voltage_v:.1f} -> {b.voltage_v:.1f} V in {(b.t_s - a.t_s) * 1e3:.2f} ms"
    # windows of >= 100 ms: the average rate may not exceed the slew limit either
    j = 0
    for a in writes:
        while j < len(writes) and writes[j].t_s - a.t_s < 0.1:
            j += 1
        if j == len(writes):
            break
        b = writes[j]
        assert abs(b.voltage_v - a.voltage_v) <= slew * (b.t_s - a.t_s + jitter_s) + 1e-6


WRONG_TYPE_PUBLISHER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("wrong_type_publisher")
pub = node.create_publisher(String, "/hasel/voltage_command", 10)
node.create_timer(0.01, lambda: pub.publish(String(data="10000")))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def test_fuzzed_command_stream_never_exceeds_limits(ros_domain, launch, emulator):
    limit, slew = 6000.0, 20_000.0
    proc = start_driver(launch, emulator, f"voltage_limit_v:={limit}",
                        f"slew_limit_v_per_s:={slew}")
    # a publisher of the wrong type on the command topic, in another process
    launch(code=WRONG_TYPE_PUBLISHER, name="wrong_type_publisher")
    rnd = random.Random(20240611)
    specials = [math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308, 1e30, -1e30,
                5e-324, -0.0, 6000.0000001, -6000.0000001, 1e5, -1e5]
    with ros_context(ros_domain) as ctx:
        client = RigClient(ctx)
        client.wait_ready()
        client.wait_status(lambda s: s.command_publishers == 2, timeout=15,
                           what="the wrong-type publisher counted")
        client.call("reset")  # a startup hiccup on a loaded machine must not stop the fuzz
        assert client.call("arm").success
        t0 = time.monotonic()
        sent = 0
        # at least 3 s and 400 commands (a loaded machine publishes slower), at most 20 s
        while (time.monotonic() < t0 + 3.0 or sent < 400) and time.monotonic() < t0 + 20.0:
            mode = rnd.random()
            if mode < 0.15:  # bursts without spinning in between
                for _ in range(rnd.randint(20, 200)):
                    client.publish(rnd.choice(specials + [rnd.uniform(-2e4, 2e4)]))
                    sent += 1
                client.spin_for(0.005)
            elif mode < 0.25:  # a pause longer than the watchdog -> fault; reset and re-arm
                client.spin_for(rnd.uniform(WD + 0.01, WD + 0.07))
                client.call("reset")
                client.call("arm")
            elif mode < 0.55:  # pure noise: random floats and specials at random intervals
                for _ in range(rnd.randint(10, 40)):
                    v = rnd.choice(specials) if rnd.random() < 0.3 else rnd.uniform(-1.5e4, 1.5e4)
                    client.publish(v)
                    sent += 1
                    client.spin_for(rnd.uniform(0.0, 0.008))
            else:  # hold a large target for a while (drives the output to the limit),
                # with garbage interleaved
                target = rnd.choice([-1, 1]) * rnd.uniform(4000.0, 3e4)
                t_hold = time.monotonic() + rnd.uniform(0.15, 0.4)
                while time.monotonic() < t_hold:
                    client.publish(target if rnd.random() > 0.3 else rnd.choice(specials))
                    sent += 1
                    client.spin_for(rnd.uniform(0.001, 0.008))
        client.spin_for(0.2)
        ws = writes_after(emulator, t0)
        assert len(ws) > 100 and sent >= 400
        _check_limits(ws, limit, slew)
        assert max(abs(w.voltage_v) for w in ws) > 0.5 * limit, "fuzz never drove the output"
        assert proc.poll() is None, "driver died on the fuzzed stream"
        client.wait_status(lambda s: s.rejected_commands > 20, what="rejections counted")
        client.close()
    proc.stop()
    assert "rejected voltage command" in proc.output()
    assert "2 publisher(s)" in proc.output()  # the wrong-type publisher was counted


def test_emulator_on_the_hasel_model_plant(ros_domain, launch):
    """The emulator driven by the real hasel_model plant, through the driver."""
    try:
        from hasel_model import Plant  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"hasel_model.Plant not available yet: {exc}")
    emu = DaqEmulator(DaqConfig.from_yaml(DAQ_YAML), "model", port=0).start()
    try:
        proc = start_driver(launch, emu)
        with ros_context(ros_domain) as ctx:
            client = RigClient(ctx)
            client.wait_ready()
            assert client.call("arm").success
            client.drive_to(emu, 4000.0)
            # the plant process may run slower than real time on a loaded machine:
            # keep commanding until its voltage monitor reads the programmed value
            t0 = time.monotonic()
            while not (client.meas and client.meas[-1].voltage_v == pytest.approx(4000.0,
                                                                                   rel=1e-3)):
                assert time.monotonic() - t0 < 20, "voltage monitor never read 4 kV"
                client.stream(4000.0, 0.05)
            client.stream(4000.0, 0.3)
            m = client.meas[-1]
            assert m.voltage_v == pytest.approx(4000.0, rel=1e-3)
            assert math.isfinite(m.tip_m) and m.tip_valid
            assert abs(m.tip_m) > 1e-5, "the model's tip did not move at 4 kV"
            assert emu.plant.time_s > 0.0
            client.close()
        proc.stop()
    finally:
        emu.stop()
