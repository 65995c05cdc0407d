"""The simulated rig without ROS: plant + output safety guard + sensors.

:class:`SimRig` is what the sim node advances. One :meth:`SimRig.tick`
moves the rig by one sensor period:

1. the guard (the same :class:`hasel_driver.safety.OutputGuard` the real
   driver uses) gives the voltage the amplifier applies at ``t``;
2. the plant holds it (plus the actuated disturbance d_a) and the torque d_u
   for one period;
3. the sensors are sampled at the new time.

The rig keeps its own time ``time_s`` (sim time). The caller decides how it
maps to the wall clock (real time or as fast as possible).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hasel_driver.safety import GuardConfig, OutputGuard
from hasel_model import ConvergenceError, HaselModel, Plant

from .sensor_model import Reading, SensorConfig, SensorModel

__all__ = ["SimRig", "TickResult"]


@dataclass(frozen=True)
class TickResult:
    """What one tick produced: the time, the DAQ reading and the true state."""

    time_s: float
    reading: Reading
    state: np.ndarray
    tip_m: float
    applied_voltage_v: float   # amplifier output + d_a, what the plant saw over the tick
    current_a: float


class SimRig:
    """Plant, guard and sensors advanced together in sensor periods.

    Parameters
    ----------
    model : HaselModel
    period_s : float
        Sensor period (one tick), s; > 0.
    guard_config : GuardConfig, optional
    sensor_config : SensorConfig, optional
    integration_step_s : float, optional
        Largest internal step of the plant's integrator (default: the period).
    start_armed : bool
        The sim starts armed (default) so a controller can drive it at once.
    seed : int, optional
        Seed of the sensor noise.
    refit_rtol : float, optional
        Refit tolerance of the plant's integrator (see
        :class:`hasel_model.FittedDiscreteGradient`); default: the model's.
    integrator : {"fast", "dg"}
        The plant's integrator: the compiled fast path (default; base model only,
        a model with extensions always uses "dg") or the discrete gradient.
    """

    def __init__(self, model: HaselModel, period_s: float, *,
                 guard_config: GuardConfig | None = None,
                 sensor_config: SensorConfig | None = None,
                 integration_step_s: float | None = None,
                 start_armed: bool = True, seed: int | None = 0,
                 refit_rtol: float | None = None, integrator: str = "fast"):
        if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"period_s must be a positive finite number, got {period_s!r}")
        self.model = model
        self.period_s = float(period_s)
        step = self.period_s if integration_step_s is None else float(integration_step_s)
        if integrator not in ("fast", "dg"):
            raise ValueError(f"integrator must be 'fast' or 'dg', got {integrator!r}")
        # the fast plant (hasel_model.fast, ~20 us per 1 ms tick) holds the base model;
        # a plant with extensions runs on the structure-preserving DG (~1-3 ms per tick)
        self.integrator = "dg" if model.extensions else integrator
        self.plant = Plant(model, max_step_s=step, method=self.integrator)
        if refit_rtol is not None:
            self.plant.set_refit_rtol(refit_rtol)
        self.guard = OutputGuard(guard_config, start_armed=start_armed, now_s=0.0)
        self.sensors = SensorModel(sensor_config, seed=seed)
        self.d_u_nm = 0.0
        self.d_a_v = 0.0
        self.ticks = 0
        self.time_s = 0.0
        self.output_v = 0.0
        self.substep_retries = 0

    def set_disturbance(self, d_u_nm: float, d_a_v: float) -> None:
        """Hold the torque d_u (N*m) and input disturbance d_a (V) from now on."""
        for name, v in (("d_u_nm", d_u_nm), ("d_a_v", d_a_v)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        self.d_u_nm, self.d_a_v = float(d_u_nm), float(d_a_v)

    def command(self, voltage_v, now_s: float | None = None):
        """Pass a voltage command to the guard (at sim time unless ``now_s`` given)."""
        return self.guard.command(voltage_v, self.time_s if now_s is None else now_s)

    def _advance(self, u: float) -> None:
        """Advance the plant one period; on a non-converging implicit step, retry
        the period in 2, 4, ... 64 sub-steps (counted in ``substep_retries``)."""
        chunks = 1
        while True:
            try:
                if chunks == 1:
                    self.plant.advance(u, self.period_s, d_u=self.d_u_nm, d_a=self.d_a_v)
                else:
                    for _ in range(chunks):
                        self.plant.advance(u, self.period_s / chunks, d_u=self.d_u_nm,
                                           d_a=self.d_a_v)
                return
            except ConvergenceError:
                if chunks >= 64:
                    raise
                self.plant.restore(self._before)
                chunks *= 2
                self.substep_retries += 1

    def sample(self) -> TickResult:
        """Sample the sensors at the current time without advancing (the t = 0 sample)."""
        x = self.plant.state
        tip = self.plant.tip_m
        applied = self.output_v + self.d_a_v
        current = float(self.plant.current_a)
        reading = self.sensors.sample(self.time_s, tip_m=tip, voltage_v=applied,
                                      current_a=current)
        return TickResult(self.time_s, reading, x.copy(), tip, applied, current)

    def tick(self, guard_time_s: float | None = None) -> TickResult:
        """Advance one sensor period and sample the sensors at the new time.

        ``guard_time_s`` is the time passed to the guard for this tick (the
        wall clock in real-time mode, like the driver); default: sim time.
        """
        u = self.guard.update(self.time_s if guard_time_s is None else guard_time_s)
        self._before = self.plant.snapshot()
        self.output_v = u
        self._advance(u)
        self.ticks += 1
        self.time_s = self.ticks * self.period_s   # no drift from summing periods
        return self.sample()
