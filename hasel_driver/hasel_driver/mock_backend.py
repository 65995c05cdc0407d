"""An in-process mock of the rig's hardware (the driver's ``backend: mock``). No ROS,
no network, no pymodbus.

The voltage monitor reads back the programmed voltage, the current monitor
``C dU/dt``, and the tip follows a first-order stand-in plant
(:class:`~hasel_driver.emulator.FirstOrderPlant`) advanced by the wall time between
calls. It checks what the driver node does with a backend (the guard, the loop, the
services, the exit path) without hardware -- not the plant: use the sim for that.
"""
from __future__ import annotations

import math
import time

from .backend import Backend, BackendError, Sample

__all__ = ["MockBackend", "make_mock_backend"]


class MockBackend(Backend):
    """In-process backend; ``range_v`` is the amplifier range it clamps to again."""

    def __init__(self, range_v: float = 10_000.0, clock=time.monotonic):
        from .emulator import FirstOrderPlant

        self.range_v = float(range_v)
        self._clock = clock
        self._plant = FirstOrderPlant()
        self._up = False
        self._u = 0.0
        self._t = None

    def connect(self) -> None:
        self._up = True
        self._t = self._clock()

    def close(self) -> None:
        self._up = False

    @property
    def connected(self) -> bool:
        return self._up

    def _advance(self) -> None:
        now = self._clock()
        if self._t is not None and now > self._t:
            self._plant.advance(self._u, now - self._t)
        self._t = now

    def write_voltage(self, voltage_v: float) -> float:
        if not self._up:
            raise BackendError("mock backend: not connected")
        self._advance()
        v = float(voltage_v) if math.isfinite(voltage_v) else 0.0
        self._u = min(max(v, -self.range_v), self.range_v)
        return self._u

    def read(self) -> Sample:
        if not self._up:
            raise BackendError("mock backend: not connected")
        self._advance()
        p = self._plant
        return Sample(p.tip_m, True, self._u, p.current_a, True)

    def describe(self) -> str:
        return f"mock (in-process, +-{self.range_v:g} V, first-order tip)"


def make_mock_backend(settings) -> MockBackend:
    """The registry's factory: a mock with the amplifier range of ``settings``
    (``amplifier_range_v``, default 10 kV)."""
    return MockBackend(range_v=float(settings.get("amplifier_range_v", 10_000.0)))
