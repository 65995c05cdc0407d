"""IDA-PBC controller with integral action for a curling HASEL actuator.

The core (this package's top-level modules) imports no rclpy; the controller
node lives in ``hasel_control.nodes``.

>>> from hasel_model import HaselModel, HaselParameters
>>> from hasel_control import Gains, IdaPbcController
>>> ctl = IdaPbcController(HaselModel(HaselParameters.default(4)), Gains.paper())
>>> target = ctl.set_setpoint(0.02)          # U* and x* for h* = 2 cm
>>> out = ctl.compute(x, dt_s=1e-3)          # out.voltage_v, out.saturated, ...
"""
from .controller import ControlOutput, IdaPbcController, Target
from .errors import (
                     ControlError,
                     GainError,
                     InvalidSetpointError,
                     InvalidStateError,
                     NoSetpointError,
                     SamplePeriodError,
                     UnreachableSetpointError,
)
from .gains import GAIN_FIELDS, NODE_RATE_GAINS, PAPER_GAINS, Gains, physical_charge_gain

__all__ = ["ControlError", "GainError", "InvalidSetpointError", "InvalidStateError",
           "NoSetpointError", "SamplePeriodError", "UnreachableSetpointError",
           "GAIN_FIELDS", "NODE_RATE_GAINS", "PAPER_GAINS", "Gains", "physical_charge_gain",
           "ControlOutput", "IdaPbcController", "Target"]
