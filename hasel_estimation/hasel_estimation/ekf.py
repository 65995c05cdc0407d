"""Extended Kalman filter for the curling HASEL on the port-Hamiltonian model.

Filter state z = [x, d_u]: the model state x = [theta, l_p, p, phi, Q] (5n) and,
when ``estimate_disturbance`` is on, the common torque disturbance d_u on every
link (the paper's unactuated disturbance) as a random walk.

With ``prediction: fast`` (the default) the filter runs on the fast path's model
(:mod:`hasel_model.fast`): l_p = f(theta) on the invariant curve and the charge is
quasi-static, Q = C(theta, f(theta)) V_C(theta, phi, U), so the filter state is
reduced to [theta, p, phi, d_u] (3n + 1). The mean is advanced by the compiled
TR-BDF2 integrator (``FastSimulator.advance``), the covariance by the ZOH
discretisation of the reduced model (:class:`.linearization.ReducedStepLinearization`).
The full state x and its covariance are lifted from the reduced ones after every
sample (``Estimate`` and :attr:`HaselEKF.x`, :attr:`HaselEKF.P` keep the full
layout; writing to them has no effect in this mode). The step's arithmetic runs in
the compiled kernels of :mod:`.compiled` when numba is installed (``compiled=``; the
numpy code here is their reference), and one discretisation serves up to
``linearization_reuse_steps`` steps while the operating point moves little
(docs/estimation.md, "Cost per sample: the compiled step").

Per sample (:meth:`HaselEKF.step`):

1. **Predict** over the time since the previous sample, in whole steps of
   ``dt_s``, under the measured voltage U (the amplifier monitor is the input
   of the prediction; its noise is input noise). The mean is propagated by
   the model's own integrator (``FittedDiscreteGradient``, as the sim) or by
   one exponential Rosenbrock-Euler step; the covariance by the exact ZOH
   discretisation of the linearised model (:mod:`.linearization`).
2. **Update** on the tip position h(theta) when the laser sample is valid
   (and on the model's current y when ``use_current``). Each innovation is
   gated: a normalised innovation squared (NIS) beyond the chi-square
   ``gate_probability`` quantile is rejected as an outlier.
3. **Monitor**: the NIS sum over the last ``nis_window`` accepted samples is
   tested against its chi-square quantile, ``max_consecutive_rejections``
   rejections in a row count as divergence, and so do
   ``reacquire_after_rejections`` rejections in a row whose innovations all
   have the same sign: glitches of a laser scatter, a real fast transient the
   model did not predict (a load step) pushes every innovation the same way,
   and rejecting it would lock the filter out while the actuator moves. On
   divergence the filter re-acquires from the measured tip (the status carries
   ``diverged+reacquired``), so it never rejects the truth for long.

Missing laser samples (``tip_valid`` false, NaN) are predict-only.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from hasel_model import ConvergenceError, FittedDiscreteGradient, HaselModel
from hasel_model.errors import InputError as ModelInputError

from . import compiled as _ck
from .config import EstimatorConfig
from .initial import CurveTable, slow_manifold_charge, uniform_theta_for_tip
from .linearization import ReducedStepLinearization, StepLinearization

#: reuse of the fast prediction's discretisation (see ``linearization_reuse_steps`` and
#: docs/estimation.md, "Cost"): the step's midpoint may be this far from the point the
#: held discretisation was computed at, per link: theta in rad, V_C in V
REUSE_THETA_RAD = 2e-4
REUSE_CAPACITOR_V = 25.0


class EstimatorInputError(ValueError):
    """A measurement handed to the estimator is malformed (and was not used)."""


@dataclass
class Estimate:
    """The filter's output after one sample.

    Attributes
    ----------
    time_s : float
        Time the estimate refers to (the sample's), s.
    x : ndarray (5n,)
        State estimate [theta, l_p, p, phi, Q], SI.
    covariance : ndarray (5n, 5n)
        Its covariance, SI.
    std_dev : ndarray (5n,)
        Square roots of the covariance diagonal.
    tip_m, tip_std_m : float
        h(theta) of the estimate and its standard deviation, m.
    voltage_v : float
        Voltage used for the prediction that ended at this sample, V.
    disturbance_nm, disturbance_std_nm : float
        Estimated common torque disturbance d_u and its std (0, 0 when not estimated).
    nis : float
        Normalised innovation squared of the tip sample (NaN when there was none).
    status : str
        "ok", "dropout", "outlier_rejected", "diverged", "reacquired", "gap",
        "integrator_fallback", "voltage_invalid" (several joined by "+"). "diverged"
        without "reacquired" means there was no tip sample to re-acquire from (the
        covariance was re-inflated instead).
    diverged : bool
        The divergence test failed at this sample.
    full_covariance : ndarray (nz, nz)
        The filter's whole covariance (state, then d_u when estimated).
    innovation_m : float
        Tip innovation y - h(x_k|k-1) of this sample, accepted or not, m (NaN: no tip).
    normalized_innovation : float
        The innovation over its predicted standard deviation sqrt(S), sign kept
        (N(0, 1) and white when the model is right: :mod:`.monitor`; NaN: no tip).
    """

    time_s: float
    x: np.ndarray
    covariance: np.ndarray
    std_dev: np.ndarray
    tip_m: float
    tip_std_m: float
    voltage_v: float
    disturbance_nm: float
    disturbance_std_nm: float
    nis: float
    status: str
    diverged: bool
    full_covariance: np.ndarray
    innovation_m: float = float("nan")
    normalized_innovation: float = float("nan")


class HaselEKF:
    """Extended Kalman filter on a base :class:`hasel_model.HaselModel`.

    Parameters
    ----------
    model : HaselModel
        The model the filter believes (base model, no extensions).
    config : EstimatorConfig, optional
        Noise levels, gates and scheme (defaults: :class:`EstimatorConfig`).
    x0 : array_like, optional
        Initial state estimate (default: the rest state).
    compiled : bool, optional
        With ``prediction = "fast"``: run the step's arithmetic in the compiled kernels
        of :mod:`.compiled` (default: when numba is installed) or in numpy/scipy (the
        reference; the same results to round-off, ~6-10x slower). Ignored otherwise.
    """

    def __init__(self, model: HaselModel, config: EstimatorConfig | None = None, x0=None,
                 compiled: bool | None = None):
        if not isinstance(model, HaselModel):
            raise TypeError(f"model must be a HaselModel, got {type(model).__name__}")
        self.model = model
        self.cfg = cfg = config if config is not None else EstimatorConfig()
        if not isinstance(cfg, EstimatorConfig):
            raise TypeError(f"config must be an EstimatorConfig, got {type(cfg).__name__}")
        self.n = n = model.n
        self.nx = model.size
        self.nz = self.nx + (1 if cfg.estimate_disturbance else 0)
        self.fast = cfg.prediction == "fast"
        if self.fast:
            self.lin: ReducedStepLinearization | StepLinearization = ReducedStepLinearization(model, cfg.dt_s)
            self.fs = self.lin.fs
            self.integ = None
            #: reduced filter state size: [theta, p, phi] (+ d_u)
            self.nr = 3 * n + (1 if cfg.estimate_disturbance else 0)
        else:
            self.lin = StepLinearization(model, cfg.dt_s)
            self.integ = FittedDiscreteGradient(model, cfg.dt_s)
        sl = model.layout.slices
        self.i_th = np.arange(sl["theta"].start, sl["theta"].stop)
        self.i_lp = np.arange(sl["l_p"].start, sl["l_p"].stop)
        self.i_p = np.arange(sl["p"].start, sl["p"].stop)
        self.i_ph = np.arange(sl["phi"].start, sl["phi"].stop)
        self.i_q = np.arange(sl["Q"].start, sl["Q"].stop)
        self.curve = CurveTable(model)
        self._gate = float(chi2.ppf(cfg.gate_probability, 1))
        self._nis_limit = float(chi2.ppf(cfg.nis_probability, cfg.nis_window))
        self._nis: deque[float] = deque(maxlen=cfg.nis_window)
        self._nis_sum = 0.0
        self._rejections = 0
        self._same_sign = 0
        self._last_sign = 0.0
        self._T = np.eye(self.nz)
        self._T[self.i_lp, self.i_lp] = 0.0
        if self.fast:
            # full-layout indices of the reduced state's entries
            self._sel = np.concatenate([self.i_th, self.i_p, self.i_ph]
                                       + ([[self.nx]] if cfg.estimate_disturbance else []))
            self._Qd_const = np.zeros((self.nr, self.nr))
            k = np.arange(2 * n, 3 * n)
            self._Qd_const[k, k] = cfg.flux_noise_wb_per_rt_s ** 2 * cfg.dt_s
            if cfg.estimate_disturbance:
                self._Qd_const[-1, -1] = cfg.disturbance_rate_nm_per_rt_s ** 2 * cfg.dt_s
            self._Qd_rate = self._Qd_const / cfg.dt_s     # per second of prediction
            self._F = np.eye(self.nr)
        self.compiled = self.fast and (_ck.HAVE_NUMBA if compiled is None else bool(compiled))
        self._counts = np.zeros(3, dtype=np.int64)   # steps, discretisations, age
        if self.fast:
            n = self.n
            self._reuse_limits = np.array([float(cfg.linearization_reuse_steps),
                                           REUSE_THETA_RAD, REUSE_CAPACITOR_V])
            # the held discretisation: [valid, h, theta (n), V_C (n)] and Phi, gam_u, gam_p
            self._lin_at = np.zeros(2 + 2 * n)
            self._Phi = np.zeros((3 * n, 3 * n))
            self._gam_u = np.zeros(3 * n)
            self._gam_p = np.zeros((3 * n, n))
            # FastSimulator.advance's step-size memory for the compiled path
            self._adv_mem = np.zeros(4)
            self._budget = self.fs.attempt_budget(2, 1)
        self.reset(x0)

    def _set_step(self, h: float) -> None:
        """Predict in steps of ``h`` from now on (fast prediction only)."""
        self.lin.set_step(h)
        self._Qd_const = self._Qd_rate * h

    # ------------------------------------------------------------ set-up
    def initial_covariance(self, x) -> np.ndarray:
        """Initial covariance at x: theta_i (and phi_i) correlated across links by
        ``initial_link_correlation`` (identical-link prior), l_p on the invariant curve.

        l_p is tied to theta (l_p_dot = d theta_dot), so its uncertainty is
        d times that of theta and fully correlated with it; p starts near 0;
        Q follows the slow states (its block is made consistent by the first
        prediction, where exp(hA) maps the R*C mode to ~0).
        """
        cfg = self.cfg
        P = np.zeros((self.nz, self.nz))
        geo = self.model.geometry.evaluate(x[self.i_th], x[self.i_lp])
        rho = cfg.initial_link_correlation
        corr = rho * np.ones((self.n, self.n)) + (1.0 - rho) * np.eye(self.n)
        Ptt = cfg.initial_theta_std_rad ** 2 * corr
        it, il = self.i_th, self.i_lp
        P[np.ix_(it, it)] = Ptt
        P[np.ix_(il, il)] = geo.d[:, None] * Ptt * geo.d[None, :]
        P[np.ix_(it, il)] = Ptt * geo.d[None, :]
        P[np.ix_(il, it)] = geo.d[:, None] * Ptt
        P[self.i_p, self.i_p] = (self.model.M * 1e-2) ** 2        # 0.01 rad/s
        P[np.ix_(self.i_ph, self.i_ph)] = cfg.initial_phi_std_wb ** 2 * corr
        P[self.i_q, self.i_q] = (geo.C * 100.0) ** 2               # 100 V on the capacitor
        if cfg.estimate_disturbance:
            P[-1, -1] = cfg.initial_disturbance_std_nm ** 2
        return P

    def reset(self, x0=None, covariance=None) -> None:
        """Restart from x0 (default rest) with the initial covariance (or the one given)."""
        x = self.model.rest_state() if x0 is None else self.model.layout.check(x0, "x0")
        self.x = x.copy()
        self.d_u = 0.0
        self.P = self.initial_covariance(x) if covariance is None else np.array(covariance, float)
        if x0 is not None and covariance is None:
            self.x[self.i_lp] = self.curve(self.x[self.i_th])
        if self.P.shape != (self.nz, self.nz):
            raise EstimatorInputError(f"covariance must be {self.nz} x {self.nz}, got {self.P.shape}")
        self.time_s: float | None = None
        self.voltage_v = 0.0
        if self.fast:
            # the reduced state and covariance (l_p and Q are functions of them)
            self.z = self.fs.from_full(self.model, self.x)
            self.Pr = self.P[np.ix_(self._sel, self._sel)].copy()
            self._var_u = self.cfg.voltage_std_v ** 2
            self._lin_at[0] = 0.0
            self._lift()
        self._x_prev = None
        self._nis.clear()
        self._nis_sum = 0.0
        self._rejections = 0
        self._same_sign = 0
        self.last: Estimate | None = None
        self._last_sample: tuple | None = None

    def continued(self, config: EstimatorConfig) -> HaselEKF:
        """A filter with ``config`` (another ``dt_s``, noise or gate) that goes on from
        this one's state, covariance, disturbance estimate and time: no restart.

        The rate follower of the estimator node changes ``dt_s`` this way; a restart
        from the next tip (what a change of the model or of ``prediction`` needs)
        would throw away the velocity, flux and disturbance estimates each time.
        Raises EstimatorInputError when ``config`` changes the state layout
        (``estimate_disturbance``) or the prediction kind.
        """
        if (config.estimate_disturbance != self.cfg.estimate_disturbance
                or config.prediction != self.cfg.prediction):
            raise EstimatorInputError("a filter can go on under new settings only with the same "
                                      "prediction and estimate_disturbance; restart it instead")
        nxt = HaselEKF(self.model, config)
        if self.time_s is None:
            return nxt
        nxt.reset(self.x.copy(), covariance=self.P.copy())
        nxt.d_u = self.d_u
        nxt.time_s, nxt.voltage_v, nxt.last = self.time_s, self.voltage_v, self.last
        nxt._last_sample = self._last_sample
        if nxt.fast:
            nxt._lift()
        return nxt

    def initialize_from_measurement(self, tip_m: float, voltage_v: float,
                                    time_s: float | None = None, phi=None) -> None:
        """Restart at the state implied by one sample: equal theta_i matching the tip,
        l_p on the invariant curve, p = 0, phi = 0 (unknown: its large prior std
        covers it; or the ``phi`` given) and Q on the slow manifold for U."""
        m = self.model
        th = uniform_theta_for_tip(m, tip_m)
        x = m.rest_state()
        x[self.i_th] = th
        x[self.i_lp] = self.curve(th)
        if phi is not None:
            x[self.i_ph] = phi
        x[self.i_q] = slow_manifold_charge(m, x, voltage_v)
        self.reset(x)
        self.time_s = time_s
        self.voltage_v = float(voltage_v)
        if self.fast:
            self._lift()

    # ------------------------------------------------------------ process noise
    def _process_noise(self, gam_u, gam_p, dU):
        """Discrete process noise of one step.

        The voltage variance is the monitor's plus that of *when* a change dU
        since the previous sample happened inside the interval (uniform over
        [U_prev, U]: dU^2 / 12); near rest, where the model is not smooth, this
        is what keeps the first samples of a voltage step from being gated out.
        """
        cfg, h = self.cfg, self.lin.h
        Qd = np.zeros((self.nz, self.nz))
        var_u = cfg.voltage_std_v ** 2 + dU * dU / 12.0
        Qd[:self.nx, :self.nx] = var_u * np.outer(gam_u, gam_u)
        if cfg.torque_noise_nm_rt_s > 0:
            # white torque of density q on each link, as a ZOH torque of variance q/h
            Qd[:self.nx, :self.nx] += (cfg.torque_noise_nm_rt_s ** 2 / h) * (gam_p @ gam_p.T)
        Qd[self.i_ph, self.i_ph] += cfg.flux_noise_wb_per_rt_s ** 2 * h
        if cfg.estimate_disturbance:
            Qd[-1, -1] = cfg.disturbance_rate_nm_per_rt_s ** 2 * h
        return Qd

    # ------------------------------------------------------------ predict
    def _predict_one_fast(self, U, flags, dU=0.0):
        """One step on the reduced state: mean by the fast path's integrator, covariance
        by the ZOH discretisation of the reduced model linearised at the step's midpoint
        (the held one while the midpoint is close to where it was computed: the
        reference of :func:`.compiled.predict`)."""
        z, du, lin = self.z, self.d_u, self.lin
        z_new = None
        try:
            z_new = self.fs.advance(z, U, lin.h, du)
        except (ConvergenceError, ModelInputError):
            flags.add("integrator_fallback")
        if z_new is not None and not np.all(np.isfinite(z_new)):
            z_new = None
        cnt, at, lim, n = self._counts, self._lin_at, self._reuse_limits, self.n
        if z_new is not None:
            # midpoint linearisation: at rest dC/dtheta = 0 would hide the voltage's effect
            zm = 0.5 * (z + z_new)
            vc = None
            reuse = at[0] > 0.0 and cnt[2] < lim[0] and at[1] == lin.h
            if reuse:
                vc = self.fs.derivative(zm, U)[1][1]
                reuse = bool(np.all(np.abs(zm[0] - at[2:2 + n]) <= lim[1])
                             and np.all(np.abs(vc - at[2 + n:]) <= lim[2]))
            if not reuse:
                self._Phi, _, self._gam_u, self._gam_p = lin.discretize(zm, U, du)
                if vc is None:
                    vc = self.fs.derivative(zm, U)[1][1]
                at[0], at[1] = 1.0, lin.h
                at[2:2 + n], at[2 + n:] = zm[0], vc
                cnt[1] += 1
                cnt[2] = 0
            cnt[2] += 1
            Phi, gam_u, gam_p = self._Phi, self._gam_u, self._gam_p
        else:
            Phi, dz_euler, gam_u, gam_p = lin.discretize(z, U, du)
            self._Phi, self._gam_u, self._gam_p = Phi, gam_u, gam_p
            at[0] = 0.0                    # a start-point discretisation is not reused
            cnt[1] += 1
            z_new = z.copy()
            z_new[:3] += dz_euler.reshape(3, self.n)
        cnt[0] += 1
        self.z = z_new
        N = lin.size
        F = self._F
        F[:N, :N] = Phi
        if self.cfg.estimate_disturbance:
            F[:N, -1] = gam_p.sum(axis=1)
        cfg = self.cfg
        var_u = cfg.voltage_std_v ** 2 + dU * dU / 12.0
        Qd = self._Qd_const.copy()
        Qd[:N, :N] += var_u * np.outer(gam_u, gam_u)
        if cfg.torque_noise_nm_rt_s > 0:
            Qd[:N, :N] += (cfg.torque_noise_nm_rt_s ** 2 / lin.h) * (gam_p @ gam_p.T)
        P = F @ self.Pr @ F.T + Qd
        self.Pr = 0.5 * (P + P.T)
        self._var_u = var_u

    def _predict_compiled(self, U, steps, dU, flags):
        """``steps`` steps at once in :func:`.compiled.predict` (same arithmetic as
        :meth:`_predict_one_fast`)."""
        cfg, fs, lin = self.cfg, self.fs, self.lin
        z = np.ascontiguousarray(self.z, dtype=float)
        fallback, self._var_u = _ck.predict(
            z, self.Pr, float(self.d_u), float(U), float(dU), lin.h, int(steps),
            fs.B, fs.E, fs.g, fs.CT, fs.LPT, fs.DLT, fs.rtol, fs.atol, fs.scale, fs.h_init_s,
            fs.h_max_s, fs.restart_v, fs.rejac_v, fs.du_jump_nm, self._budget[0],
            self._budget[1], lin._eps, lin._eps_u, lin._Z, lin._sA, lin._sf, lin._su,
            lin._sout, self._Qd_const, cfg.voltage_std_v ** 2, cfg.torque_noise_nm_rt_s ** 2,
            cfg.estimate_disturbance, self._adv_mem, self._lin_at, self._reuse_limits,
            self._Phi, self._gam_u, self._gam_p, self._counts)
        self.z = z
        if fallback:
            flags.add("integrator_fallback")

    def _lift(self) -> bool:
        """Full state x and covariance P (full layout) from the reduced z, Pr.

        Q = C V_C also follows the voltage sample's own noise (its variance is added
        to the charge block; its correlation with the reduced state's error, through
        the last prediction, is neglected). Compiled: returns whether z, Pr, x and P
        are all finite (the reference path checks in :meth:`step`)."""
        if self.compiled:
            self.x = np.empty(self.nx)
            self.P = np.empty((self.nz, self.nz))
            self._std = np.empty(self.nz)
            self._tip, self._tip_var, ok = _ck.lift(
                np.ascontiguousarray(self.z, dtype=float), float(self.voltage_v), self.Pr,
                self.cfg.voltage_std_v ** 2, self.fs.B, self.fs.E, self.fs.g, self.fs.CT,
                self.fs.LPT, self.fs.DLT, self.x, self.P, self._std)
            return bool(ok)
        self._lift_reference()
        return True

    def _lift_reference(self):
        """:meth:`_lift` in numpy; also keeps the lift's Jacobian (for the current row)."""
        N = self.lin.size
        x, T, t_u = self.lin.lift(self.z, self.voltage_v)
        self.x = x
        self._Tl = T
        P = np.empty((self.nz, self.nz))
        TP = T @ self.Pr[:N, :N]
        P[:self.nx, :self.nx] = TP @ T.T + self.cfg.voltage_std_v ** 2 * np.outer(t_u, t_u)
        if self.cfg.estimate_disturbance:
            c = T @ self.Pr[:N, -1]
            P[:self.nx, -1] = c
            P[-1, :self.nx] = c
            P[-1, -1] = self.Pr[-1, -1]
        self.P = P

    def _predict_one(self, U, flags, dU=0.0):
        if self.fast:
            return self._predict_one_fast(U, flags, dU)
        x, du = self.x, self.d_u
        x_new = None
        if self.cfg.prediction == "fitted_dg":
            guess = None if self._x_prev is None else 2.0 * x - self._x_prev
            try:
                x_new, _ = self.integ.step(x, U, d_u=du, x_guess=guess)
            except ConvergenceError:
                flags.add("integrator_fallback")
            if x_new is not None and not np.all(np.isfinite(x_new)):
                x_new = None
        if x_new is not None:
            # linearise at the step's midpoint: at rest the model is not smooth
            # (dC/dtheta = 0 there), and the start point would hide the voltage's effect
            Phi, _, gam_u, gam_p = self.lin.discretize(0.5 * (x + x_new), U, du)
        else:
            Phi, dx_euler, gam_u, gam_p = self.lin.discretize(x, U, du)
            x_new = x + dx_euler
        self._x_prev = x
        self.x = x_new
        F = np.zeros((self.nz, self.nz))
        F[:self.nx, :self.nx] = Phi
        if self.cfg.estimate_disturbance:
            F[:self.nx, -1] = gam_p.sum(axis=1)
            F[-1, -1] = 1.0
        P = F @ self.P @ F.T + self._process_noise(gam_u, gam_p, dU)
        self.P = 0.5 * (P + P.T)

    def predict(self, voltage_v: float, steps: int = 1) -> set[str]:
        """Propagate mean and covariance over ``steps`` steps of dt_s under U."""
        flags: set[str] = set()
        dU = float(voltage_v) - self.voltage_v
        if self.compiled:
            if int(steps) > 0:
                self._predict_compiled(float(voltage_v), int(steps), dU, flags)
            return flags
        for _ in range(int(steps)):
            self._predict_one(float(voltage_v), flags, dU)
            dU = 0.0
        return flags

    @property
    def counts(self) -> dict:
        """Prediction steps taken and ZOH discretisations computed since the filter was
        made (``prediction = "fast"``; 0 otherwise): their ratio is how often the
        linearisation is renewed (``linearization_reuse_steps``)."""
        return {"steps": int(self._counts[0]), "discretizations": int(self._counts[1])}

    # ------------------------------------------------------------ update
    def _scalar_update(self, innovation, Hrow, var, flags, what):
        """Gated scalar update; returns the NIS (accepted or not)."""
        if self.fast:
            return self._scalar_update_fast(innovation, Hrow, var, flags)
        nis, dz, P = self._gated(self.P, innovation, Hrow, var, flags)
        if dz is None:
            return nis, False
        self.x = self.x + dz[:self.nx]
        if self.cfg.estimate_disturbance:
            self.d_u += dz[-1]
        self.P = P
        self._project()
        return nis, True

    def _gated(self, P, innovation, Hrow, var, flags):
        """The gated scalar Kalman step on covariance P: (NIS, state correction and
        updated symmetric covariance), or (NIS, None, None) for an outlier."""
        PH = P @ Hrow
        S = float(Hrow @ PH) + var
        nis = innovation * innovation / S
        if not np.isfinite(nis) or nis > self._gate:
            flags.add("outlier_rejected")
            return nis, None, None
        K = PH / S
        P = P - np.outer(K, PH)
        return nis, K * innovation, 0.5 * (P + P.T)

    def _reduced_row(self, Hrow):
        """A full-layout measurement row in the reduced coordinates (chain rule through
        the lift of the current state)."""
        N = self.lin.size
        Hr = np.zeros(self.nr)
        Hr[:N] = Hrow[:self.nx] @ self._Tl
        if self.cfg.estimate_disturbance:
            Hr[-1] = Hrow[-1]
        return Hr

    def _scalar_update_fast(self, innovation, Hrow, var, flags):
        nis, dz, P = self._gated(self.Pr, innovation, Hrow, var, flags)
        if dz is None:
            return nis, False
        N = self.lin.size
        self.z[:3] += dz[:N].reshape(3, self.n)
        if self.cfg.estimate_disturbance:
            self.d_u += dz[-1]
        self.Pr = P
        return nis, True

    def _project(self):
        """Put l_p back on the invariant curve l_p = f(theta) and make P consistent.

        A linear update moves l_p by d * dtheta; near rest the curve is strongly
        curved (d = 0 at theta = 0, and the geometry is singular just below the
        curve), so without this the estimate can leave the model's domain."""
        th = self.x[self.i_th]
        self.x[self.i_lp] = self.curve(th)
        d = self.model.geometry.evaluate(th, self.x[self.i_lp]).d
        T = self._T
        T[self.i_lp, self.i_th] = d
        P = T @ self.P @ T.T
        self.P = 0.5 * (P + P.T)

    def _tip_row(self):
        H = np.zeros(self.nz)
        H[self.i_th] = self.model.geometry.tip_gradient(self.x[self.i_th])
        return H

    def _current_row(self):
        m = self.model
        th, lp, Q = self.x[self.i_th], self.x[self.i_lp], self.x[self.i_q]
        geo = m.geometry.evaluate(th, lp)
        ga, dga = m.geometry.input_gain(th)
        R = m.params.R
        v = Q / geo.C
        H = np.zeros(self.nz)
        H[self.i_q] = ga / (R * geo.C)
        H[self.i_th] = (dga * v - ga * v * geo.C_theta / geo.C) / R
        H[self.i_lp] = -ga * v * geo.C_lp / (geo.C * R)
        return float(np.sum(ga * v / R)), H

    # ------------------------------------------------------------ one sample
    def step(self, time_s: float, tip_m: float, tip_valid: bool, voltage_v: float,
             current_a: float = float("nan"), current_valid: bool = False) -> Estimate:
        """Process one rig sample; returns the estimate at ``time_s``.

        The voltage sample is taken as the voltage held over the interval ending
        at ``time_s``. A sample whose time does not advance is not predicted
        over (update only). A repeat of the previous sample (same time and
        values, e.g. re-sent by a lock-step sim whose answer was late) is not used
        twice: the previous estimate is returned unchanged.

        Raises
        ------
        EstimatorInputError
            When ``time_s`` is not finite (nothing is changed then).
        """
        sample = (time_s, tip_m, bool(tip_valid), voltage_v, current_a, bool(current_valid))
        if self.last is not None and _same_sample(sample, self._last_sample):
            return self.last
        cfg = self.cfg
        try:
            t = float(time_s)
        except (TypeError, ValueError) as exc:
            raise EstimatorInputError(f"time_s must be a number of seconds, got {time_s!r}") from exc
        if not math.isfinite(t):
            raise EstimatorInputError(f"time_s must be finite, got {time_s!r}")
        flags: set[str] = set()
        U = _finite_or_none(voltage_v)
        if U is None:
            flags.add("voltage_invalid")
            U = self.voltage_v
        h = cfg.dt_s
        if self.time_s is None:
            steps = 1
        else:
            gap = (t - self.time_s) / cfg.dt_s
            steps = int(round(gap)) if gap > 0 else 0
            if steps > cfg.max_gap_steps:
                flags.add("gap")
                steps = cfg.max_gap_steps
            elif self.fast and gap > 0 and abs(gap - steps) > STEP_SLACK * max(steps, 1):
                # an interval that is not a whole number of steps (a polled DAQ's
                # jitter): equal steps of at most dt_s that end at the sample's time
                steps = math.ceil(gap)
                h = (t - self.time_s) / steps
        if steps > 0:
            if h != self.lin.h:
                self._set_step(h)
            flags |= self.predict(U, steps)
        self.voltage_v = U
        self.time_s = t
        nis = innov = float("nan")
        h = _finite_or_none(tip_m)
        if tip_valid and h is not None:
            if self.compiled:
                nis, ok, innov, ddu = _ck.tip_update(self.z, self.Pr, self.fs.B[15], h,
                                                     cfg.tip_std_m ** 2, self._gate)
                self.d_u += ddu
                if not ok:
                    flags.add("outlier_rejected")
            elif self.fast:
                th = self.z[0]
                Hr = np.zeros(self.nr)
                Hr[:self.n] = self.model.geometry.tip_gradient(th)
                innov = h - self.model.geometry.tip(th)
                nis, ok = self._scalar_update(innov, Hr, cfg.tip_std_m ** 2, flags, "tip")
            else:
                Hr, innov = self._tip_row(), h - self.model.tip_m(self.x)
                nis, ok = self._scalar_update(innov, Hr, cfg.tip_std_m ** 2, flags, "tip")
            self._rejections = 0 if ok else self._rejections + 1
            sign = float((innov > 0) - (innov < 0))
            if ok:
                self._same_sign = 0
            elif self._same_sign and sign == self._last_sign:
                self._same_sign += 1
            else:
                self._same_sign = 1
            self._last_sign = sign
            if ok:
                if len(self._nis) == self._nis.maxlen:
                    self._nis_sum -= self._nis[0]
                self._nis.append(nis)
                self._nis_sum += nis
        else:
            flags.add("dropout")
        cur = _finite_or_none(current_a)
        if cfg.use_current and current_valid and cur is not None:
            if self.fast:
                self._lift_reference()
            y, Hy = self._current_row()
            if self.fast:
                Hy = self._reduced_row(Hy)
            self._scalar_update(cur - y, Hy, cfg.current_std_a ** 2, flags, "current")
        diverged = self._check_divergence(h, U, t)
        if diverged:
            flags.add("diverged")
            if h is not None:
                flags.add("reacquired")
        if self.compiled:
            # the lift checks z, Pr and its own x, P
            garbage = not (math.isfinite(self.d_u) and self._lift())
        else:
            if self.fast:
                ok = np.all(np.isfinite(self.z)) and np.all(np.isfinite(self.Pr)) and \
                    np.isfinite(self.d_u)
                if ok:
                    self._lift()
                    ok = np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P))
                if not ok:
                    self.x = np.full(self.nx, np.nan)
            garbage = not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P)))
        if garbage:
            # never hand out garbage: restart at the last tip seen (or rest)
            self._restart(h if h is not None else 0.0, U, t)
            flags.add("diverged")
            diverged = True
        self.last = est = self._estimate(t, U, nis, flags, diverged)
        est.innovation_m = float(innov)
        if nis >= 0.0:      # NaN (no tip) fails the test and stays NaN
            est.normalized_innovation = math.copysign(math.sqrt(nis), innov)
        self._last_sample = sample
        return est

    def _check_divergence(self, tip_m, U, t) -> bool:
        cfg = self.cfg
        bad = (self._rejections >= cfg.max_consecutive_rejections
               or self._same_sign >= cfg.reacquire_after_rejections)
        full = len(self._nis) == self._nis.maxlen
        if full and self._nis_sum > self._nis_limit:
            bad = True
        if bad:
            # re-acquire: theta from the measured tip (equal links), l_p on the curve,
            # p = 0, Q on the slow manifold; phi and d_u kept; initial covariance
            if tip_m is not None:
                phi = (self.z[2] if self.fast else self.x[self.i_ph]).copy()
                du = self.d_u
                self.initialize_from_measurement(tip_m, U, time_s=t, phi=phi)
                self.d_u = du
            elif self.fast:
                P0 = self.initial_covariance(self.x)
                self.Pr = self.Pr + P0[np.ix_(self._sel, self._sel)]
            else:
                self.P = self.P + self.initial_covariance(self.x)
            self._rejections = 0
            self._same_sign = 0
            self._nis.clear()
            self._nis_sum = 0.0
        return bad

    def _restart(self, tip_m, U, t):
        self.initialize_from_measurement(tip_m, U, time_s=t)

    def _estimate(self, t, U, nis, flags, diverged) -> Estimate:
        P = self.P
        status = "+".join(sorted(flags)) if flags else "ok"
        if self.compiled:
            d = self._std
            return Estimate(
                time_s=t, x=self.x.copy(), covariance=P[:self.nx, :self.nx].copy(),
                std_dev=d[:self.nx].copy(), tip_m=float(self._tip),
                tip_std_m=math.sqrt(max(self._tip_var, 0.0)), voltage_v=U,
                disturbance_nm=float(self.d_u) if self.cfg.estimate_disturbance else 0.0,
                disturbance_std_nm=float(d[-1]) if self.cfg.estimate_disturbance else 0.0,
                nis=float(nis), status=status, diverged=bool(diverged), full_covariance=P.copy())
        d = np.sqrt(np.maximum(np.diagonal(P), 0.0))
        if self.fast:
            Ht = self.model.geometry.tip_gradient(self.z[0])
            tip_var = float(Ht @ self.Pr[:self.n, :self.n] @ Ht)
        else:
            H = self._tip_row()
            tip_var = float(H @ P @ H)
        return Estimate(
            time_s=t, x=self.x.copy(), covariance=P[:self.nx, :self.nx].copy(),
            std_dev=d[:self.nx].copy(), tip_m=self.model.tip_m(self.x),
            tip_std_m=float(np.sqrt(max(tip_var, 0.0))), voltage_v=U,
            disturbance_nm=float(self.d_u) if self.cfg.estimate_disturbance else 0.0,
            disturbance_std_nm=float(d[-1]) if self.cfg.estimate_disturbance else 0.0,
            nis=float(nis), status=status, diverged=bool(diverged), full_covariance=P.copy())


#: an interval within this fraction (per step) of a whole number of dt_s steps is
#: predicted in whole steps; others, with ``prediction = "fast"``, in equal shorter steps
STEP_SLACK = 0.02


def _same_sample(a: tuple, b: tuple | None) -> bool:
    """Two samples equal entry by entry (NaN equal to NaN: a missing value repeats)."""
    if b is None:
        return False
    for x, y in zip(a, b, strict=True):
        if x == y:
            continue
        try:
            if math.isnan(x) and math.isnan(y):
                continue
        except TypeError:
            pass
        return False
    return True


def _finite_or_none(v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None
