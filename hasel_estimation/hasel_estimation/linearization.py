"""Exact zero-order-hold discretisation of the model linearised at one state.

The estimator's covariance needs the Jacobians of one step of length h:
dx'/dx, dx'/dU (the measured voltage is the step's input) and dx'/dtau_i (a
torque on link i, the process noise). With the continuous-time Jacobian

    A = d/dx [(J - R)(x) dH/dx + g(x) U + e_p d_u]
      = (J - R) Hess H + (dg/dtheta) U + X_d,

where X_d is the derivative of the state-dependent structure (d(theta, l_p) in
the l_p and p rows), one matrix exponential of the augmented matrix

    Z = h [[A, f(x), g(x), e_p,1 .. e_p,n],
           [0,   0,    0,       0        ]]

gives all of them at once (Van Loan): exp(Z) = [[Phi, Gamma], [0, I]], with
Phi = exp(hA) and Gamma = h phi_1(hA) [f, g, e_p]. Its first column,
h phi_1(hA) f(x), is also one exponential Rosenbrock-Euler step of the mean,
which the estimator can use instead of the model's implicit integrator when
the per-update budget is tight.

``scipy.linalg.expm`` scales and squares, so the nanosecond R*C mode (|hA| ~
1e6 at h = 1 ms) is handled exactly: it maps to ~0 in Phi, and the charge
follows the slow states as it does in the plant. A plain trapezoidal (Cayley)
Jacobian would map that mode to -1 and never let the charge covariance decay.

The Hessian is analytic except for the second derivatives of the capacitance
C(theta, l_p), which are one-sided differences of the geometry's analytic
first derivatives (two extra geometry evaluations, all subsystems at once).

Only the base model (no extensions) is supported.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hasel_model import HaselModel


class UnsupportedModelError(ValueError):
    """The model has extensions, which the linearisation does not cover."""


def _check_base_model(model) -> None:
    """TypeError for a non-model, UnsupportedModelError for a model with extensions."""
    if not isinstance(model, HaselModel):
        raise TypeError(f"model must be a HaselModel, got {type(model).__name__}")
    if model.extensions:
        raise UnsupportedModelError(
            "the estimator's linearisation supports the base model only; got extensions "
            f"{[e.name for e in model.extensions]}")


class StepLinearization:
    """Jacobians of one zero-order-hold step of the linearised model.

    Parameters
    ----------
    model : HaselModel
        Base model (no extensions).
    dt_s : float
        Step size, s (the estimator's sample period).
    """

    def __init__(self, model: HaselModel, dt_s: float):
        _check_base_model(model)
        self.model = model
        self.set_step(dt_s)
        n = self.n = model.n
        self.size = N = model.size
        sl = model.layout.slices
        self.i_th = np.arange(sl["theta"].start, sl["theta"].stop)
        self.i_lp = np.arange(sl["l_p"].start, sl["l_p"].stop)
        self.i_p = np.arange(sl["p"].start, sl["p"].stop)
        self.i_ph = np.arange(sl["phi"].start, sl["phi"].stop)
        self.i_q = np.arange(sl["Q"].start, sl["Q"].stop)
        p = model.params
        self._Kb, self._Kh, self._invM, self._invL = p.K_b, 0.5 * p.K, 1.0 / model.M, 1.0 / p.L
        self._R, self._b, self._rL, self._Lp = p.R, p.b, p.r_L, p.L_p
        self._grav = p.gravity_weights
        self._jk = np.maximum.outer(np.arange(n), np.arange(n))
        self._ix_thth = np.ix_(self.i_th, self.i_th)
        # constant part of (J - R): rows theta/p/phi/Q; the l_p-p coupling d(x) is filled per call
        self._JR0 = np.zeros((N, N))
        it, ip, ih, iq = self.i_th, self.i_p, self.i_ph, self.i_q
        self._JR0[it, ip] = 1.0
        self._JR0[ip, it] = -1.0
        self._JR0[ip, ip] = -self._b
        self._JR0[ih, ih] = -self._rL
        self._JR0[ih, iq] = 1.0
        self._JR0[iq, ih] = -1.0
        self._JR0[iq, iq] = -1.0 / self._R
        self._eps_th = 1e-7
        self._eps_lp = 1e-10
        #: columns of the augmented block: 0 = drift f(x), 1 = g (per volt), 2.. = e_p,i
        self.n_aug = 2 + n

    def set_step(self, dt_s: float) -> None:
        """Change the step size, s."""
        try:
            dt = float(dt_s)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"dt_s must be a positive number of seconds, got {dt_s!r}") from exc
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        self.h = dt

    # ------------------------------------------------------------ Hessian
    def hessian(self, x, geo=None):
        """Hess H at x (5n x 5n), analytic except the second derivatives of C.

        Returns
        -------
        hess : ndarray (5n, 5n)
        geo : hasel_model.geometry.Geometry at x
        grad_lp : ndarray (n,)
            dH/dl_p at x (the structure term needs it).
        """
        gm = self.model.geometry
        th, lp, Q = x[self.i_th], x[self.i_lp], x[self.i_q]
        if geo is None:
            geo = gm.evaluate(th, lp)
        g_th = gm.evaluate(th + self._eps_th, lp)
        g_lp = gm.evaluate(th, lp + self._eps_lp)
        C, Ct, Cl = geo.C, geo.C_theta, geo.C_lp
        Ctt = (g_th.C_theta - Ct) / self._eps_th
        Ctl = (g_lp.C_theta - Ct) / self._eps_lp
        Cll = (g_lp.C_lp - Cl) / self._eps_lp
        iC = 1.0 / C
        iC2, iC3 = iC * iC, iC * iC * iC
        # a = 1/C: a_x = -C_x/C^2, a_xy = -C_xy/C^2 + 2 C_x C_y / C^3
        a_t, a_l = -Ct * iC2, -Cl * iC2
        a_tt = -Ctt * iC2 + 2.0 * Ct * Ct * iC3
        a_tl = -Ctl * iC2 + 2.0 * Ct * Cl * iC3
        a_ll = -Cll * iC2 + 2.0 * Cl * Cl * iC3
        hq = 0.5 * Q * Q
        Hs = np.zeros((self.size, self.size))
        it, il, ip, ih, iq = self.i_th, self.i_lp, self.i_p, self.i_ph, self.i_q
        # gravity: d2/dth_j dth_k sum_i w_i (1 - cos phi_i) = sum_{i >= max(j,k)} w_i cos phi_i
        wc = self._grav * np.cos(np.cumsum(th))
        tail = np.cumsum(wc[::-1])[::-1]
        Hs[self._ix_thth] = tail[self._jk]
        Hs[it, it] += self._Kb + hq * a_tt
        Hs[it, il] = Hs[il, it] = hq * a_tl
        Hs[il, il] = self._Kh + hq * a_ll
        Hs[it, iq] = Hs[iq, it] = Q * a_t
        Hs[il, iq] = Hs[iq, il] = Q * a_l
        Hs[iq, iq] = iC
        Hs[ip, ip] = self._invM
        Hs[ih, ih] = self._invL
        v = Q * iC
        grad_lp = self._Kh * (lp - self._Lp) - 0.5 * v * v * Cl
        return Hs, geo, grad_lp

    def continuous_jacobian(self, x, voltage_v: float):
        """A = d x_dot / dx at x under voltage U (5n x 5n), and the pieces reused later.

        Returns
        -------
        A : ndarray (5n, 5n)
        geo : Geometry at x
        """
        Hs, geo, grad_lp = self.hessian(x)
        it, il, ip, iq = self.i_th, self.i_lp, self.i_p, self.i_q
        JR = self._JR0.copy()
        JR[il, ip] = geo.d
        JR[ip, il] = -geo.d
        A = JR @ Hs
        th, lp, pp = x[it], x[il], x[ip]
        _, dga = self.model.geometry.input_gain(th)
        A[iq, it] += dga * voltage_v / self._R
        inv_lp = 1.0 / lp
        d_t = 2.0 * geo.A_s_theta * inv_lp
        d_l = 2.0 * (geo.A_s_lp - geo.A_s * inv_lp) * inv_lp
        w = pp * self._invM
        A[il, it] += w * d_t
        A[il, il] += w * d_l
        A[ip, it] -= grad_lp * d_t
        A[ip, il] -= grad_lp * d_l
        return A, geo

    # ------------------------------------------------------------ Jacobians
    def discretize(self, x, voltage_v: float, d_u: float = 0.0):
        """ZOH discretisation of the model linearised at x, over one step h.

        Parameters
        ----------
        x : ndarray (5n,)
            Linearisation point (the state at the start of the step).
        voltage_v : float
            U + d_a held over the step, V.
        d_u : float
            Torque disturbance on every momentum held over the step, N*m.

        Returns
        -------
        Phi : ndarray (5n, 5n)
            dx'/dx = exp(hA).
        dx_euler : ndarray (5n,)
            h phi_1(hA) f(x): the exponential Rosenbrock-Euler increment of the mean.
        gam_u : ndarray (5n,)
            dx'/dU, per volt.
        gam_p : ndarray (5n, n)
            dx'/dtau_i per N*m of a torque on link i alone held over the step;
            the common disturbance d_u has dx'/dd_u = gam_p.sum(axis=1).
        """
        x = np.asarray(x, dtype=float)
        N, h = self.size, self.h
        A, geo = self.continuous_jacobian(x, voltage_v)
        Z = np.zeros((N + self.n_aug, N + self.n_aug))
        Z[:N, :N] = h * A
        ga, _ = self.model.geometry.input_gain(x[self.i_th])
        Z[:N, N] = h * self.model.rhs(x, voltage_v, d_u=d_u)
        Z[self.i_q, N + 1] = h * ga / self._R
        Z[self.i_p, N + 2 + np.arange(self.n)] = h
        eZ = expm(Z)
        return eZ[:N, :N], eZ[:N, N], eZ[:N, N + 1], eZ[:N, N + 2:]


# ---------------------------------------------------------------- the fast path's model
from hasel_model.fast import FastSimulator  # noqa: E402

from .compiled import ROWS as REDUCED_ROWS  # noqa: E402  (theta, p, phi)
from .compiled import jacobian as _reduced_jacobian  # noqa: E402

#: a change of d_u smaller than this between two advances is no jump, N*m: the filter's
#: d_u estimate changes a little at every sample, and restarting the fast path's step
#: size from 1e-5 s each time would cost ~2-3x its work per update (only the first
#: trial step depends on it; the error control is the same)
DU_JUMP_NM = 1e-3


class ReducedStepLinearization:
    """ZOH discretisation of the fast path's model (hasel_model.fast) on the reduced
    filter state z = [theta, p, phi] (3n).

    On that model l_p = f(theta) (invariant curve) and Q = C(theta, f(theta)) V_C
    (quasi-static charge) are functions of z and U, so the filter needs neither as a
    state; the nanosecond R*C mode is gone and the fastest mode left is b/M
    (~5.6e3 1/s). The continuous Jacobian is a central difference of the compiled
    rhs (the p row is linear in p, quadratic in phi and U, so those columns are exact
    up to round-off); one ``expm`` of the augmented (3n + 2 + n) matrix
    h [[A, f, b_U, e_p,1..e_p,n], [0, 0]], diagonally scaled to physical units, gives
    Phi = exp(hA), h phi_1(hA) f, dz'/dU and dz'/dtau_i.

    Parameters
    ----------
    model : HaselModel
        Base model (no extensions).
    dt_s : float
        Step size, s.
    """

    #: the step size, s (:meth:`set_step`)
    h: float

    def __init__(self, model: HaselModel, dt_s: float):
        _check_base_model(model)
        self.model = model
        self.fs = FastSimulator(model.params, du_jump_nm=DU_JUMP_NM)
        self.n = n = model.n
        self.size = N = REDUCED_ROWS * n
        self.set_step(dt_s)
        p = model.params
        M = float(np.min(model.M))
        # perturbations: theta 1 urad; p and phi enter (at most) quadratically
        self._eps = np.array([1e-6, M * 1e-3, 1.0])
        self._eps_u = 1.0
        self._J = np.empty((N, N))
        self._bu = np.empty(N)
        self._f0 = np.empty(N)
        self.n_aug = 2 + n
        # diagonal scaling of the augmented matrix: theta in rad, p as M * (rad/s),
        # phi in L * 1 kV / (R + r_L), U per kV, torques per mN*m
        phis = float(np.min(p.L)) * 1e3 / float(np.max(p.R + p.r_L))
        self._D = np.concatenate([np.ones(n), np.full(n, M * 1e2), np.full(n, phis),
                                  [1.0, 1e-3], np.full(n, 1e-3)])
        self._R, self._L = np.asarray(p.R, float), np.asarray(p.L, float)
        self._prepare()
        # the lift's Jacobian: constant entries once, the state-dependent diagonals by
        # flat index
        self._T0 = np.zeros((5 * n, N))
        k = np.arange(n)
        for r, c in ((0, 0), (2, 1), (3, 2)):          # theta, p, phi
            self._T0[r * n + k, c * n + k] = 1.0
        self._t_lp = np.ravel_multi_index((n + k, k), self._T0.shape)
        self._t_qth = np.ravel_multi_index((4 * n + k, k), self._T0.shape)
        self._t_qph = np.ravel_multi_index((4 * n + k, 2 * n + k), self._T0.shape)

    def set_step(self, dt_s: float) -> None:
        """Change the step size, s."""
        StepLinearization.set_step(self, dt_s)  # type: ignore[arg-type]  # borrows its checks
        if hasattr(self, "_D"):
            self._prepare()

    def _prepare(self):
        """Scaled constant parts of the augmented matrix for the current step."""
        N, n, h, D = self.size, self.n, self.h, self._D
        self._Z = np.zeros((N + self.n_aug, N + self.n_aug))
        ip = np.arange(n, 2 * n)
        self._Z[ip, N + 2 + np.arange(n)] = h * D[N + 2:] / D[ip]   # torques act on p
        self._sA = h * D[None, :N] / D[:N, None]
        self._sf = h * D[N] / D[:N]
        self._su = h * D[N + 1] / D[:N]
        self._sout = D[:N, None] / D[None, :]

    def jacobian(self, z5, voltage_v: float, d_u: float = 0.0):
        """(A (3n, 3n), dF/dU (3n,), F (3n,)) of the fast path's rhs at the (5, n) state."""
        fs = self.fs
        _reduced_jacobian(np.ascontiguousarray(z5, dtype=float), float(voltage_v), float(d_u),
                          fs.B, fs.E, fs.g, fs.CT, fs.LPT, fs.DLT, self._eps, self._eps_u,
                          self._J, self._bu, self._f0)
        return self._J, self._bu, self._f0

    def discretize(self, z5, voltage_v: float, d_u: float = 0.0):
        """ZOH discretisation over one step h at the (5, n) state z5.

        Returns
        -------
        Phi : (3n, 3n) dz'/dz = exp(hA)
        dz_euler : (3n,) h phi_1(hA) F(z): the exponential Rosenbrock-Euler increment
        gam_u : (3n,) dz'/dU per volt
        gam_p : (3n, n) dz'/dtau_i per N*m of a torque on link i held over the step
        """
        N = self.size
        A, bu, f0 = self.jacobian(z5, voltage_v, d_u)
        Z = self._Z
        np.multiply(A, self._sA, out=Z[:N, :N])
        np.multiply(f0, self._sf, out=Z[:N, N])
        np.multiply(bu, self._su, out=Z[:N, N + 1])
        eZ = expm(Z)[:N] * self._sout
        return eZ[:, :N], eZ[:, N], eZ[:, N + 1], eZ[:, N + 2:]

    def lift(self, z5, voltage_v: float):
        """The full state [theta, l_p, p, phi, Q] of z5 under U, its Jacobian T = dx/dz
        (5n, 3n) and dx/dU (5n,) (only the Q rows: Q = C V_C follows U at once)."""
        m, fs, n = self.model, self.fs, self.n
        z5 = np.ascontiguousarray(z5, dtype=float)
        _, aux = fs.derivative(z5, voltage_v)
        th, lp, VC, ga = z5[0], aux[3], aux[1], aux[2]
        geo = m.geometry.evaluate(th, lp)
        _, dga = m.geometry.input_gain(th)
        C = geo.C
        x = np.concatenate([th, lp, z5[1], z5[2], C * VC])
        T = self._T0.copy()
        Tf = T.reshape(-1)
        Tf[self._t_lp] = geo.d                          # l_p = f(theta), f' = d
        # Q = C(theta, f(theta)) V_C, V_C = ga(theta) U - R phi / L (base model)
        Tf[self._t_qth] = (geo.C_theta + geo.C_lp * geo.d) * VC + C * dga * float(voltage_v)
        Tf[self._t_qph] = -C * self._R / self._L
        t_u = np.zeros(5 * n)
        t_u[4 * n:] = C * ga
        return x, T, t_u
