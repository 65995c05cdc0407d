"""Discrete-gradient integrator for the stiff PH model, with exact electrical settling.

One step of size h solves, for x' (docs/model.md, "Integrator"):

    x' - x = h S dH(x, x') + h F f(x_mid),   f = g(x_mid) (U + d_a) + e_p d_u

* dH(x, x') is a discrete gradient of H: dH . (x' - x) = H(x') - H(x) exactly.
* Main steps (``fitted=False``, the default): S = (J - R)(x_mid), F = I. This is an
  implicit-midpoint-type scheme: second order, A-stable, and on the stiff R*C
  (~ns) and inertial (M/b ~ 0.18 ms) modes it keeps the *step average* on the slow
  manifold, so the end points stay accurate to O(h^2) as long as the state starts
  on it and the input is smooth.
* When the input changes (a zero-order-hold sample, a controller period, a step),
  the charge moves to its new slow-manifold value within nanoseconds, which the
  midpoint cannot follow (it would ring with |factor| ~ 1 and the controller or the
  torque would see the ringing). Such a step starts with a 1 us *settling sub-step*
  in the exponentially fitted
  form, S~ = (2/h) tanh(h A Lam / 2) Lam^-1, F~ = 2 (E + I)^-1 phi_1(h A Lam),
  E = exp(h A Lam) per subsystem (A = J - R of the subsystem, Lam the diagonal of the
  quadratic part of H: K_b, K/2, 1/M, 1/L, mean 1/C, ...), which integrates the
  linear electrical mode exactly whatever h and moves the mechanics by nothing;
  the rest of the step is taken in growing sub-steps.
* ``fitted=True`` uses the fitted form on every step: exact for linear parts and
  L-stable, but its stiff components are slaved to the step-mean forcing, an
  O(h) lag (measured first order in transients); it is kept for comparison.

Both forms have a skew part (no work) and a negative semi-definite symmetric part
(R~ >= 0), so the discrete energy balance

    H(x') - H(x) = -h dH^T R~ dH + h dH^T F f

holds to round-off, step by step, including the sub-steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import ConvergenceError, InputError
from ..model import HaselModel


@dataclass
class StepInfo:
    """Bookkeeping of one step: energy terms (J), iterations and refits."""

    dissipated: float
    supplied: float
    iterations: int
    refits: int


def _phi_functions(w):
    """Elementwise tanh(w/2), 2 phi_1(w)/(e^w + 1) and (e^w + 1)/2 for complex w."""
    ew = np.exp(np.minimum(w.real, 700.0) + 1j * w.imag)
    small = np.abs(w) < 1e-8
    w_safe = np.where(small, 1.0, w)
    phi1 = np.where(small, 1.0 + 0.5 * w, np.expm1(w_safe) / w_safe) if np.isrealobj(w) \
        else np.where(small, 1.0 + 0.5 * w, (ew - 1.0) / w_safe)
    t = np.where(np.abs(w) > 40.0, np.sign(w.real), np.tanh(0.5 * w))
    return t, 2.0 * phi1 / (ew + 1.0), 0.5 * (ew + 1.0)


class FittedDiscreteGradient:
    """The exponentially fitted discrete-gradient stepper (see module docstring).

    Parameters
    ----------
    model : HaselModel
        The model, base or extended (extension blocks must have length n).
    dt_s : float
        Step size, s.
    tol : float
        Convergence tolerance of the Newton iteration, relative to state scales.
    fit_rtol : float
        Largest relative mismatch between the fitted (1/C, d) and the step's
        own values; beyond it the step is refitted and re-solved.
    max_iter : int
        Iteration limit; :class:`ConvergenceError` beyond it.
    """

    def __init__(self, model: HaselModel, dt_s: float, tol: float = 1e-9,
                 fit_rtol: float = 1e-6, max_iter: int = 100, fitted: bool = False):
        if not isinstance(model, HaselModel):
            raise TypeError(f"model must be a HaselModel, got {type(model).__name__}")
        self.h = self._check_dt(dt_s)
        for blk, size in model.layout.blocks:
            if size != model.n:
                raise InputError(f"block {blk!r} has size {size}; the fitted integrator needs "
                                 f"per-subsystem blocks of size n={model.n}")
        self.model = model
        self.fitted = self._fitted = bool(fitted)
        self.tol = float(tol)
        self.fit_rtol = float(fit_rtol)
        self.max_iter = int(max_iter)
        lay = model.layout
        self.gidx = np.stack([lay.index(b) for b, _ in lay.blocks], axis=1)   # (n, G)
        self.G = self.gidx.shape[1]
        self._ep = model.disturbance_map()
        self._scale = self._state_scale()
        self._newton = None
        self._fit_vals = None
        self._hist: list[np.ndarray] = []
        self._hist_h = None
        self.trace = None
        self._last_U = 0.0
        self._last_dU = 0.0
        self.jump_rtol = 0.02
        self.settle_s = 1e-6
        self.fits = 0
        self.newton_updates = 0
        p = model.params
        # d2H/dp2 from the model itself: extensions may change the kinetic energy
        # (a tip load adds inertia); H is quadratic in p, so one difference is exact
        x0 = model.rest_state()
        x1 = x0.copy()
        x1[lay.slices["p"]] += 1.0
        lam_p = (model.gradient(x1) - model.gradient(x0))[lay.slices["p"]]
        self._lam_const = {0: p.K_b, 1: 0.5 * p.K, 2: lam_p, 3: 1.0 / p.L}
        self._elec_cols = [5 + i for i, (blk, _) in enumerate(lay.blocks[5:])
                           if any(blk in e.electrical_blocks for e in model.extensions)]
        self._elec_idx = np.array([3, 4] + self._elec_cols)

    @staticmethod
    def _check_dt(dt_s):
        try:
            dt = float(dt_s)
        except (TypeError, ValueError) as exc:
            raise InputError(f"dt_s must be a positive number of seconds, got {dt_s!r}") from exc
        if not np.isfinite(dt) or dt <= 0:
            raise InputError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        return dt

    def set_step(self, dt_s: float) -> None:
        """Change the step size (the next step refits)."""
        dt = self._check_dt(dt_s)
        if dt != self.h:
            self.h = dt
            self._fit_vals = None
            self._newton = None

    # ------------------------------------------------------------ fitting
    def _step_values(self, x, xn):
        """What the fit depends on: midpoint structure and the step's mean 1/C."""
        m = self.model
        s1, s2 = m.split(x), m.split(xn)
        cap = m.geometry.capacitance
        a_mean = 0.5 * (1.0 / cap(s1["theta"], s1["l_p"]) + 1.0 / cap(s2["theta"], s2["l_p"]))
        xm = 0.5 * (x + xn)
        sm = m.split(xm)
        if m.extensions:
            JR = m.structure(xm)
            A = JR[self.gidx[:, :, None], self.gidx[:, None, :]]
            stiff = [e.stiffness(sm, blk) for e in m.extensions for blk, _ in e.blocks(m.n)
                     if blk in e.electrical_blocks]
            key = np.concatenate([a_mean, A.ravel()] + [np.ravel(s) for s in stiff])
        else:
            geo_d = 2.0 * m.geometry._shell_area(sm["theta"], sm["l_p"])[0] / sm["l_p"]
            A = None
            stiff = []
            key = np.concatenate([a_mean, geo_d])
        return key, a_mean, A, stiff, sm

    def _base_A(self, d):
        p = self.model.params
        n, G = self.model.n, self.G
        A = np.zeros((n, G, G))
        A[:, 0, 2] = 1.0
        A[:, 1, 2] = d
        A[:, 2, 0] = -1.0
        A[:, 2, 1] = -d
        A[:, 2, 2] = -p.b
        A[:, 3, 3] = -p.r_L
        A[:, 3, 4] = 1.0
        A[:, 4, 3] = -1.0
        A[:, 4, 4] = -1.0 / p.R
        return A

    def _fit(self, x, xn):
        m = self.model
        key, a_mean, A, stiff, sm = self._step_values(x, xn)
        n, G = m.n, self.G
        if A is None:
            A = self._base_A(key[n:])
        lam = np.empty((n, G))
        for c, v in self._lam_const.items():
            lam[:, c] = v
        lam[:, 4] = a_mean
        k = 0
        for col in range(5, G):
            if col in self._elec_cols:
                lam[:, col] = stiff[k]
                k += 1
            else:
                lam[:, col] = 1.0
        e_ext = [e for e in m.extensions]
        col = 5
        for e in e_ext:
            for blk, _ in e.blocks(n):
                if blk not in e.electrical_blocks and hasattr(e, "block_stiffness"):
                    lam[:, col] = e.block_stiffness(sm, blk)
                col += 1
        self._fit_vals = key
        self.fits += 1
        if not self._fitted:
            # plain discrete gradient on the electrical block (the settling sub-steps
            # keep it on its slow manifold), fitted on the mechanical block, whose
            # inertial mode M/b ~ 0.18 ms would otherwise ring at h >> M/b
            self._fitted = True
            try:
                self._fit_with(A, lam, sm)
            finally:
                self._fitted = False
            el = self._elec_idx
            S = self.S.copy()
            F = self.F.copy()
            S[:, el[:, None], el[None, :]] = A[:, el[:, None], el[None, :]]
            F[:, el, :] = 0.0
            F[:, el[:, None], el[None, :]] = np.eye(el.size)
            self.S, self.F = S, F
            return
        self._fit_with(A, lam, sm)

    def _fit_with(self, A, lam, sm):
        h = self.h
        sq = np.sqrt(lam)
        B = h * sq[:, :, None] * A * sq[:, None, :]          # similar to h A Lam, well scaled
        T, F, P = self._matrix_functions(B)
        isq = 1.0 / sq
        self.S = (2.0 / h) * isq[:, :, None] * T * isq[:, None, :]
        self.F = isq[:, :, None] * F * sq[:, None, :]
        self.P = isq[:, :, None] * P * sq[:, None, :]

    @staticmethod
    def _matrix_functions(B):
        """tanh(B/2), 2 (e^B + I)^-1 phi_1(B) and (e^B + I)/2, per block."""
        w, V = np.linalg.eig(B)
        cond = np.linalg.cond(V)
        out = []
        bad = ~np.isfinite(cond) | (cond > 1e8)
        Vinv = np.linalg.inv(np.where(bad[:, None, None], np.eye(B.shape[1]), V))
        t, g, p = _phi_functions(w)
        for vals in (t, g, p):
            M = np.einsum("nij,nj,njk->nik", V, vals, Vinv)
            out.append(M.real)
        if np.any(bad):
            G = B.shape[1]
            eye = np.eye(G)
            for i in np.nonzero(bad)[0]:
                Z = np.zeros((2 * G, 2 * G))
                Z[:G, :G] = B[i]
                Z[:G, G:] = eye
                eZ = expm(Z)
                E, Phi = eZ[:G, :G], eZ[:G, G:]
                out[0][i] = np.linalg.solve(E + eye, E - eye)
                out[1][i] = 2.0 * np.linalg.solve(E + eye, Phi)
                out[2][i] = 0.5 * (E + eye)
        return out

    def _fit_mismatch(self, x, xn):
        key = self._step_values(x, xn)[0]
        ref = self._fit_vals
        return float(np.max(np.abs(key - ref) / np.maximum(np.abs(ref), 1e-300)))

    # ------------------------------------------------------------ Newton
    def _hessian_blocks(self, x):
        """Per-subsystem Hessian blocks of H (n, G, G) by central differences of the
        analytic gradient (all subsystems perturbed at once; the weak cross-subsystem
        gravity coupling only slows the iteration)."""
        m = self.model
        G = self.G
        Hb = np.empty((m.n, G, G))
        scale = np.maximum(self._scale, np.abs(x))
        for k in range(G):
            e = np.zeros(m.size)
            hk = 1e-6 * scale[self.gidx[:, k]]
            e[self.gidx[:, k]] = hk
            gp, gm = m.gradient(x + e), m.gradient(x - e)
            Hb[:, :, k] = ((gp - gm)[self.gidx]) / (2.0 * hk[:, None])
        return Hb

    def _newton_matrix(self, x_mid, U):
        """Inverse of the Jacobian of the step residual, per subsystem."""
        m = self.model
        h = self.h
        Hb = self._hessian_blocks(x_mid)
        Jr = np.eye(self.G)[None] - 0.5 * h * np.einsum("nij,njk->nik", self.S, Hb)
        _, dga = m.geometry.input_gain(x_mid[m._sl["theta"]])
        dfdth = np.zeros((m.n, self.G, self.G))
        dfdth[:, 4, 0] = 0.5 * dga * U / m.params.R
        Jr -= h * np.einsum("nij,njk->nik", self.F, dfdth)
        self.newton_updates += 1
        return np.linalg.inv(Jr)

    # ---------------------------------------------------------- stepping
    def _forcing(self, x_mid, U, d_u):
        m = self.model
        if m.extensions:
            g = m.input_map(x_mid)
        else:
            g = np.zeros(m.size)
            ga, _ = m.geometry.input_gain(x_mid[m._sl["theta"]])
            g[m._sl["Q"]] = ga / m.params.R
        return g * U + self._ep * d_u

    def _apply(self, Mats, v):
        """Apply per-subsystem matrices (n, G, G) to a flat vector."""
        out = np.empty_like(v)
        out[self.gidx] = np.einsum("nij,nj->ni", Mats, v[self.gidx])
        return out

    def _solve(self, x, xn, U, d_u):
        m, h = self.model, self.h
        scale = np.maximum(self._scale, np.abs(x))
        fresh = False
        prev_err = np.inf
        for it in range(1, self.max_iter + 1):
            dg = m.discrete_gradient(x, xn)
            f = self._forcing(0.5 * (x + xn), U, d_u)
            r = xn - x - h * self._apply(self.S, dg) - h * self._apply(self.F, f)
            dx = self._apply(self._newton, r)
            xn = xn - dx
            err = float(np.max(np.abs(dx) / scale))
            if not np.isfinite(err):
                raise ConvergenceError("the implicit step diverged (non-finite iterate); "
                                       "reduce dt_s")
            if err < self.tol or (err < 1e3 * self.tol and err >= 0.9 * prev_err):
                return xn, it   # converged, or stagnated at the round-off floor
            if self.trace is not None:
                self.trace.append((it, err))
            if not fresh and it >= 2 and err > 0.1 * prev_err:
                self._newton = self._newton_matrix(0.5 * (x + xn), U)
                fresh = True
            prev_err = err
        raise ConvergenceError(f"implicit step did not converge in {self.max_iter} iterations "
                               f"(last relative update {err:.3g}); reduce dt_s")

    def step(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0, x_guess=None):
        """Advance one step of size dt_s from x under constant U = u + d_a and d_u.

        When U jumps (by more than ``jump_rtol`` of its size since the previous
        step), the charge would reach its new slow-manifold value within
        nanoseconds, but the discrete gradient would average the old and new
        charge over the whole step (a first-order error per jump). Such a step is
        therefore split: a settling sub-step of ``settle_s`` (exact for the
        electrical mode, too short for the mechanics to move) and the remainder.

        Returns
        -------
        x_new : ndarray
        info : StepInfo
        """
        U = float(u) + float(d_a)
        last, self._last_U = self._last_U, U
        dU = 0.0 if last is None else U - last
        prev_dU, self._last_dU = self._last_dU, dU
        size = max(abs(U), abs(last or 0.0), 1.0)
        changed = abs(dU) > 1e-12 * size and self.h > 10.0 * self.settle_s
        if changed:
            big = abs(dU) > self.jump_rtol * size and abs(dU) > 4.0 * abs(prev_dU)
            return self._jump_step(x, U, d_u, ramp=big)
        return self._step(x, U, d_u, x_guess)

    def _jump_step(self, x, U, d_u, ramp: bool):
        """A step whose input differs from the previous step's: an exact (fitted)
        electrical settling sub-step, then the rest of the step; after a large jump
        (``ramp``) the mechanical transient follows in growing sub-steps."""
        h = self.h
        rest = h - self.settle_s
        fractions = (1 / 64, 1 / 64, 1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2) if ramp else (1.0,)
        pieces = [self.settle_s] + [rest * f for f in fractions]
        infos = []
        try:
            for k, hk in enumerate(pieces):
                self.set_step(hk)
                self.reset_history()
                self._fitted = (k == 0) or self.fitted
                try:
                    x, info = self._step(x, U, d_u, None)
                finally:
                    self._fitted = self.fitted
                infos.append(info)
        finally:
            self.set_step(h)
            self.reset_history()
        return x, StepInfo(dissipated=sum(i.dissipated for i in infos),
                           supplied=sum(i.supplied for i in infos),
                           iterations=sum(i.iterations for i in infos),
                           refits=sum(i.refits for i in infos))

    def _step(self, x, U, d_u, x_guess):
        m = self.model
        h = self.h
        d_u = float(d_u)
        if not np.isfinite(U) or not np.isfinite(d_u):
            raise InputError(f"inputs must be finite, got U={U!r}, d_u={d_u!r}")
        x = np.asarray(x, dtype=float)
        if x_guess is not None:
            xn = np.array(x_guess, dtype=float)
        else:
            xn = self._predict(x)
        self._fit(x, xn)
        refits = 1
        if self._newton is None:
            self._newton = self._newton_matrix(0.5 * (x + xn), U)
        xn, its = self._solve(x, xn, U, d_u)
        while refits < 4 and self._fit_mismatch(x, xn) > self.fit_rtol:
            self._fit(x, xn)   # the fit must agree with the step it is used for
            refits += 1
            xn, k = self._solve(x, xn, U, d_u)
            its += k
        self._remember(x, xn)
        dg = m.discrete_gradient(x, xn)
        f = self._forcing(0.5 * (x + xn), U, d_u)
        diss = -h * float(dg @ self._apply(self.S, dg))   # only the symmetric part works
        sup = h * float(dg @ self._apply(self.F, f))
        return xn, StepInfo(dissipated=diss, supplied=sup, iterations=its, refits=refits)

    def step_robust(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0, max_depth: int = 8):
        """Like :meth:`step`, but a step whose iteration fails is split in halves
        (recursively, up to 2**max_depth pieces). The step size is unchanged after."""
        h = self.h
        try:
            return self.step(x, u, d_u=d_u, d_a=d_a)
        except ConvergenceError:
            if max_depth <= 0:
                raise
        self.reset_history()
        self.set_step(0.5 * h)
        try:
            x1, i1 = self.step_robust(x, u, d_u, d_a, max_depth - 1)
            x2, i2 = self.step_robust(x1, u, d_u, d_a, max_depth - 1)
        finally:
            self.set_step(h)
            self.reset_history()
        return x2, StepInfo(dissipated=i1.dissipated + i2.dissipated,
                            supplied=i1.supplied + i2.supplied,
                            iterations=i1.iterations + i2.iterations, refits=i1.refits + i2.refits)

    def _predict(self, x):
        """Quadratic extrapolation of the last accepted steps when x continues them."""
        hist = self._hist
        if hist and hist[-1] is not None and np.array_equal(x, hist[-1]) and self._hist_h == self.h:
            if len(hist) >= 3:
                return 3.0 * hist[-1] - 3.0 * hist[-2] + hist[-3]
            if len(hist) == 2:
                return 2.0 * hist[-1] - hist[-2]
        return x.copy()

    def _remember(self, x, xn):
        hist = self._hist
        if not (hist and np.array_equal(x, hist[-1]) and self._hist_h == self.h):
            hist.clear()
            hist.append(x.copy())
        hist.append(xn.copy())
        del hist[:-3]
        self._hist_h = self.h

    def reset_history(self) -> None:
        """Forget the previous steps (no extrapolated first guess on the next step)."""
        self._hist.clear()

    def _state_scale(self):
        """Per-entry absolute scale for the convergence test."""
        m = self.model
        p = m.params
        Cmin = m.geometry.capacitance(np.zeros(m.n), p.L_p)
        parts = {"theta": np.full(m.n, 1e-3), "l_p": 1e-3 * p.L_p, "p": m.M * 1.0,
                 "Q": Cmin * 1.0, "phi": p.L * 1.0 / (p.R + p.r_L)}
        for e in m.extensions:
            for blk, size in e.blocks(m.n):
                parts[blk] = np.full(size, getattr(e, "scale", {}).get(blk, 1e-12))
        return np.maximum(m.layout.join(parts), 1e-300)
