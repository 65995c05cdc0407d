"""hasel_driver node in-process with a fake backend: an exception in a callback
drives and holds 0 V; parameters are validated; the params file matches the
declared defaults."""
from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from ros_helpers import ros_context

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from hasel_driver.backend import Backend, BackendError, Sample  # noqa: E402
from hasel_driver.nodes.driver_node import PARAMETERS, DriverNode, spin_safely  # noqa: E402

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

ROOT = Path(__file__).resolve().parents[1]


class FakeBackend(Backend):
    def __init__(self, fail_after=None, exc=None):
        self.writes: list[tuple[float, float]] = []
        self.reads = 0
        self.fail_after = fail_after
        self.exc = RuntimeError("boom in read()") if exc is None else exc
        self._up = False

    def connect(self):
        self._up = True

    def close(self):
        self._up = False

    @property
    def connected(self):
        return self._up

    def read(self):
        self.reads += 1
        if self.fail_after is not None and self.reads > self.fail_after:
            raise self.exc
        return Sample(0.001, True, self.writes[-1][1] if self.writes else 0.0, 0.0, True)

    def write_voltage(self, voltage_v):
        if not self._up:
            raise BackendError("not connected")
        self.writes.append((time.monotonic(), voltage_v))
        return voltage_v


def test_exception_in_a_callback_drives_and_holds_zero(ros_domain):
    backend = FakeBackend()
    with ros_context(ros_domain) as ctx:
        node = DriverNode(backend=backend, context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        assert node.guard.arm(time.monotonic())[0]
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            node.guard.command(2000.0, time.monotonic())
            ex.spin_once(timeout_sec=0.005)
        assert backend.writes[-1][1] == pytest.approx(2000.0)
        backend.fail_after = backend.reads  # next read raises RuntimeError (not a BackendError)
        t_fail = time.monotonic()
        rc = spin_safely(node, executor=ex)
        assert rc == 1
        after = [v for t, v in backend.writes if t >= t_fail]
        assert after and after[-1] == 0.0
        zeros = [t for t, v in backend.writes if t >= t_fail and v == 0.0]
        assert zeros[-1] - zeros[0] >= 0.15, "0 V must be held for exit_hold_s"
        assert not backend.connected
        assert node.guard.estop_latched
        node.destroy_node()


def test_parameters_are_validated(ros_domain):
    with ros_context(ros_domain) as ctx:
        node = DriverNode(backend=FakeBackend(), context=ctx)
        bad = node.set_parameters([Parameter("voltage_limit_v", value=12_000.0)])[0]
        assert not bad.successful and "amplifier" in bad.reason
        out_of_range = node.set_parameters([Parameter("watchdog_timeout_s", value=100.0)])[0]
        assert not out_of_range.successful
        ok = node.set_parameters([Parameter("voltage_limit_v", value=5_000.0)])[0]
        assert ok.successful and node.guard.config.voltage_limit_v == 5000.0
        read_only = node.set_parameters([Parameter("rate_hz", value=100.0)])[0]
        assert not read_only.successful
        node.guard.arm(time.monotonic())
        armed = node.set_parameters([Parameter("slew_limit_v_per_s", value=1e4)])[0]
        assert not armed.successful and "disarm" in armed.reason
        node.destroy_node()


def test_invalid_params_file_values_refuse_to_start(ros_domain):
    with ros_context(ros_domain) as ctx:
        from rclpy.parameter import Parameter as P
        with pytest.raises(ValueError, match="amplifier"):
            DriverNode(backend=FakeBackend(), context=ctx,
                       parameter_overrides=[P("voltage_limit_v", value=20_000.0)])


def test_params_file_matches_declared_defaults():
    data = yaml.safe_load((ROOT / "hasel_driver" / "config" / "driver.yaml").read_text())
    params = data["/**"]["ros__parameters"]
    assert set(params) == set(PARAMETERS)
    for name, (default, *_rest) in PARAMETERS.items():
        assert params[name] == default and type(params[name]) is type(default), name


def test_commands_stamped_before_arming_are_never_applied(ros_domain):
    from std_srvs.srv import Trigger

    from hasel_interfaces.msg import VoltageCommand

    with ros_context(ros_domain) as ctx:
        node = DriverNode(backend=FakeBackend(), context=ctx)
        old = node.get_clock().now().to_msg()
        time.sleep(0.01)
        assert node._on_arm(None, Trigger.Response()).success
        stale = VoltageCommand(voltage_v=5000.0)
        stale.header.stamp = old  # queued before arming, delivered after
        node._on_command(stale)
        assert node.guard.status().requested_voltage_v == 0.0
        fresh = VoltageCommand(voltage_v=1000.0)
        fresh.header.stamp = node.get_clock().now().to_msg()
        node._on_command(fresh)
        assert node.guard.status().requested_voltage_v == 1000.0
        unstamped = VoltageCommand(voltage_v=800.0)  # stamp 0: not known, accepted
        node._on_command(unstamped)
        assert node.guard.status().requested_voltage_v == 800.0
        node.destroy_node()


def test_backend_parameter_picks_the_backend(ros_domain):
    from std_srvs.srv import Trigger

    from hasel_driver.backends import BackendConfigError
    from hasel_driver.mock_backend import MockBackend

    with ros_context(ros_domain) as ctx:
        node = DriverNode(context=ctx, parameter_overrides=[Parameter("backend", value="mock")])
        assert isinstance(node.backend, MockBackend) and node.link.up
        assert node._on_arm(None, Trigger.Response()).success
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            node.submit_command(2000.0, time.monotonic())
            node._on_loop()
            time.sleep(0.002)
        assert node.link.last_written_v == pytest.approx(2000.0)
        assert node.on_exit() == 0 and node.link.last_written_v == 0.0   # 0 V written on exit
        node.destroy_node()
        with pytest.raises(BackendConfigError, match="unknown backend 'labjack'"):
            DriverNode(context=ctx, parameter_overrides=[Parameter("backend", value="labjack")])
