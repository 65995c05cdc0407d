"""Sensor averaging: the recorded tip is the mean of the true tip over the last T_avg.

Physics
-------
Laser displacement sensors average internally before they output a value: the
Keyence LK-G5000 and LK-H series offer a moving average of 1 to 262 144 samples
at sampling cycles of 20 us to 1 ms, the Micro-Epsilon optoNCDT 1420/2300 a
moving or median average of 2 to 4096 values; the default settings (64 to 512
samples at 0.2-1 ms) give windows of tens of ms, and users raise them to quiet a
noisy reading of a translucent film. An analog output stage and the DAQ's
anti-aliasing filter add a low-pass of the same order. The recorded tip is then

    y_meas(t) = (1 / T_avg) * integral_{t - T_avg}^{t} y(s) ds,

a delay of T_avg / 2 with an attenuation that grows with frequency (notches at
multiples of 1 / T_avg). On a step record it looks like a latency or an
amplifier bandwidth; a high-rate chirp separates them (``hasel_diagnosis.experiments``).
A first-order output filter of corner 1 / (pi T_avg) is indistinguishable from it on
step records and is covered by this element.

Not a PH element: a pure function of the simulated tip samples (the integral of
the linearly interpolated tip, exact for piecewise-linear input; the first value
held before t = 0).
"""
from __future__ import annotations

import numpy as np

from .signal_chain import SignalStage
from .spec import ParamSpec


class SensorAveraging(SignalStage):
    """Moving average over window_s on the tip."""

    name = "sensor_averaging"
    kind = "output"
    PARAMS = (
        ParamSpec("window_s", "s", 0.05, (1e-3, 2.0), (0.01, 0.04, 0.12, 0.4), (0.04, 0.2),
                  "length of the sensor's moving-average window (samples x sampling cycle)"),
    )

    def apply(self, t_s, values):
        t, y, dt = self._check(t_s, values)
        w = self.params["window_s"]
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)])

        def integral(tq):   # of the interpolated tip from t[0] to tq (y[0] held before t[0])
            return _inside(tq, t, y, cum) + np.minimum(tq - t[0], 0.0) * y[0]

        return (integral(t) - integral(t - w)) / w


def _inside(tq, t, y, cum):
    """Exact integral of the piecewise-linear tip from t[0] to tq (tq within [t0, t_end])."""
    tq = np.clip(tq, t[0], t[-1])
    k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
    h = tq - t[k]
    slope = (y[k + 1] - y[k]) / (t[k + 1] - t[k])
    return cum[k] + y[k] * h + 0.5 * slope * h * h
