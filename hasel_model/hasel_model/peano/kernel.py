"""Compiled right-hand side and fixed-step TR-BDF2 integrator of the Peano stack.

The state rows (STATE_ROWS): q, p, Q, the retention element's xi and the creep
element's deflection z. P holds the parameters (PARAM_ROWS), E the element slots
(hasel_model.fast.arrays.ELEMENT_SLOTS, shared with the curling kernel), T the
geometry table of :meth:`PeanoGeometry.table` (rows q-grid, x, dx/dq, dq/dalpha).
Without numba the same code runs as plain Python (slow).
"""
from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised where numba is installed
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

STATE_ROWS = ("q", "p", "Q", "retention_xi", "creep_z")
S = len(STATE_ROWS)
PARAM_ROWS = ("m", "g", "k", "b", "r", "k_lim", "q_max", "C_slope", "C_rest", "x_scale", "x_q0",
              "L_e")
_GAMMA = 2.0 - math.sqrt(2.0)
_D = 0.5 * _GAMMA
_W2A = 1.0 / (_GAMMA * (2.0 - _GAMMA))
_W2B = (1.0 - _GAMMA) ** 2 / (_GAMMA * (2.0 - _GAMMA))


@njit(cache=True)
def geo(q, P, T):
    """(x, dx/dq, dq/dalpha) at contraction q: cubic Hermite in x on the table's
    uniform grid, the continuations of hasel_model.peano.geometry outside it."""
    G = T.shape[1]
    if q < 0.0:
        ex = math.exp(P[10] * q / P[9])
        return P[9] * (ex - 1.0), P[10] * ex, T[3, 0]
    if q >= P[6]:
        return P[11], 0.0, T[3, G - 1]
    dq = T[0, 1] - T[0, 0]
    u = q / dq
    k = int(u)
    if k > G - 2:
        k = G - 2
    s = u - k
    s2 = s * s
    s3 = s2 * s
    y0, y1 = T[1, k], T[1, k + 1]
    m0, m1 = T[2, k] * dq, T[2, k + 1] * dq
    x = ((2.0 * s3 - 3.0 * s2 + 1.0) * y0 + (s3 - 2.0 * s2 + s) * m0
         + (-2.0 * s3 + 3.0 * s2) * y1 + (s3 - s2) * m1)
    xq = ((6.0 * s2 - 6.0 * s) * y0 + (3.0 * s2 - 4.0 * s + 1.0) * m0
          + (-6.0 * s2 + 6.0 * s) * y1 + (3.0 * s2 - 2.0 * s) * m1) / dq
    qa = (1.0 - s) * T[3, k] + s * T[3, k + 1]
    return x, xq, qa


@njit(cache=True)
def rhs(x, U, du, P, E, T, out):
    """x_dot of the PH model (with the element slots E) into out; returns the
    capacitor voltage V = Q / C."""
    q, p, Q, xi, z = x[0], x[1], x[2], x[3], x[4]
    Cr, Rr, Rleak, Kc, tauc = E[0], E[1], E[2], E[3], E[4]
    Fc, ws, mL = E[5], E[6], E[7]
    mt = P[0] + mL
    w = p / mt
    xz, xq, qa = geo(q, P, T)
    C = P[7] * xz + P[8]
    Cq = P[7] * xq
    V = Q / C
    Vr = 0.0
    if Cr > 0.0:
        Vr = (Q - xi) / Cr
    eQ = V + Vr
    lim = P[5] * (min(q, 0.0) + max(q - P[6], 0.0))
    dHq = P[2] * q + mt * P[1] - 0.5 * V * V * Cq + lim
    dp = -dHq - P[3] / (qa * qa) * w + du
    if Kc > 0.0:
        dp -= Kc * z
        out[4] = w - z / tauc
    else:
        out[4] = 0.0
    if Fc > 0.0:
        dp -= Fc * math.tanh(w / ws)
    dQ = (U - eQ) / P[4]
    if Rleak > 0.0:
        dQ -= eQ / Rleak
    out[0] = w
    out[1] = dp
    out[2] = dQ
    out[3] = Vr / Rr if Cr > 0.0 else 0.0
    return V


@njit(cache=True)
def _jacobian(x, U, du, P, E, T, scale, f0, J, xp, fp):
    rhs(x, U, du, P, E, T, f0)
    for j in range(S):
        for i in range(S):
            xp[i] = x[i]
        h = 1e-7 * max(abs(x[j]), scale[j])
        xp[j] = x[j] + h
        rhs(xp, U, du, P, E, T, fp)
        for i in range(S):
            J[i, j] = (fp[i] - f0[i]) / h


@njit(cache=True)
def _stage(z, psi, hd, U, du, P, E, T, scale, Minv, f, r):
    """Solve z - hd f(z) = psi by simplified Newton with Minv = (I - hd J)^-1;
    returns the iterations taken, -1 on failure."""
    for _it in range(30):
        rhs(z, U, du, P, E, T, f)
        for i in range(S):
            r[i] = z[i] - hd * f[i] - psi[i]
        err = 0.0
        for i in range(S):
            dz = 0.0
            for j in range(S):
                dz += Minv[i, j] * r[j]
            z_new = z[i] - dz
            e = abs(dz) / scale[i]
            if e > err:
                err = e
            f[i] = z_new                      # keep the update, applied below
        for i in range(S):
            z[i] = f[i]
        if err < 1e-10:
            return _it + 1
        if not math.isfinite(err) or err > 1e6:
            return -1
    return -1


@njit(cache=True)
def _invert(A, out):
    """out = A^-1 for a small dense matrix (Gauss-Jordan with partial pivoting)."""
    n = A.shape[0]
    M = A.copy()
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for c in range(n):
        piv = c
        for i in range(c + 1, n):
            if abs(M[i, c]) > abs(M[piv, c]):
                piv = i
        if piv != c:
            for j in range(n):
                M[c, j], M[piv, j] = M[piv, j], M[c, j]
                out[c, j], out[piv, j] = out[piv, j], out[c, j]
        d = M[c, c]
        for j in range(n):
            M[c, j] /= d
            out[c, j] /= d
        for i in range(n):
            if i != c and M[i, c] != 0.0:
                f = M[i, c]
                for j in range(n):
                    M[i, j] -= f * M[c, j]
                    out[i, j] -= f * out[c, j]


@njit(cache=True)
def _step(x, h, U, du, P, E, T, scale, work, jac):
    """One TR-BDF2 step of size h in place; False if Newton failed. ``jac`` = [valid,
    h, U, du] of the Newton matrix kept in work (refreshed when invalid, when h or the
    inputs changed, or when an iteration converged slowly)."""
    f0, J, xp, fp, Minv, z1, psi, f, r, A = work
    hd = _D * h
    if jac[0] == 0.0 or jac[1] != h or jac[2] != U or jac[3] != du:
        _jacobian(x, U, du, P, E, T, scale, f0, J, xp, fp)
        for i in range(S):
            for j in range(S):
                A[i, j] = (1.0 if i == j else 0.0) - hd * J[i, j]
        _invert(A, Minv)
        jac[0], jac[1], jac[2], jac[3] = 1.0, h, U, du
    else:
        rhs(x, U, du, P, E, T, f0)
    for i in range(S):
        psi[i] = x[i] + hd * f0[i]
        z1[i] = x[i] + 2.0 * hd * f0[i]
    it1 = _stage(z1, psi, hd, U, du, P, E, T, scale, Minv, f, r)
    if it1 < 0:
        jac[0] = 0.0
        return False
    for i in range(S):
        psi[i] = _W2A * z1[i] - _W2B * x[i]
        xp[i] = z1[i] + (z1[i] - x[i]) * (1.0 - _GAMMA) / _GAMMA
    it2 = _stage(xp, psi, hd, U, du, P, E, T, scale, Minv, f, r)
    if it2 < 0:
        jac[0] = 0.0
        return False
    if it1 > 4 or it2 > 4:
        jac[0] = 0.0
    for i in range(S):
        x[i] = xp[i]
    return True


@njit(cache=True)
def integrate(t_out, tu, uu, duu, x0, P, E, T, scale, h_max, X):
    """Fixed steps of at most h_max between consecutive event times (outputs and input
    knots, the inputs held from each knot); X[j] = state at t_out[j]. Returns the number
    of steps, or -1 - (index of the output interval) where Newton failed even after
    halving the step 20 times."""
    x = x0.copy()
    work = (np.empty(S), np.empty((S, S)), np.empty(S), np.empty(S), np.empty((S, S)),
            np.empty(S), np.empty(S), np.empty(S), np.empty(S), np.empty((S, S)))
    jac = np.zeros(4)
    keep = np.empty(S)
    for i in range(S):
        X[0, i] = x[i]
    steps = 0
    k = 0                                   # current knot (input held since tu[k])
    nk = tu.shape[0]
    for j in range(1, t_out.shape[0]):
        t = t_out[j - 1]
        while t < t_out[j]:
            while k + 1 < nk and tu[k + 1] <= t:
                k += 1
            t_end = t_out[j]
            if k + 1 < nk and tu[k + 1] < t_end:
                t_end = tu[k + 1]
            span = t_end - t
            m = int(math.ceil(span / h_max - 1e-9))
            if m < 1:
                m = 1
            h = span / m
            for _s in range(m):
                for i in range(S):
                    keep[i] = x[i]
                hh = h
                done = 0.0
                tries = 0
                while done < h * (1.0 - 1e-12):
                    if hh > h - done:
                        hh = h - done
                    if _step(x, hh, uu[k], duu[k], P, E, T, scale, work, jac):
                        done += hh
                        steps += 1
                        for i in range(S):
                            keep[i] = x[i]
                    else:
                        for i in range(S):
                            x[i] = keep[i]
                        hh *= 0.5
                        tries += 1
                        if tries > 20:
                            return -1 - j
            t = t_end
        for i in range(S):
            X[j, i] = x[i]
    return steps


@njit(cache=True)
def observe_batch(X, u, P, E, T, V, dX):
    """V[j] = capacitor voltage and dX[j] = x_dot of state X[j] under voltage u[j]."""
    f = np.empty(S)
    for j in range(X.shape[0]):
        V[j] = rhs(X[j], u[j], 0.0, P, E, T, f)
        for i in range(S):
            dX[j, i] = f[i]
