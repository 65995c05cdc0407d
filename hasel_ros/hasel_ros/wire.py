"""Reading the CDR bytes of the graph's hot messages without rclpy message objects.

A node that subscribes with ``raw=True`` gets the serialised message (the
bytes on the wire) instead of a Python message. Building the Python message
(rclpy's ``deserialize``: a C struct, then one Python object per field and
nested header) costs tens of microseconds per message on a loaded machine,
paid 1000 times a second by the controller for its state estimates and 500
times a second by the sim for its commands. The readers here take only the
fields those callbacks use, straight from the bytes, the arrays as numpy views.

The format is ROS 2's: a 4-byte encapsulation header (``00 01``: CDR little
endian, ``00 00``: big endian, as Fast DDS writes with XCDR1), then the fields
in declaration order, each primitive aligned to its size counted from the end
of the header; a string is a uint32 length (with the terminating NUL) and the
bytes; a sequence is a uint32 count and the elements.
``hasel_ros/test/test_wire.py`` checks every reader against rclpy's own
serialisation of random messages.

Imports no rclpy: a reader can be used on bytes from a bag as well.
"""
from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from .stamps import stamp_seconds

__all__ = ["WireError", "CdrReader", "StateEstimateFields", "VoltageCommandFields",
           "read_state_estimate", "read_voltage_command", "stamp_seconds"]


class WireError(ValueError):
    """The bytes are not a CDR message of the expected type."""


_LE = {"I": struct.Struct("<I"), "i": struct.Struct("<i"), "d": struct.Struct("<d"),
       "II": struct.Struct("<iI")}
_BE = {"I": struct.Struct(">I"), "i": struct.Struct(">i"), "d": struct.Struct(">d"),
       "II": struct.Struct(">iI")}


class CdrReader:
    """Sequential reader of one CDR-encapsulated message.

    Parameters
    ----------
    data : bytes
        The serialised message, with its 4-byte encapsulation header.

    Raises
    ------
    WireError
        Too short, an unknown encapsulation, or (from the read methods) a field
        that runs past the end of the data.
    """

    def __init__(self, data: bytes):
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise WireError(f"expected the serialised bytes, got {type(data).__name__}")
        if len(data) < 4:
            raise WireError(f"{len(data)} bytes: shorter than the 4-byte CDR header")
        kind = data[1]
        if data[0] != 0 or kind not in (0, 1):
            raise WireError(f"encapsulation {bytes(data[:2]).hex()} is not CDR "
                            "(allowed: 0000 big endian, 0001 little endian)")
        self.data = data
        self.little = kind == 1
        self._s = _LE if self.little else _BE
        self._dtype = np.dtype("<f8" if self.little else ">f8")
        self.pos = 4

    def _take(self, size: int, align: int) -> int:
        pos = self.pos + (-(self.pos - 4)) % align
        end = pos + size
        if end > len(self.data):
            raise WireError(f"message ends at byte {len(self.data)}, a field needs bytes "
                            f"{pos}..{end}")
        self.pos = end
        return pos

    def uint32(self) -> int:
        return self._s["I"].unpack_from(self.data, self._take(4, 4))[0]

    def int32(self) -> int:
        return self._s["i"].unpack_from(self.data, self._take(4, 4))[0]

    def float64(self) -> float:
        return self._s["d"].unpack_from(self.data, self._take(8, 8))[0]

    def boolean(self) -> bool:
        return self.data[self._take(1, 1)] != 0

    def time(self) -> tuple:
        """A builtin_interfaces/Time: (sec, nanosec)."""
        return self._s["II"].unpack_from(self.data, self._take(8, 4))

    def string(self) -> str:
        size = self.uint32()
        pos = self._take(size, 1)
        raw = bytes(self.data[pos:pos + size])
        return (raw[:-1] if raw.endswith(b"\0") else raw).decode("utf-8", "replace")

    def float64_sequence(self) -> np.ndarray:
        """An unbounded float64[] as a read-only numpy array (a view of the bytes)."""
        count = self.uint32()
        if count == 0:
            return np.empty(0)
        pos = self._take(8 * count, 8)
        return np.frombuffer(self.data, dtype=self._dtype, count=count, offset=pos)

    def header(self) -> tuple:
        """A std_msgs/Header: ((sec, nanosec), frame_id)."""
        return self.time(), self.string()


class StateEstimateFields(NamedTuple):
    """The fields of a hasel_interfaces/StateEstimate a controller uses."""

    stamp: tuple                 # header.stamp (sec, nanosec)
    frame_id: str
    measurement_stamp: tuple     # (sec, nanosec)
    n: int
    theta_rad: np.ndarray
    l_p_m: np.ndarray
    p_nms: np.ndarray
    phi_wb: np.ndarray
    q_c: np.ndarray
    tip_m: float
    voltage_v: float


class VoltageCommandFields(NamedTuple):
    """The fields of a hasel_interfaces/VoltageCommand."""

    stamp: tuple                 # header.stamp (sec, nanosec)
    frame_id: str
    measurement_stamp: tuple     # (sec, nanosec)
    voltage_v: float


def read_state_estimate(data: bytes) -> StateEstimateFields:
    """The header, state arrays, tip and voltage of a serialised StateEstimate (the
    standard deviations, covariance, flags and status that follow are not read)."""
    r = CdrReader(data)
    stamp, frame = r.header()
    meas = r.time()
    n = r.uint32()
    arrays = [r.float64_sequence() for _ in range(5)]
    return StateEstimateFields(stamp, frame, meas, n, *arrays, r.float64(), r.float64())


def read_voltage_command(data: bytes) -> VoltageCommandFields:
    """Every field of a serialised VoltageCommand."""
    r = CdrReader(data)
    stamp, frame = r.header()
    return VoltageCommandFields(stamp, frame, r.time(), r.float64())
