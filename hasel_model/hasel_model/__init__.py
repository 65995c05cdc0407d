"""Port-Hamiltonian model of the curling HASEL actuator (Cisneros et al., IFAC 2024).

Pure numpy/scipy; imports no ROS. Entry points:

>>> from hasel_model import HaselParameters, HaselModel, EquilibriumSolver, simulate, Plant
>>> model = HaselModel(HaselParameters.default(n=4))
>>> eq = EquilibriumSolver(model).for_tip(0.02)        # U* and x* for h* = 2 cm
>>> res = simulate(model, t_s, voltage=eq.voltage_v)   # open-loop step

Actuator families (curling, peano) behind one interface: :mod:`hasel_model.families`.
"""
from . import inputs
from .equilibrium import Equilibrium, EquilibriumSolver
from .errors import (
                     ConvergenceError,
                     HaselModelError,
                     InputError,
                     ParameterError,
                     StateError,
                     UnreachableSetpointError,
)
from .families import (
    FAMILY_NAMES,
    Family,
    family_of,
    get_family,
    load_parameters,
    make_model,
    parameters_from_dict,
)
from .integrators import FittedDiscreteGradient
from .invariant_curve import InvariantCurve
from .model import HaselModel
from .parameters import DEFAULT_READING, PER_SUBSYSTEM, READINGS, SCALARS, HaselParameters
from .simulate import Plant, SimulationResult, simulate

__all__ = ["HaselParameters", "HaselModel", "READINGS", "DEFAULT_READING", "PER_SUBSYSTEM",
           "SCALARS", "EquilibriumSolver", "Equilibrium", "FittedDiscreteGradient", "InvariantCurve",
           "simulate",            "Plant", "SimulationResult", "inputs",
           "HaselModelError", "ParameterError", "StateError", "InputError",
           "UnreachableSetpointError", "ConvergenceError",
           "FAMILY_NAMES", "Family", "family_of", "get_family", "load_parameters", "make_model",
           "parameters_from_dict"]
