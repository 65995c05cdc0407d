"""A plant that holds its state and is advanced by a caller (zero-order hold).

:class:`Plant` is the caller's side; the integration behind it is a
:class:`PlantSolver`, chosen by name from :data:`PLANT_SOLVERS` (the contract
of scipy's ``OdeSolver``: a solver is built for one model, checks its arguments
when it is built, and then only advances). Used by the simulated-plant node and
the DAQ emulator.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError
from .integrators import FittedDiscreteGradient


class PlantSolver:
    """The contract a plant's integrator fulfils.

    A solver holds its own state representation (the full state, or a reduced one)
    and converts at the boundary: ``set_state`` takes and ``full_state`` returns the
    model's full state vector. Subclasses check in ``__init__`` that they can
    integrate the model they are given, and raise :class:`InputError` if not.
    """

    name = "abstract"

    def __init__(self, model, max_step_s: float):
        self.model = model
        self.max_step_s = max_step_s

    def set_state(self, x: np.ndarray) -> None:
        raise NotImplementedError

    def full_state(self, voltage_v: float) -> np.ndarray:
        raise NotImplementedError

    def advance(self, u: float, duration_s: float, d_u: float, d_a: float) -> None:
        """Integrate over ``duration_s`` > 0 with U = u, d_u and d_a held."""
        raise NotImplementedError

    def tip_m(self) -> float:
        raise NotImplementedError

    def current_a(self, voltage_v: float) -> float:
        raise NotImplementedError

    def snapshot(self):
        """An opaque copy of the solver's state (for :meth:`restore`)."""
        raise NotImplementedError

    def restore(self, snap) -> None:
        raise NotImplementedError

    def forget_history(self) -> None:
        """Drop what the solver extrapolates from (after a jump of its state)."""

    def set_refit_rtol(self, rtol: float) -> bool:
        """Set the relative change of the fitted quantities that triggers a refit;
        return whether this solver refits at all."""
        return False


class DiscreteGradientSolver(PlantSolver):
    """The structure-preserving fitted discrete gradient on the full state, in equal
    sub-steps no longer than ``max_step_s``; any model, base or extended."""

    name = "dg"

    def __init__(self, model, max_step_s: float):
        if getattr(model, "family", "curling") != "curling":
            raise InputError(f"Plant(method='dg') integrates the curling family; a "
                             f"{model.family!r} model runs on method='fast'")
        super().__init__(model, max_step_s)
        self._integ = FittedDiscreteGradient(model, max_step_s)
        self._x = None

    def set_state(self, x):
        self._x = x

    def full_state(self, voltage_v):
        return self._x

    def advance(self, u, duration_s, d_u, d_a):
        m = max(1, int(np.ceil(duration_s / self.max_step_s - 1e-9)))
        self._integ.set_step(duration_s / m)
        x = self._x
        for _ in range(m):
            x, _info = self._integ.step_robust(x, u, d_u=d_u, d_a=d_a)
        self._x = x

    def tip_m(self):
        return self.model.tip_m(self._x)

    def current_a(self, voltage_v):
        return self.model.output(self._x)

    def snapshot(self):
        return self._x.copy()

    def restore(self, snap):
        self._x = snap.copy()
        self.forget_history()    # its extrapolation history is of later steps

    def forget_history(self):
        self._integ.reset_history()

    def set_refit_rtol(self, rtol):
        self._integ.fit_rtol = rtol
        return True


class FastSolver(PlantSolver):
    """The compiled adaptive fast path (:mod:`hasel_model.fast`), base model only;
    its steps are adaptive (``max_step_s`` unused). The full state is rebuilt with
    l_p on the invariant curve and Q = C V_C."""

    name = "fast"

    def __init__(self, model, max_step_s: float):
        if model.extensions:
            raise InputError("Plant(method='fast') supports the base model only; use 'dg' "
                             f"for extensions {[e.name for e in model.extensions]}")
        super().__init__(model, max_step_s)
        from .families import family_of
        from .fast import elements_of
        self._fast = family_of(model).fast_simulator(model.params, elements_of(model))
        self._xf: np.ndarray | None = None
        self._cache = None

    @property
    def simulator(self):
        """The FastSimulator behind this solver."""
        return self._fast

    @property
    def reduced_state(self) -> np.ndarray:
        """The fast path's own state (rows ``hasel_model.fast.STATE_ROWS``), a copy."""
        assert self._xf is not None      # set by Plant.reset
        return self._xf.copy()

    def set_state(self, x):
        self._xf = self._fast.from_full(self.model, self.model.layout.check(x))
        self._cache = None

    def _outputs(self, voltage_v):
        """(full state, current), computed once per state: a 1 kHz plant reads both
        every tick, and each needs the kernel's derivative."""
        if self._cache is None:
            self._cache = self._fast.full_state_and_current(self.model, self._xf, voltage_v)
        return self._cache

    def full_state(self, voltage_v):
        return self._outputs(voltage_v)[0].copy()

    def advance(self, u, duration_s, d_u, d_a):
        self._xf = self._fast.advance(self._xf, u + d_a, duration_s, d_u=d_u)
        self._cache = None

    def tip_m(self):
        return self._fast.tip_m(self._xf)

    def current_a(self, voltage_v):
        return self._outputs(voltage_v)[1]

    def snapshot(self):
        return self._xf.copy()

    def restore(self, snap):
        self._xf = snap.copy()
        self._cache = None


#: the plant's integrators by name
PLANT_SOLVERS = {"dg": DiscreteGradientSolver, "fast": FastSolver}


class Plant:
    """A plant that holds its state and is advanced by the caller (zero-order hold).

    Parameters
    ----------
    model : HaselModel
    max_step_s : float
        Largest internal integration step (default 1 ms).
    x0 : array_like, optional
        Initial state (default rest).
    method : {"dg", "fast"}
        The integrator (:data:`PLANT_SOLVERS`): the structure-preserving discrete
        gradient (default) or the compiled fast path (base model only; ``max_step_s``
        then unused, the steps are adaptive; ``state`` is rebuilt from the fast state
        with l_p on the invariant curve and Q = C V_C).
    """

    def __init__(self, model, max_step_s: float = 1e-3, x0=None, method: str = "dg"):
        self.model = model
        self.max_step_s = float(max_step_s)
        if not np.isfinite(self.max_step_s) or self.max_step_s <= 0:
            raise InputError(f"max_step_s must be positive, got {max_step_s!r}")
        if method not in PLANT_SOLVERS:
            raise InputError(f"method must be one of {sorted(PLANT_SOLVERS)}, got {method!r}")
        self.method = method
        self._solver = PLANT_SOLVERS[method](model, self.max_step_s)
        self.reset(x0)

    @property
    def solver(self) -> PlantSolver:
        """The integrator behind the plant (:data:`PLANT_SOLVERS`)."""
        return self._solver

    @property
    def state(self) -> np.ndarray:
        """The full state [theta, l_p, p, phi, Q, ...] (a copy for method='fast')."""
        return self._solver.full_state(self.voltage_v)

    @state.setter
    def state(self, x) -> None:
        self._solver.set_state(x)

    def set_refit_rtol(self, rtol: float) -> bool:
        """Relative change of the fitted quantities (1/C, d) beyond which the
        discrete gradient refits its step (:class:`FittedDiscreteGradient`
        ``fit_rtol``). Returns False, changing nothing, for a solver that does not
        refit (the fast path refreshes its Newton matrix by its own rules)."""
        r = float(rtol)
        if not np.isfinite(r) or r <= 0:
            raise InputError(f"refit_rtol must be a positive number, got {rtol!r}")
        return self._solver.set_refit_rtol(r)

    def snapshot(self):
        """An opaque copy of the plant (state, time, voltage) for :meth:`restore`;
        cheaper than ``state`` for the fast path, which would rebuild the full state."""
        return (self.method, self._solver.snapshot(), self.time_s, self.voltage_v)

    def restore(self, snap) -> None:
        """Back to a :meth:`snapshot` of this plant."""
        kind, x, t, v = snap
        if kind != self.method:
            raise InputError(f"a {kind!r} snapshot cannot restore a {self.method!r} plant")
        self._solver.restore(x)
        self.time_s, self.voltage_v = t, v

    def reset(self, x0=None) -> None:
        """Back to rest (or to x0) at t = 0."""
        self.voltage_v = 0.0
        self.state = self.model.rest_state() if x0 is None else self.model.layout.check(x0)
        self.time_s = 0.0
        self._solver.forget_history()

    def advance(self, voltage_v: float, duration_s: float, d_u: float = 0.0, d_a: float = 0.0) -> None:
        """Hold ``voltage_v`` (+ d_a) and torque d_u for ``duration_s`` seconds."""
        u = self.model.check_voltage(voltage_v)
        dur = float(duration_s)
        if not np.isfinite(dur) or dur < 0:
            raise InputError(f"duration_s must be >= 0 and finite, got {duration_s!r}")
        if dur == 0.0:
            return
        self._solver.advance(u, dur, float(d_u), float(d_a))
        self.time_s += dur
        self.voltage_v = u + float(d_a)

    @property
    def tip_m(self) -> float:
        return self._solver.tip_m()

    @property
    def current_a(self) -> float:
        """The model's output y (the paper's i_e, power-conjugate to U), A."""
        return self._solver.current_a(self.voltage_v)
