"""The fast path's Python face: :class:`FastSimulator` (see :mod:`.kernel` for the method).

>>> sim = FastSimulator(HaselParameters.default(4))
>>> run = sim.simulate(np.arange(0, 10.001, 1e-3), voltage=8862.0)   # 10 s step
>>> run.tip_m[-1]
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, InputError
from ..parameters import HaselParameters
from . import kernel
from .arrays import STATE_ROWS, base_array, curve_table, element_array

#: default relative tolerance; with the row scales below it keeps the tip within
#: ~0.1 um of a tight Radau solution of the full model (tests/benchmarks check it).
DEFAULT_RTOL = 1e-6


@dataclass
class FastRun:
    """Samples of a fast-path run at the requested times.

    Attributes
    ----------
    t_s : (N,) times, s
    states : (N, 5, n) rows ``STATE_ROWS`` per subsystem
    tip_m : (N,) tip position, m
    step_times_s : end times of the accepted steps (to replay, see ``simulate(steps=)``)
    stats : dict of integrator counters (steps, rejected, jacobians, rhs)
    knots : (tu, u, d_u), the zero-order-hold input the kernel integrated (u includes d_a)
    """

    t_s: np.ndarray
    states: np.ndarray
    tip_m: np.ndarray
    step_times_s: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    simulator: FastSimulator | None = field(default=None, repr=False)
    knots: tuple | None = field(default=None, repr=False)

    @property
    def l_p(self) -> np.ndarray:
        """(N, n) l_p = f(theta) on the invariant curve, m (computed on first use)."""
        if getattr(self, "_l_p", None) is None:
            assert self.simulator is not None    # FastSimulator.simulate sets it
            self._l_p = self.simulator.l_p(self.states[:, 0, :])
        return self._l_p

    def row(self, name: str) -> np.ndarray:
        """(N, n) samples of one state row (``"theta"``, ``"p"``, ...) or of ``"l_p"``."""
        if name == "l_p":
            return self.l_p
        return self.states[:, STATE_ROWS.index(name), :]


# A breakpoint whose voltage jump exceeds RESTART_V restarts the step size from
# h_init_s (a new b/M initial layer); above REJAC_V it refreshes the Newton
# Jacobian (and in advance() restarts the trial step); smaller jumps keep both.
RESTART_V = 5000.0
REJAC_V = 200.0
# breakpoint threshold of a signal sampled at 10 kHz by _knots (see jump_v)
SIGNAL_JUMP_V = 200.0


def _knots(t0: float, t1: float, voltage, d_u, d_a, jump_v: float):
    """ZOH knots (tu, u, du, brk) of the inputs over [t0, t1].

    ``voltage`` may be a number, or ``(t_s, v)`` samples held from each time
    (zero-order hold), or any hasel_model.inputs Signal / callable, sampled
    at 10 kHz over the span (held between samples).
    """
    def as_knots(sig, name):
        if sig is None:
            return np.array([t0]), np.array([0.0])
        if isinstance(sig, tuple) and len(sig) == 2:
            ts = np.asarray(sig[0], float)
            vs = np.asarray(sig[1], float)
            if ts.ndim != 1 or ts.shape != vs.shape or ts.size == 0:
                raise InputError(f"{name} samples must be two 1-D arrays of one length, got "
                                 f"{ts.shape} and {vs.shape}")
            if not (np.all(np.isfinite(ts)) and np.all(np.isfinite(vs))):
                raise InputError(f"{name} samples contain NaN or inf")
            if np.any(np.diff(ts) <= 0):
                raise InputError(f"{name} sample times must increase strictly")
            return ts, vs
        if np.isscalar(sig):
            v = float(sig)
            if not np.isfinite(v):
                raise InputError(f"{name} must be finite, got {sig!r}")
            return np.array([t0]), np.array([v])
        from .. import inputs
        s = inputs.as_signal(sig)
        if isinstance(s, inputs.Constant):
            return np.array([t0]), np.array([s.v])
        if isinstance(s, inputs.Step):          # exact knots
            if s.t_step <= t0:
                return np.array([t0]), np.array([s.after])
            return np.array([t0, s.t_step]), np.array([s.before, s.after])
        if isinstance(s, inputs.Samples) and s.hold == "zoh":
            return np.asarray(s.t, float), np.asarray(s.v, float)
        ts = np.arange(t0, t1, 1e-4)
        vs = np.array([s.mean(a, a + 1e-4) for a in ts])
        if not np.all(np.isfinite(vs)):
            raise InputError(f"{name} signal gives NaN or inf on [{t0}, {t1}]")
        sampled.append(name)
        return ts, vs

    sampled: list[str] = []               # names of the signals sampled at 10 kHz here
    tv, vv = as_knots(voltage, "voltage")
    tdu, vdu = as_knots(d_u, "d_u")
    tda, vda = as_knots(d_a, "d_a")
    tu = np.unique(np.concatenate([tv, tdu, tda]))

    def hold(ts, vs):
        idx = np.searchsorted(ts, tu, side="right") - 1
        return vs[np.maximum(idx, 0)]

    u = hold(tv, vv) + hold(tda, vda)
    du = hold(tdu, vdu)
    # a signal sampled here only approximates a smooth input: its 10 kHz steps are not
    # genuine jumps, and making each one a breakpoint would cost 10 000 steps per second
    if "voltage" in sampled or "d_a" in sampled:
        jump_v = max(jump_v, SIGNAL_JUMP_V)
    jumps = np.abs(np.diff(u, prepend=u[0])) > jump_v
    jumps |= np.diff(du, prepend=du[0]) != 0
    jumps[0] = False
    return tu, u, du, jumps


def _stopped_early(stats) -> str:
    """Why kernel.integrate returned False, from its stats."""
    if stats[8] == 1.0:
        return "step size underflow"
    return (f"no progress within {int(stats[1] + stats[2] + stats[3])} step attempts, "
            f"{int(stats[3])} of them Newton failures (a kink of the model's right-hand side?)")


def elements_of(model) -> dict:
    """``{"element.param": value}`` of a HaselModel's extensions, for the fast kernel.

    Raises
    ------
    InputError
        For an extension the kernel has no slots for (the message lists them).
    """
    from .arrays import ELEMENT_SLOTS
    out = {}
    for e in getattr(model, "extensions", ()):
        if getattr(e, "stribeck_ratio", 1.0) != 1.0:
            raise InputError(f"the fast path models friction without a Stribeck hump; "
                             f"{e.describe()} has stribeck_ratio {e.stribeck_ratio}")
        for k, v in e.params.items():
            key = f"{e.name}.{k}"
            if key not in ELEMENT_SLOTS:
                raise InputError(f"the fast path cannot simulate extension {e.name!r} "
                                 f"(parameter {key!r}); it knows {list(ELEMENT_SLOTS)}; "
                                 "use method='dg'")
            out[key] = float(v)
    return out


class FastSimulator:
    """Fast simulation of the base model plus the elements the kernel knows.

    Parameters
    ----------
    params : HaselParameters
    elements : dict, optional
        ``{"element.param": value}`` (see :data:`hasel_model.fast.ELEMENT_SLOTS`).
    rtol : float
        Relative tolerance of the local error (default :data:`DEFAULT_RTOL`).
    h_max_s : float
        Largest step, s.
    jump_v : float
        Voltage changes between consecutive knots larger than this are
        breakpoints (never stepped across), V. The default 0 makes every change
        of a sampled input one: stepping across a knot's change of the held
        input costs accuracy and rejected steps (the error estimate sees the
        kink), far more than stopping at it (60 s of a 1 kHz chirp: 5.7 um and
        27 000 steps across knots of <= 200 V at rtol 3e-6, 1.1 um and 35 000
        steps stopping at all). A signal given as a Signal or callable is sampled
        at 10 kHz and uses at least ``SIGNAL_JUMP_V``.
    du_jump_nm : float
        In :meth:`advance`, a change of d_u larger than this (N*m) restarts the step
        size from its first value; default 0 (any change).
    """

    def __init__(self, params: HaselParameters, elements: dict | None = None,
                 rtol: float = DEFAULT_RTOL, h_max_s: float = 0.05, jump_v: float = 0.0,
                 du_jump_nm: float = 0.0):
        if not isinstance(params, HaselParameters):
            raise TypeError(f"params must be HaselParameters, got {type(params).__name__}")
        for name, v, lo in (("rtol", rtol, 1e-13), ("h_max_s", h_max_s, 1e-9),
                            ("jump_v", jump_v, 0.0), ("du_jump_nm", du_jump_nm, 0.0)):
            if not (np.isfinite(v) and v >= lo):
                raise InputError(f"{name} must be finite and >= {lo:g}, got {v!r}")
        self.params = params
        self.n = params.n
        self.elements = dict(elements or {})
        self.E = element_array(self.elements)
        self.B = base_array(params, self.elements)
        self.g = float(params.g)
        self.CT, self.LPT, self.DLT = curve_table(params)
        self._scratch_f = np.empty((5, self.n))
        # work arrays of advance() (a plant stepped at 1 kHz calls it every tick)
        self._adv = (np.zeros(2), np.zeros(1), np.zeros(1), np.zeros(1),
                     np.zeros(1, dtype=bool), np.empty((2, 5, self.n)), np.zeros(9), np.zeros(0))
        self.rtol = float(rtol)
        self.h_max_s = float(h_max_s)
        self.jump_v = float(jump_v)
        self.h_init_s = 1e-5
        self.restart_v = RESTART_V
        self.rejac_v = REJAC_V
        self.du_jump_nm = float(du_jump_nm)
        # typical magnitudes of the rows: theta, p (see below), phi (L * 1 kV / (R + r_L)),
        # creep deflection, retained charge
        # p's scale: an error dp of the momentum relaxes within M/b and moves theta by only
        # dp / b, so p is held to b times theta's tolerance (M * 1 rad/s would be ~600x
        # stricter and make the integrator resolve the b/M initial layer after every
        # small change of a 1 kHz input)
        self.scale = np.array([0.1, 0.1 * float(np.min(params.b)),
                               float(np.min(params.L)) * 1e3 / float(np.max(params.R + params.r_L)),
                               0.1, 1e-7])
        self.atol = self.rtol * self.scale
        self._h_next = 0.0

    @staticmethod
    def attempt_budget(n_out: int, n_knots: int) -> tuple[int, int]:
        """(step attempts, Newton failures) a run may take before it stops with
        ConvergenceError: ~30x the attempts a 1 kHz record needs (1.3-2.2 per knot),
        and one failure per output and knot, each plus a floor (a normal run of
        60 s fails Newton 0-2 times)."""
        return int(50 * (n_out + n_knots) + 200_000), int(n_out + n_knots + 2_000)

    # ------------------------------------------------------------------ states
    def rest(self) -> np.ndarray:
        """(5, n) state at rest: straight, still, uncharged (l_p = f(0) = L_p)."""
        return np.zeros((5, self.n))

    def l_p(self, theta) -> np.ndarray:
        """l_p = f(theta) on the invariant curve, per subsystem, m."""
        th = np.asarray(theta, dtype=float)
        flat = np.ascontiguousarray(th.reshape(-1, self.n))
        out = np.empty(flat.shape)
        kernel.curve_batch(flat, self.CT, self.LPT, self.DLT, out)
        return out.reshape(th.shape)

    def from_full(self, model, x) -> np.ndarray:
        """The fast-path state of a full HaselModel state (base blocks; l_p and Q dropped)."""
        s = model.split(np.asarray(x, dtype=float))
        out = self.rest()
        out[0], out[1], out[2] = s["theta"], s["p"], s["phi"]
        return out

    def to_full(self, model, x, voltage_v: float) -> np.ndarray:
        """The full HaselModel state [theta, l_p, p, phi, Q] of a fast-path state (base model)."""
        return self.full_state_and_current(model, x, voltage_v)[0]

    def full_state_and_current(self, model, x, voltage_v: float) -> tuple:
        """(:meth:`to_full`, :meth:`current_a`) from one evaluation of the kernel's
        derivative (a plant stepped at 1 kHz reads both every tick)."""
        x = self.check_state(x)
        aux = self._aux(x, voltage_v)
        full = model.layout.join({"theta": x[0], "l_p": aux[3], "p": x[1], "phi": x[2],
                                  "Q": aux[4] * aux[1]})
        return full, self._current(aux)

    def check_state(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (5, self.n):
            raise InputError(f"a fast-path state has shape (5, n={self.n}), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise InputError("state contains NaN or inf")
        return np.ascontiguousarray(x)

    def derivative(self, x, voltage_v: float, d_u: float = 0.0):
        """(dx/dt (5, n), aux (5, n) = node voltage, capacitor voltage, ga, l_p, C)."""
        out = np.empty((5, self.n))
        return out, self._aux(self.check_state(x), voltage_v, d_u, out)

    def _aux(self, x, voltage_v: float, d_u: float = 0.0, out=None) -> np.ndarray:
        """The aux rows of :meth:`derivative` for a state already checked (the
        derivative into ``out``, default a scratch array)."""
        aux = np.empty((kernel.AUX_ROWS, self.n))
        kernel.rhs(x, float(voltage_v), float(d_u), self.B, self.E, self.g, self.CT, self.LPT,
                   self.DLT, self._scratch_f if out is None else out, aux)
        return aux

    def observe(self, states, voltage_v) -> np.ndarray:
        """(N, 4, n): node voltage, capacitor voltage, ga and l_p of states (N, 5, n)
        under the voltages (N,)."""
        X = np.ascontiguousarray(states, dtype=float)
        u = np.ascontiguousarray(np.broadcast_to(np.asarray(voltage_v, float), (X.shape[0],)))
        out = np.empty((X.shape[0], 4, self.n))
        kernel.observe_batch(X, u, self.B, self.E, self.g, self.CT, self.LPT, self.DLT, out)
        return out

    def tip_m(self, x) -> float:
        return float(kernel.tip(np.ascontiguousarray(np.asarray(x)[0], dtype=float), self.B[15]))

    def current_a(self, x, voltage_v: float) -> float:
        """The PH output y = sum_i ga_i V_node,i / R_i (power-conjugate to U), A."""
        return self._current(self.derivative(x, voltage_v)[1])

    def _current(self, aux) -> float:
        """y = sum_i ga_i V_node,i / R_i from the derivative's aux rows."""
        return float(np.sum(aux[2] * aux[0] / self.B[7]))

    def charge_c(self, x, voltage_v: float) -> np.ndarray:
        """Q_i = C_i(theta, l_p) V_C,i, the charge the full model carries, C."""
        aux = self._aux(self.check_state(x), voltage_v)
        return aux[4] * aux[1]

    # -------------------------------------------------------------- simulation
    def simulate(self, t_s, voltage, x0=None, d_u=None, d_a=None, steps=None) -> FastRun:
        """Run from ``x0`` (default rest) at ``t_s[0]``; sample at every ``t_s``.

        ``voltage``, ``d_u`` and ``d_a``: a number, ``(t_s, values)`` zero-order-hold
        samples, or a hasel_model.inputs Signal. ``steps``: the ``step_times_s`` of an
        earlier run to replay without error control (a result smooth in the
        parameters, for finite-difference Jacobians); default adaptive.
        """
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("t_s must be a strictly increasing finite 1-D array of >= 2 times")
        x = self.rest() if x0 is None else self.check_state(x0)
        tu, u, du, brk = _knots(float(t[0]), float(t[-1]), voltage, d_u, d_a, self.jump_v)
        X = np.empty((t.size, 5, self.n))
        stats = np.zeros(9)
        steps_in = np.zeros(0) if steps is None else np.ascontiguousarray(steps, dtype=float)
        steps_out = np.empty(max(4 * t.size, steps_in.size + 1000, 10000))
        ok = kernel.integrate(t, tu, u, du, brk, x, self.B, self.E, self.g, self.CT, self.LPT,
                              self.DLT, self.rtol, self.atol, self.scale, self.h_init_s,
                              self.h_max_s, self.restart_v, self.rejac_v,
                              *self.attempt_budget(t.size, tu.size), steps_in, steps_out,
                              X, stats)
        if not ok:
            k_ok = max(0, int(np.searchsorted(t, stats[6])) - 1)     # last sample written
            raise ConvergenceError(f"fast integrator: {_stopped_early(stats)} at t = "
                                   f"{stats[6]:.6g} s (state at t = {t[k_ok]:.6g} s: "
                                   f"{X[k_ok].tolist()})")
        theta = X[:, 0, :]
        tips = np.sum(self.B[15] * np.sin(np.cumsum(theta, axis=1)), axis=1)
        n_out = int(stats[7])
        return FastRun(t_s=t, states=X, tip_m=tips, simulator=self, knots=(tu, u, du),
                       step_times_s=steps_out[:n_out].copy() if n_out >= 0 else None,
                       stats={"steps": int(stats[1]), "rejected": int(stats[2]),
                              "newton_failures": int(stats[3]), "jacobians": int(stats[4]),
                              "rhs": int(stats[5])})

    def quasistatic(self, dt_s: float, u_native, k: int = 1, fine_intervals: int = 5,
                    x0=None) -> FastRun:
        """The model with the inertia eliminated too (velocity at once from the torque), by
        fixed-step RK4 on a grid of step ``dt_s`` (= k native samples); for fits on
        coarse grids, ~10-100x cheaper than :meth:`simulate`, smooth in the parameters,
        but the tip lags the full model's by ~(M/b) x its velocity during fast rises
        (~0.1 mm after a large step, ~nothing at rest).

        Parameters
        ----------
        dt_s : float
            Grid (and coarse step) spacing, s; the native sample spacing is dt_s / k.
        u_native : (k (N-1),) array
            Voltage samples, V, each held for dt_s / k.
        k : int
            Native samples per grid interval.
        fine_intervals : int
            Intervals after an input change that are stepped at the native rate.
        """
        u = np.ascontiguousarray(u_native, dtype=float)
        k = int(k)
        if k < 1 or u.ndim != 1 or u.size < k or u.size % k or not np.all(np.isfinite(u)):
            raise InputError(f"u_native must be a finite 1-D array of a multiple of k={k} "
                             f"samples, got shape {u.shape}")
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise InputError(f"dt_s must be positive, got {dt_s!r}")
        x = self.rest() if x0 is None else self.check_state(x0)
        N = u.size // k + 1
        X = np.empty((N, 5, self.n))
        kernel.quasistatic_run(u, k, float(dt_s), int(fine_intervals), self.B, self.E, self.g,
                               self.CT, self.LPT, self.DLT, x, X)
        tips = np.sum(self.B[15] * np.sin(np.cumsum(X[:, 0, :], axis=1)), axis=1)
        return FastRun(t_s=np.arange(N) * float(dt_s), states=X, tip_m=tips, simulator=self,
                       stats={"steps": N - 1})

    def advance(self, x, voltage_v: float, duration_s: float, d_u: float = 0.0) -> np.ndarray:
        """The state after holding ``voltage_v`` and ``d_u`` for ``duration_s`` (stateful
        step-size memory, for a plant stepped by a caller; a jump of the voltage by more
        than ``REJAC_V`` or of d_u by more than ``du_jump_nm`` since the previous call
        restarts from the first step size; only the first trial step depends on it, not
        the error control)."""
        x = self.check_state(x)
        last = getattr(self, "_last_u", None)
        if (last is None or abs(float(voltage_v) - last[0]) > self.rejac_v
                or abs(float(d_u) - last[1]) > self.du_jump_nm):
            self._h_next = 0.0
        self._last_u = (float(voltage_v), float(d_u))
        t, tu, u, du, brk, X, stats, none = self._adv
        t[1], u[0], du[0] = float(duration_s), float(voltage_v), float(d_u)
        stats[:] = 0.0
        stats[0] = self._h_next
        ok = kernel.integrate(t, tu, u, du, brk, x, self.B, self.E, self.g, self.CT, self.LPT,
                              self.DLT, self.rtol, self.atol, self.scale, self.h_init_s,
                              self.h_max_s, self.restart_v, self.rejac_v,
                              *self.attempt_budget(2, 1), none, none, X, stats)
        if not ok:
            raise ConvergenceError(f"fast integrator: {_stopped_early(stats)} in a "
                                   f"{duration_s:g} s advance")
        self._h_next = float(stats[0])
        return X[1].copy()


def warm_up(n: int = 2) -> float:
    """Compile (or load from numba's cache) every kernel function once; returns the
    seconds it took. Setup calls it so that no test or node pays the compilation
    (10-30 s on a busy 2-core machine) in the middle of its work."""
    import time as _time

    from ..parameters import HaselParameters
    t0 = _time.perf_counter()
    fs = FastSimulator(HaselParameters.default(n), {"creep.K_c": 0.01, "creep.tau_c": 1.0})
    t = np.linspace(0.0, 0.01, 3)
    run = fs.simulate(t, (np.array([0.0, 0.005]), np.array([1000.0, 2000.0])))
    fs.simulate(t, 1000.0, steps=run.step_times_s)
    x = fs.advance(fs.rest(), 1000.0, 1e-3)
    fs.observe(run.states, np.full(t.size, 1000.0))
    fs.current_a(x, 1000.0)
    fs.tip_m(x)
    fs.l_p(run.states[:, 0, :])
    fs.quasistatic(0.01, np.full(4, 1000.0), k=2)
    return _time.perf_counter() - t0
