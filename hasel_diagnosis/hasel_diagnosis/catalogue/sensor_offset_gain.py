"""Sensor zero offset and gain error: y_meas = gain * y + offset.

Physics
-------
A laser displacement sensor reports distance from its own reference; the tip's
zero is set by the user (a "zero" button or an offset subtracted in the DAQ)
with the actuator at rest, and drifts with temperature (Keyence LK-G: 0.01 %
of full scale per degC) or is set with the actuator not quite at rest (a film
that has crept, a charge retained from the last run): offsets of tens to
hundreds of um on a 30 mm stroke. The gain error comes from the analog output's
scaling (a +-10 V output read with a wrong range or a mistyped mm/V factor),
and from a sensor tilted by alpha against the motion (cos alpha: 0.985 at 10 deg)
or aimed at a point of the last link that is not its tip.

``sensor_offset`` is identifiable from any record that rests at 0 V (the model's
rest tip is 0). ``sensor_gain`` is not, from the tip alone: at small angles the
tip is proportional to gamma1^2 / K_b, so a gain error is absorbed by them, and
only the curvature of large strokes (sin phi against phi) is left. A calibration
against a known displacement (a gauge block or a micrometer stage) pins it; the
diagnosis keeps it in the catalogue so that a record which does show it (large
strokes) can name it, and so that the refit of gamma1 / K_b is not blamed on
the actuator.

Not PH elements: pure functions of the simulated tip samples.
"""
from __future__ import annotations

from .signal_chain import SignalStage
from .spec import ParamSpec


class SensorOffset(SignalStage):
    """Constant offset offset_m on the tip (signed)."""

    name = "sensor_offset"
    kind = "output"
    PARAMS = (
        ParamSpec("offset_m", "m", 0.0, (-5e-3, 5e-3), (-2e-4, 0.0, 2e-4), (5e-5, 5e-4),
                  "tip reading with the actuator at rest (either sign)", signed=True,
                  scale=1e-4),
    )

    def apply(self, t_s, values):
        _, y, _ = self._check(t_s, values)
        return y + self.params["offset_m"]


class SensorGain(SignalStage):
    """Gain error of the tip reading (1 = calibrated)."""

    name = "sensor_gain"
    kind = "output"
    PARAMS = (
        ParamSpec("gain", "1", 1.0, (0.5, 2.0), (0.9, 1.0, 1.1), (0.9, 1.1),
                  "recorded over true tip displacement (scaling, tilt cos alpha)"),
    )

    def apply(self, t_s, values):
        _, y, _ = self._check(t_s, values)
        return y * self.params["gain"]
