"""The IDA-PBC law beta(x) of eq. (IDAPBC_control) with the integral action of
eq. (IAcontrol), sampled, saturated and with anti-windup.

Pure numpy; imports no rclpy. With alpha_1 = alpha_3 = I and alpha_2 = alpha_4 = 0
the desired charge rate of the paper's closed loop is

    q_d(x) = -K~_b (theta - theta*) - M^-1 p - r55 K~_Q (Q - Q*)        (n-vector, C/s)
             - r55 K_int (Q - x_c)                                      (integral action)

and the voltage is the least-squares solution of  R_bar ga U = q_d + L^-1 phi + R_bar C^-1 Q,
i.e. the pseudo-inverse over the n-vector a = R_bar ga:

    U = a^T (q_d + L^-1 phi + R_bar C^-1 Q) / (a^T a).

The integral state follows x_c_dot = -(K~_b (theta - theta*) + M^-1 p), advanced
by forward Euler over the sample period handed to :meth:`IdaPbcController.compute`
(the voltage is then held, zero-order, for that period).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hasel_model import EquilibriumSolver, HaselModel, UnreachableSetpointError

from .errors import GainError, InvalidSetpointError, InvalidStateError, NoSetpointError, SamplePeriodError
from .gains import Gains


@dataclass(frozen=True)
class Target:
    """The equilibrium the controller regulates to (from ``EquilibriumSolver.for_tip``).

    Attributes
    ----------
    tip_m : float        desired tip position h*, m
    voltage_v : float    steady-state voltage U*, V
    state : ndarray      x* = [theta*, l_p*, 0, phi*, Q*]
    """

    tip_m: float
    voltage_v: float
    state: np.ndarray


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of the controller.

    Attributes
    ----------
    voltage_v : float
        Command after saturation, V (hold it until the next evaluation).
    voltage_unsaturated_v : float
        The law's voltage before saturation, V (may be +-inf if a^T a = 0).
    saturated : bool
        The command was clipped to the voltage limits.
    integral_state : ndarray
        x_c after this evaluation's update, C (a copy; empty when IA is off).
    integral_frozen : bool
        The anti-windup skipped this update of x_c.
    error_m : float
        setpoint - tip of the given state, m.
    tip_m, setpoint_m : float
        Tip of the given state and the setpoint, m.
    behind_straight : bool
        Every joint of the given state is bent backwards (theta_i < 0), where
        nothing zips and the voltage has no grip; the integral was held.
    """

    voltage_v: float
    voltage_unsaturated_v: float
    saturated: bool
    integral_state: np.ndarray
    integral_frozen: bool
    error_m: float
    tip_m: float
    setpoint_m: float
    behind_straight: bool = False


def _finite_positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise GainError(f"{name} must be a positive number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise GainError(f"{name} must be a positive finite number, got {value!r}")
    return v


class IdaPbcController:
    """IDA-PBC (+ integral action) tip-position controller of the curling HASEL.

    Parameters
    ----------
    model : HaselModel
        The controller's model (base model, no extensions). Its parameters may
        differ from the plant's.
    gains : Gains
    voltage_limit_v : float
        Upper amplifier limit, V (default 10 kV). Setpoints are accepted only if
        their steady state needs at most this voltage.
    min_voltage_v : float, optional
        Lower amplifier limit, V (default ``-voltage_limit_v``).
    equilibria : EquilibriumSolver, optional
        A solver for ``model`` to share (building one costs ~0.1-1 s); by
        default one is built at the first setpoint.

    Notes
    -----
    * Non-finite or mis-shaped states raise :class:`InvalidStateError` and leave
      the controller unchanged: the node must then command 0 V.
    * Anti-windup is conditional integration: while the command is clipped,
      an update of x_c that would drive the unsaturated voltage further past
      the active limit is skipped.
    * Trap awareness: with every theta_i < 0 (bent backwards) no electrode zips
      (l_e = 0, dC/dtheta = 0), so the voltage exerts no torque
      and the chain returns only elastically, to theta = 0 from below. The
      integral is held there (``behind_straight``): integrating an error that
      no command can reduce would only wind up. Keeping the chain out of that
      region is the job of the whole loop (saturate at once, an estimator that
      re-acquires on a fast transient): see docs/control.md "Never losing the
      actuator".
    * Setpoint changes are bumpless with integral action: x_c is shifted along
      dU/dx_c so that the unsaturated voltage at the last state is unchanged.
    * The paper's J_13, J_23, r_33, J_43 divide by M^-1 p (zero at rest); they are
      only needed to state the closed loop, never to compute beta, so this class
      does not evaluate them (see docs/control.md).
    """

    def __init__(self, model: HaselModel, gains: Gains, voltage_limit_v: float = 10e3,
                 min_voltage_v: float | None = None, equilibria: EquilibriumSolver | None = None):
        if not isinstance(model, HaselModel):
            raise TypeError(f"model must be a HaselModel, got {type(model).__name__}")
        if model.extensions:
            raise ValueError("IdaPbcController needs the base model (no extensions); got "
                             f"{[e.name for e in model.extensions]}")
        if not isinstance(gains, Gains):
            raise TypeError(f"gains must be hasel_control.Gains, got {type(gains).__name__}")
        self.model = model
        self.n = model.n
        self.voltage_limit_v = _finite_positive("voltage_limit_v", voltage_limit_v)
        if min_voltage_v is None:
            self.min_voltage_v = -self.voltage_limit_v
        else:
            lo = float(min_voltage_v)
            if not math.isfinite(lo) or lo >= self.voltage_limit_v:
                raise GainError(f"min_voltage_v must be finite and below voltage_limit_v = "
                                f"{self.voltage_limit_v:g} V, got {min_voltage_v!r}")
            self.min_voltage_v = lo
        p = model.params
        self._size = model.size
        sl = model.layout.slices
        self._sl = (sl["theta"], sl["l_p"], sl["p"], sl["phi"], sl["Q"])
        self._geo = model.geometry
        self._Rbar = 1.0 / np.asarray(p.R, float)
        self._Minv = 1.0 / np.asarray(model.M, float)
        self._Linv = 1.0 / np.asarray(p.L, float)
        if equilibria is not None and (not isinstance(equilibria, EquilibriumSolver)
                                       or equilibria.model is not model):
            raise TypeError("equilibria must be an EquilibriumSolver built for the same model")
        self._solver = equilibria
        self._cache: dict[float, Target] = {}
        self.set_gains(gains)
        self._target: Target | None = None
        self.reset()

    # ------------------------------------------------------------ config
    def set_gains(self, gains: Gains) -> None:
        """Replace the gains (the integral state is kept)."""
        if not isinstance(gains, Gains):
            raise TypeError(f"gains must be hasel_control.Gains, got {type(gains).__name__}")
        g = gains.resolve(self.n)
        self.gains = gains
        self._Kb = g["K_b_tilde"]
        self._K = g["K_tilde"]
        self._Kphi = g["K_phi_tilde"]
        self._KQ = g["K_Q_tilde"]
        self._r55KQ = g["r55"] * g["K_Q_tilde"]
        self._r55Kint = g["r55"] * g["K_int"]
        self._ia = gains.integral_action

    @property
    def target(self) -> Target | None:
        """The accepted setpoint's equilibrium, or None before the first setpoint."""
        return self._target

    @property
    def integral_state(self) -> np.ndarray:
        """x_c, C (a copy; NaN before the first evaluation)."""
        return self._xc.copy()

    def reset(self, integral_state=None) -> None:
        """Forget the integral state and the last evaluation (the setpoint is kept).

        x_c is re-initialised to the charge of the next state evaluated (so the
        integral term starts at zero), or to ``integral_state`` if given.
        """
        if integral_state is None:
            self._xc = np.full(self.n, np.nan)
        else:
            xc = np.asarray(integral_state, float)
            if xc.shape != (self.n,) or not np.all(np.isfinite(xc)):
                raise InvalidStateError(f"integral_state must be {self.n} finite charges (C), "
                                        f"got {integral_state!r}")
            self._xc = xc.copy()
        self._last_x = None

    # ------------------------------------------------------------ setpoint
    def reachable_range_m(self) -> tuple:
        """(min, max) steady tip position reachable within the voltage limit, m."""
        return self._equilibria().reachable_range(self.voltage_limit_v)

    def _equilibria(self) -> EquilibriumSolver:
        if self._solver is None:
            self._solver = EquilibriumSolver(self.model)
        return self._solver

    def equilibrium_for(self, tip_m: float) -> Target:
        """The target (U*, x*) for a tip position, without changing the controller."""
        try:
            h = float(tip_m)
        except (TypeError, ValueError) as exc:
            raise InvalidSetpointError(f"setpoint must be a tip position in metres, got {tip_m!r}") from exc
        if not math.isfinite(h):
            raise InvalidSetpointError(f"setpoint must be a finite tip position in metres, got {h}")
        if h in self._cache:
            return self._cache[h]
        try:
            eq = self._equilibria().for_tip(h, voltage_limit_v=self.voltage_limit_v)
        except UnreachableSetpointError:
            raise
        target = Target(tip_m=h, voltage_v=float(eq.voltage_v), state=np.array(eq.state, float))
        target.state.setflags(write=False)
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[h] = target
        return target

    def set_equilibrium(self, equilibrium) -> Target:
        """Regulate to an equilibrium computed elsewhere (e.g. ``EquilibriumSolver.at_voltage``).

        The equilibrium's voltage must lie within the voltage limits; the
        change is bumpless like :meth:`set_setpoint`.
        """
        state = np.array(equilibrium.state, float)
        u = float(equilibrium.voltage_v)
        if state.shape != (self._size,) or not np.all(np.isfinite(state)):
            raise InvalidSetpointError(f"equilibrium state must be {self._size} finite numbers")
        if not (self.min_voltage_v <= u <= self.voltage_limit_v):
            raise InvalidSetpointError(f"equilibrium voltage {u:g} V is outside the limits "
                                       f"[{self.min_voltage_v:g}, {self.voltage_limit_v:g}] V")
        target = Target(tip_m=float(self.model.tip_m(state)), voltage_v=u, state=state)
        target.state.setflags(write=False)
        return self._switch(target)

    def set_setpoint(self, tip_m: float) -> Target:
        """Accept a new tip setpoint h* (m) and return its equilibrium (U*, x*).

        Raises
        ------
        InvalidSetpointError
            tip_m is not a finite number.
        UnreachableSetpointError
            tip_m is outside the steady range reachable within the voltage
            limit; the message and ``.reachable_m`` give that range. The
            previous setpoint stays active.
        """
        return self._switch(self.equilibrium_for(tip_m))

    def _switch(self, new: Target) -> Target:
        old = self._target
        if (old is not None and self._ia and self._last_x is not None
                and np.all(np.isfinite(self._xc))):
            # bumpless transfer: keep the unsaturated voltage at the last state
            u_old, _, w = self._law(self._last_x, self._xc, old)
            u_new, _, _ = self._law(self._last_x, self._xc, new)
            ww = float(w @ w)
            if ww > 0.0 and math.isfinite(u_old) and math.isfinite(u_new):
                self._xc = self._xc + w * ((u_old - u_new) / ww)
        self._target = new
        return new

    # ------------------------------------------------------------ the law
    def _law(self, x, xc, target):
        """Unsaturated U, the integral-state rate and dU/dx_c at state x."""
        s_th, s_lp, s_p, s_phi, s_Q = self._sl
        th = x[s_th]
        Q = x[s_Q]
        xs = target.state
        C = self._geo.capacitance(th, x[s_lp])
        a = self._Rbar * self._geo.input_gain(th)[0]
        e_th = self._Kb * (th - xs[s_th])
        mp = self._Minv * x[s_p]
        v = (-e_th - mp - self._r55KQ * (Q - xs[s_Q]) + self._Linv * x[s_phi]
             + self._Rbar * Q / C)
        if self._ia:
            v = v - self._r55Kint * (Q - xc)
        den = float(a @ a)
        num = float(a @ v)
        if den > 0.0:
            u = num / den
            w = a * (self._r55Kint / den) if self._ia else None
        else:
            u = math.copysign(math.inf, num) if num != 0.0 else 0.0
            w = np.zeros(self.n) if self._ia else None
        return u, -(e_th + mp), w

    def _check_state(self, x):
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidStateError(f"state must be a numeric array of length {self._size}") from exc
        if arr.shape != (self._size,):
            raise InvalidStateError(f"state must have shape ({self._size},) = [theta, l_p, p, phi, Q] "
                                    f"x n={self.n}; got shape {arr.shape}")
        if not np.isfinite(arr).all():
            bad = [name for name, s in zip(("theta", "l_p", "p", "phi", "Q"), self._sl, strict=False)
                   if not np.isfinite(arr[s]).all()]
            raise InvalidStateError(f"state has non-finite entries in block(s) {bad}; "
                                    "command 0 V until a finite state arrives", blocks=bad)
        return arr

    def unsaturated_voltage(self, x, integral_state=None) -> float:
        """beta(x) (+ u_int) before saturation, V, without changing the controller."""
        arr = self._check_state(x)
        if self._target is None:
            raise NoSetpointError("no setpoint yet: call set_setpoint(tip_m) first")
        xc = self._xc if integral_state is None else np.asarray(integral_state, float)
        if self._ia and not np.all(np.isfinite(xc)):
            xc = arr[self._sl[4]]
        return self._law(arr, xc, self._target)[0]

    def compute(self, x, dt_s: float) -> ControlOutput:
        """Evaluate the law at state x, saturate, and advance x_c by dt_s.

        Parameters
        ----------
        x : array_like, shape (5n,)
            State [theta, l_p, p, phi, Q] (the estimate).
        dt_s : float
            Sample period, s: the command is held (zero-order) for dt_s and x_c
            is integrated over it.

        Raises
        ------
        InvalidStateError
            Non-finite or mis-shaped state (command 0 V).
        SamplePeriodError
            dt_s not a positive finite number.
        NoSetpointError
            No setpoint accepted yet.
        """
        arr = self._check_state(x)
        if not (isinstance(dt_s, (float, int)) and math.isfinite(dt_s) and dt_s > 0):
            raise SamplePeriodError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        target = self._target
        if target is None:
            raise NoSetpointError("no setpoint yet: call set_setpoint(tip_m) first")
        ia = self._ia
        if ia and not np.isfinite(self._xc[0]):
            self._xc = arr[self._sl[4]].copy()
        u, rate, w = self._law(arr, self._xc, target)
        hi, lo = self.voltage_limit_v, self.min_voltage_v
        if u > hi:
            cmd, sat = hi, 1
        elif u < lo:
            cmd, sat = lo, -1
        else:
            cmd, sat = u, 0
        frozen = False
        behind = bool(np.all(arr[self._sl[0]] < 0.0))
        if ia:
            step = dt_s * rate
            if (sat and sat * float(w @ step) > 0.0) or behind:
                frozen = True
            else:
                self._xc = self._xc + step
            xc_out = self._xc.copy()
        else:
            xc_out = np.empty(0)
        self._last_x = arr
        tip = self._geo.tip(arr[self._sl[0]])
        return ControlOutput(voltage_v=float(cmd), voltage_unsaturated_v=float(u),
                             saturated=bool(sat), integral_state=xc_out, integral_frozen=frozen,
                             error_m=target.tip_m - tip, tip_m=tip, setpoint_m=target.tip_m,
                             behind_straight=behind)

    # ------------------------------------------------------------ monitoring
    def desired_hamiltonian(self, x) -> float:
        """H_d(x) with the 1/2 factors implied by the paper's printed grad H_d, J-like.

        H_d = 1/2 [e_th^T K~_b e_th + e_lp^T K~ e_lp + p^T M^-1 p + e_phi^T K~_phi e_phi
        + e_Q^T K~_Q e_Q] (+ 1/2 K_int (Q - x_c)^2 with integral action).
        """
        arr = self._check_state(x)
        if self._target is None:
            raise NoSetpointError("no setpoint yet: call set_setpoint(tip_m) first")
        xs = self._target.state
        s_th, s_lp, s_p, s_phi, s_Q = self._sl
        e = arr - xs
        h = (self._Kb @ e[s_th] ** 2 + self._K @ e[s_lp] ** 2 + self._Minv @ arr[s_p] ** 2
             + self._Kphi @ e[s_phi] ** 2 + self._KQ @ e[s_Q] ** 2)
        if self._ia and np.all(np.isfinite(self._xc)):
            g = self.gains.resolve(self.n)["K_int"]
            h += g @ (arr[s_Q] - self._xc) ** 2
        return 0.5 * float(h)
