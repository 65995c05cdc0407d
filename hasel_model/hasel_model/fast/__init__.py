"""The fast path: a compiled, adaptive, stiff integrator of the quasi-static-charge model.

For long open-loop runs (identification, diagnosis, the sim node, benchmarks) where
the structure-preserving :class:`hasel_model.FittedDiscreteGradient` is too slow.
See :mod:`hasel_model.fast.kernel` for the model reduction and the method, and
``docs/model.md`` ("The fast path") for its accuracy against the full model.
"""
from .arrays import BASE, ELEMENT_SLOTS, STATE_ROWS, base_array, element_array
from .kernel import HAVE_NUMBA
from .simulator import DEFAULT_RTOL, FastRun, FastSimulator, elements_of, warm_up

__all__ = ["BASE", "ELEMENT_SLOTS", "STATE_ROWS", "base_array", "element_array", "HAVE_NUMBA",
           "DEFAULT_RTOL", "FastRun", "FastSimulator", "elements_of", "warm_up"]
