"""hasel_ros.wire against rclpy's own serialisation of random messages."""
import math

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from hasel_interfaces.msg import StateEstimate, VoltageCommand  # noqa: E402
from hasel_ros.wire import WireError, read_state_estimate, read_voltage_command  # noqa: E402

serialize = rclpy_serialization.serialize_message
FIELDS = ("theta_rad", "l_p_m", "p_nms", "phi_wb", "q_c")


def _random_estimate(rng, frame_len, n):
    m = StateEstimate()
    m.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
    m.header.stamp.nanosec = int(rng.integers(0, 10**9))
    m.header.frame_id = "f" * frame_len          # every alignment of what follows
    m.measurement_stamp.sec = int(rng.integers(0, 2**31 - 1))
    m.measurement_stamp.nanosec = int(rng.integers(0, 10**9))
    m.n = n
    lengths = rng.integers(0, 7, size=5)          # also wrong lengths: read as sent
    for name, k in zip(FIELDS, lengths, strict=False):
        setattr(m, name, rng.normal(size=int(k)).tolist())
    m.tip_m = float(rng.normal())
    m.voltage_v = float(rng.normal() * 1e4)
    m.std_dev = rng.random(3).tolist()
    m.status = "s" * int(rng.integers(0, 9))
    return m


@pytest.mark.parametrize("frame_len", range(9))
def test_state_estimate_fields_equal_rclpy(frame_len):
    rng = np.random.default_rng(frame_len)
    for _ in range(20):
        m = _random_estimate(rng, frame_len, int(rng.integers(0, 70)))
        got = read_state_estimate(serialize(m))
        assert got.stamp == (m.header.stamp.sec, m.header.stamp.nanosec)
        assert got.frame_id == m.header.frame_id
        assert got.measurement_stamp == (m.measurement_stamp.sec, m.measurement_stamp.nanosec)
        assert got.n == m.n
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(got, name), np.asarray(getattr(m, name)))
        assert got.tip_m == m.tip_m and got.voltage_v == m.voltage_v


def test_non_finite_values_come_through_unchanged():
    m = _random_estimate(np.random.default_rng(0), 3, 4)
    m.theta_rad = [math.nan, math.inf, -math.inf, 0.0]
    got = read_state_estimate(serialize(m))
    assert np.isnan(got.theta_rad[0]) and got.theta_rad[1] == math.inf
    assert got.theta_rad[2] == -math.inf


@pytest.mark.parametrize("frame", ["", "a", "hasel_base", "αβ"])
def test_voltage_command_fields_equal_rclpy(frame):
    m = VoltageCommand()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    m.header.frame_id = frame
    m.measurement_stamp.sec, m.measurement_stamp.nanosec = 11, 999_999_999
    for v in (0.0, -9876.5, math.nan, 1e300):
        m.voltage_v = v
        got = read_voltage_command(serialize(m))
        assert got.stamp == (12, 345) and got.frame_id == frame
        assert got.measurement_stamp == (11, 999_999_999)
        assert got.voltage_v == v or (math.isnan(v) and math.isnan(got.voltage_v))


def test_truncated_or_foreign_bytes_raise_wire_error():
    data = serialize(_random_estimate(np.random.default_rng(1), 5, 4))
    for bad in (b"", b"\x00\x01", data[:60], b"\x07\x01\x00\x00" + data[4:]):
        with pytest.raises(WireError):
            read_state_estimate(bad)
    with pytest.raises(WireError, match="serialised bytes"):
        read_voltage_command("not bytes")
