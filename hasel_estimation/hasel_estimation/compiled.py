"""Compiled kernels of the ``fast`` filter's step (numba), see docs/estimation.md, "Cost".

One :meth:`hasel_estimation.ekf.HaselEKF.step` on the fast path's reduced state
z = [theta, p, phi] (+ d_u) is, in numpy/scipy, ~300 us at n = 4: most of it Python
overhead around small arrays (the fast integrator's advance, the Jacobian and the
``expm`` of an 18 x 18 matrix, the lift's ``GeometryModel.evaluate``, the update).
These kernels do the same arithmetic in three compiled calls per sample:

* :func:`predict` -- every prediction step of one sample: the mean by the fast
  path's own TR-BDF2 integrator (``hasel_model.fast.kernel.integrate``, with
  ``FastSimulator.advance``'s step-size memory), the ZOH discretisation of the
  reduced model at the step's midpoint (central-difference Jacobian of the
  compiled rhs, one :func:`expm` of the scaled augmented matrix), and the
  covariance F P F^T + Q_d. The discretisation is reused while the operating
  point stays close to the one it was computed at (:data:`REUSE_LIMITS`);
* :func:`tip_update` -- the gated scalar update on the tip;
* :func:`lift` -- the full state [theta, l_p, p, phi, Q], its covariance, the std
  devs and the tip's std.

The reference (numpy) path of :class:`~hasel_estimation.ekf.HaselEKF` stays: a test
checks these kernels against it step by step. Without numba the kernels run as plain
Python (correct, slow); the filter then uses the reference path.

Caching: ``cache=True`` as in ``hasel_model.fast``. numba's cache keys a compiled
function by its own source file only, but these kernels compile
``hasel_model.fast.kernel`` (and ``geometry.ASIN_KNEE``) into themselves; so
:func:`_jit` adds a hash of those sources to the cache's stamp, and a change of the
model's kernel recompiles the filter's too instead of running a stale copy.
"""
from __future__ import annotations

import hashlib
import math
import os

import numpy as np

from hasel_model.fast import kernel as _fk
from hasel_model.geometry import ASIN_KNEE

try:  # numba is an optional accelerator (as in hasel_model.fast)
    import numba
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None  # type: ignore[assignment]
    HAVE_NUMBA = False

#: source files compiled into these kernels besides this one (the cache's stamp)
_DEPENDENCIES = (_fk.__file__, os.path.join(os.path.dirname(_fk.__file__), "elements.py"),
                 os.path.join(os.path.dirname(os.path.dirname(_fk.__file__)), "geometry.py"))


def _dependency_stamp() -> str:
    h = hashlib.sha1()
    for path in _DEPENDENCIES:
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def _jit(fn):
    """numba.njit(cache=True) whose cache is stale when a dependency's source changes;
    without numba the plain function; with a numba whose cache has another layout,
    cache=False (compiled at each start rather than stale)."""
    if numba is None:  # pragma: no cover
        return fn
    disp = numba.njit(cache=True)(fn)
    try:
        cf = disp._cache._cache_file
        cf._source_stamp = (cf._source_stamp, _DEPS_STAMP)
    except AttributeError:  # pragma: no cover - another numba version
        disp = numba.njit(cache=False)(fn)
    return disp


_DEPS_STAMP = _dependency_stamp()

_rhs = _fk.rhs
_integrate = _fk.integrate
_KNEE_V = float(np.arcsin(ASIN_KNEE))
_KNEE_S = float(1.0 / np.sqrt(1.0 - ASIN_KNEE ** 2))

#: rows of the reduced filter state in the fast path's (5, n) state: theta, p, phi
ROWS = 3

#: entries of the ``limits`` array of :func:`predict` (reuse of the discretisation): the
#: most steps one discretisation serves, and how far the step's midpoint may be from the
#: point it was computed at: |theta_i - theta_i,lin| (rad) and |V_C,i - V_C,i,lin| (V) of
#: every link. Phi, dz'/dU and dz'/dtau depend on the point only through theta and V_C
#: (= ga(theta) U - R phi / L): the rhs is linear in p and d_u enters additively.
REUSE_LIMITS = ("max_steps", "theta_rad", "capacitor_v")

# Pade coefficients and thresholds of Higham (2005), "The scaling and squaring method
# for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), table 2.1
_B13 = np.array([64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                 1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0])
_B9 = np.array([17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
                2162160.0, 110880.0, 3960.0, 90.0, 1.0])
_B7 = np.array([17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0])
_B5 = np.array([30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0])
_B3 = np.array([120.0, 60.0, 12.0, 1.0])
_THETA = np.array([1.495585217958292e-2, 2.539398330063230e-1, 9.504178996162932e-1,
                   2.097847961257068e0, 5.371920351148152e0])


@_jit
def expm(A):
    """exp(A) by scaling and squaring with a diagonal Pade approximant (degree 3, 5, 7,
    9 or 13 by the 1-norm, Higham 2005): to unit round-off in backward error, as
    ``scipy.linalg.expm``."""
    n = A.shape[0]
    nrm = 0.0
    for j in range(n):
        c = 0.0
        for i in range(n):
            c += abs(A[i, j])
        if c > nrm:
            nrm = c
    ident = np.eye(n)
    A2 = A @ A
    if nrm <= _THETA[3]:
        if nrm <= _THETA[0]:
            b = _B3
        elif nrm <= _THETA[1]:
            b = _B5
        elif nrm <= _THETA[2]:
            b = _B7
        else:
            b = _B9
        m = b.shape[0] - 1
        P = A2.copy()
        Us = b[1] * ident + b[3] * A2
        Vs = b[0] * ident + b[2] * A2
        for k in range(2, m // 2 + 1):
            P = P @ A2
            Us = Us + b[2 * k + 1] * P
            Vs = Vs + b[2 * k] * P
        U = A @ Us
        return np.ascontiguousarray(np.linalg.solve(Vs - U, Vs + U))
    s = 0
    if nrm > _THETA[4]:
        s = int(math.ceil(math.log2(nrm / _THETA[4])))
    f = 0.5 ** s
    As = A * f
    A2 = A2 * (f * f)
    A4 = A2 @ A2
    A6 = A4 @ A2
    b = _B13
    W = A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 \
        + b[1] * ident
    U = As @ W
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 \
        + b[0] * ident
    R = np.ascontiguousarray(np.linalg.solve(V - U, V + U))
    for _ in range(s):
        R = R @ R
    return R


@_jit
def jacobian(x, U, du, B, E, g_tip, CT, LPT, DLT, eps, eps_u, J, bu, f0):
    """Central differences of the fast path's rhs in rows theta, p, phi (each perturbed
    state alone: the links' coupling is kept), into J (3n, 3n); dF/dU into bu (3n,);
    the rhs at x into f0 (3n,)."""
    n = x.shape[1]
    xp = x.copy()
    fp = np.empty((5, n))
    fm = np.empty((5, n))
    aux = np.empty((_fk.AUX_ROWS, n))
    _rhs(x, U, du, B, E, g_tip, CT, LPT, DLT, fp, aux)
    for s in range(ROWS):
        for i in range(n):
            f0[s * n + i] = fp[s, i]
    for r in range(ROWS):
        h = eps[r]
        for j in range(n):
            xp[r, j] = x[r, j] + h
            _rhs(xp, U, du, B, E, g_tip, CT, LPT, DLT, fp, aux)
            xp[r, j] = x[r, j] - h
            _rhs(xp, U, du, B, E, g_tip, CT, LPT, DLT, fm, aux)
            xp[r, j] = x[r, j]
            for s in range(ROWS):
                for i in range(n):
                    J[s * n + i, r * n + j] = (fp[s, i] - fm[s, i]) / (2.0 * h)
    _rhs(x, U + eps_u, du, B, E, g_tip, CT, LPT, DLT, fp, aux)
    _rhs(x, U - eps_u, du, B, E, g_tip, CT, LPT, DLT, fm, aux)
    for s in range(ROWS):
        for i in range(n):
            bu[s * n + i] = (fp[s, i] - fm[s, i]) / (2.0 * eps_u)


@_jit
def discretize(x, U, du, B, E, g_tip, CT, LPT, DLT, eps, eps_u, Z0, sA, sf, su, sout,
               J, bu, f0, Phi, dz, gam_u, gam_p):
    """ZOH discretisation over one step at the (5, n) state x (as
    ``ReducedStepLinearization.discretize``): Phi (N, N), the exponential Euler
    increment dz (N,), dz'/dU gam_u (N,) and dz'/dtau_i gam_p (N, n), written in place.
    Z0 holds the scaled constant part of the augmented matrix; sA, sf, su, sout its
    scalings."""
    N = J.shape[0]
    n = gam_p.shape[1]
    jacobian(x, U, du, B, E, g_tip, CT, LPT, DLT, eps, eps_u, J, bu, f0)
    Z = Z0.copy()
    for i in range(N):
        for j in range(N):
            Z[i, j] = J[i, j] * sA[i, j]
        Z[i, N] = f0[i] * sf[i]
        Z[i, N + 1] = bu[i] * su[i]
    eZ = expm(Z)
    for i in range(N):
        for j in range(N):
            Phi[i, j] = eZ[i, j] * sout[i, j]
        dz[i] = eZ[i, N] * sout[i, N]
        gam_u[i] = eZ[i, N + 1] * sout[i, N + 1]
        for k in range(n):
            gam_p[i, k] = eZ[i, N + 2 + k] * sout[i, N + 2 + k]


@_jit
def _capacitor_voltage(x, U, B, E, g_tip, CT, LPT, DLT, f, aux, out):
    """V_C of every link at x under U into out (n,)."""
    _rhs(x, U, 0.0, B, E, g_tip, CT, LPT, DLT, f, aux)
    for i in range(out.shape[0]):
        out[i] = aux[1, i]


@_jit
def predict(z, Pr, du, U, dU, h, steps, B, E, g_tip, CT, LPT, DLT, rtol, atol, scale,
            h_init, h_max, restart_v, rejac_v, du_jump, max_attempts, max_failures,
            eps, eps_u, Z0, sA, sf, su, sout, Qd_const, var_u0, torque_q2, est_dist,
            mem, lin, limits, Phi, gam_u, gam_p, counts):
    """``steps`` prediction steps of length h under the held voltage U, in place on the
    fast path's (5, n) state z and the reduced covariance Pr (N or N + 1 square).

    The mean: ``hasel_model.fast.kernel.integrate`` over each step, with the step-size
    memory of ``FastSimulator.advance`` in ``mem`` = [next step size, U and d_u of the
    previous advance, whether there was one]; a failed or non-finite advance falls back
    to the exponential Euler step of the discretisation at the start point. The
    covariance: the ZOH discretisation at the step's midpoint (``lin`` = [valid, h,
    theta (n), V_C (n)] of the discretisation held in Phi, gam_u, gam_p) is reused
    while every entry of ``limits`` (:data:`REUSE_LIMITS`) holds; counts[2] is its age
    in steps.
    ``dU`` (the voltage change since the previous sample) adds dU^2/12 to the first
    step's voltage variance ``var_u0``. counts[0] += steps predicted, counts[1] +=
    discretisations computed. Returns (fallback used, the last step's voltage variance).
    """
    n = z.shape[1]
    N = ROWS * n
    nr = Pr.shape[0]
    fallback = False
    t = np.zeros(2)
    tu = np.zeros(1)
    uu = np.zeros(1)
    duu = np.zeros(1)
    brk = np.zeros(1, dtype=np.bool_)
    X = np.empty((2, 5, n))
    stats = np.zeros(9)
    none = np.zeros(0)
    zm = np.empty((5, n))
    f = np.empty((5, n))
    aux = np.empty((_fk.AUX_ROWS, n))
    vc = np.empty(n)
    J = np.empty((N, N))
    bu = np.empty(N)
    f0 = np.empty(N)
    dz = np.empty(N)
    F = np.eye(nr)
    var_u = var_u0
    for k in range(steps):
        var_u = var_u0 + (dU * dU / 12.0 if k == 0 else 0.0)
        ok = True
        for r in range(5):
            for i in range(n):
                if not math.isfinite(z[r, i]):
                    ok = False
        if ok:      # FastSimulator.advance (a non-finite state raises there before this)
            if mem[3] == 0.0 or abs(U - mem[1]) > rejac_v or abs(du - mem[2]) > du_jump:
                mem[0] = 0.0
            mem[1] = U
            mem[2] = du
            mem[3] = 1.0
            t[1] = h
            uu[0] = U
            duu[0] = du
            stats[:] = 0.0
            stats[0] = mem[0]
            ok = _integrate(t, tu, uu, duu, brk, z, B, E, g_tip, CT, LPT, DLT, rtol, atol,
                            scale, h_init, h_max, restart_v, rejac_v, max_attempts,
                            max_failures, none, none, X, stats)
            if ok:
                mem[0] = stats[0]
                for r in range(5):
                    for i in range(n):
                        if not math.isfinite(X[1, r, i]):
                            ok = False
            else:
                fallback = True
        else:
            fallback = True
        if ok:
            for r in range(5):
                for i in range(n):
                    zm[r, i] = 0.5 * (z[r, i] + X[1, r, i])
            reuse = lin[0] > 0.0 and counts[2] < limits[0] and lin[1] == h
            if reuse:
                _capacitor_voltage(zm, U, B, E, g_tip, CT, LPT, DLT, f, aux, vc)
                for i in range(n):
                    if (abs(zm[0, i] - lin[2 + i]) > limits[1]
                            or abs(vc[i] - lin[2 + n + i]) > limits[2]):
                        reuse = False
            if not reuse:
                discretize(zm, U, du, B, E, g_tip, CT, LPT, DLT, eps, eps_u, Z0, sA, sf,
                           su, sout, J, bu, f0, Phi, dz, gam_u, gam_p)
                _capacitor_voltage(zm, U, B, E, g_tip, CT, LPT, DLT, f, aux, vc)
                lin[0] = 1.0
                lin[1] = h
                for i in range(n):
                    lin[2 + i] = zm[0, i]
                    lin[2 + n + i] = vc[i]
                counts[1] += 1
                counts[2] = 0
            counts[2] += 1
            for r in range(5):
                for i in range(n):
                    z[r, i] = X[1, r, i]
        else:
            discretize(z, U, du, B, E, g_tip, CT, LPT, DLT, eps, eps_u, Z0, sA, sf, su,
                       sout, J, bu, f0, Phi, dz, gam_u, gam_p)
            lin[0] = 0.0           # a start-point discretisation is not reused
            counts[1] += 1
            for r in range(ROWS):
                for i in range(n):
                    z[r, i] += dz[r * n + i]
        for i in range(N):
            for j in range(N):
                F[i, j] = Phi[i, j]
        if est_dist:
            for i in range(N):
                acc = 0.0
                for m in range(n):
                    acc += gam_p[i, m]
                F[i, nr - 1] = acc
        P = F @ Pr @ F.T
        for i in range(nr):
            for j in range(nr):
                P[i, j] += Qd_const[i, j]
        for i in range(N):
            gi = var_u * gam_u[i]
            for j in range(N):
                P[i, j] += gi * gam_u[j]
        if torque_q2 > 0.0:
            c = torque_q2 / h
            for i in range(N):
                for j in range(N):
                    acc = 0.0
                    for m in range(n):
                        acc += gam_p[i, m] * gam_p[j, m]
                    P[i, j] += c * acc
        for i in range(nr):
            for j in range(i, nr):
                s = 0.5 * (P[i, j] + P[j, i])
                Pr[i, j] = s
                Pr[j, i] = s
        counts[0] += 1
    return fallback, var_u


@_jit
def tip_update(z, Pr, link, tip_m, var, gate):
    """The gated scalar update on the tip, in place on z (5, n) and Pr.

    Returns (nis, accepted, innovation, d_u correction): the correction of the
    disturbance state (Pr's last row) when Pr has one, else 0. A rejected sample
    (NIS not finite or above ``gate``) changes nothing."""
    n = z.shape[1]
    N = ROWS * n
    nr = Pr.shape[0]
    Hr = np.zeros(nr)
    acc = 0.0
    tip = 0.0
    for i in range(n):
        acc += z[0, i]
        tip += link[i] * math.sin(acc)
        Hr[i] = link[i] * math.cos(acc)
    for i in range(n - 2, -1, -1):
        Hr[i] += Hr[i + 1]
    innov = tip_m - tip
    PH = Pr @ Hr
    S = var
    for i in range(nr):
        S += Hr[i] * PH[i]
    nis = innov * innov / S
    if not math.isfinite(nis) or nis > gate:
        return nis, False, innov, 0.0
    for i in range(nr):
        ki = PH[i] / S
        for j in range(nr):
            Pr[i, j] -= ki * PH[j]
    for i in range(nr):
        for j in range(i + 1, nr):
            s = 0.5 * (Pr[i, j] + Pr[j, i])
            Pr[i, j] = s
            Pr[j, i] = s
    for r in range(ROWS):
        for i in range(n):
            z[r, i] += PH[r * n + i] / S * innov
    ddu = PH[nr - 1] / S * innov if nr > N else 0.0
    return nis, True, innov, ddu


@_jit
def _geometry(th, lp, i, B):
    """(C, C_theta, C_lp, d) of link i at (theta, l_p): ``GeometryModel.evaluate``."""
    Lv, Le, Xh, cz, cu, AT = B[0, i], B[2, i], B[3, i], B[4, i], B[5, i], B[6, i]
    a = (Lv / lp) * math.cos(0.5 * th)
    if abs(a) <= ASIN_KNEE:
        beta = math.asin(a)
        beta_a = 1.0 / math.sqrt(1.0 - a * a)
    else:
        sg = 1.0 if a > 0 else -1.0
        beta = sg * _KNEE_V + (a - sg * ASIN_KNEE) * _KNEE_S
        beta_a = _KNEE_S
    d1 = 0.5 * (math.pi + th) - beta
    sd, cd = math.sin(d1), math.cos(d1)
    As = 0.25 * lp * Lv * sd
    dd_th = 0.5 + beta_a * (Lv / lp) * 0.5 * math.sin(0.5 * th)
    dd_lp = beta_a * a / lp
    A_th = 0.25 * lp * Lv * cd * dd_th
    A_lp = 0.25 * Lv * sd + 0.25 * lp * Lv * cd * dd_lp
    le_raw = Le - (AT - As) / Xh
    le = min(max(le_raw, 0.0), Le)
    dC = cz - cu
    if le_raw >= 0.0 and le_raw < Le:
        C_th = dC * A_th / Xh
        C_lp = dC * A_lp / Xh
    else:
        C_th = 0.0
        C_lp = 0.0
    C = cz * le + cu * (Le - le)
    return C, C_th, C_lp, 2.0 * As / lp


@_jit
def lift(z, U, Pr, var_u, B, E, g_tip, CT, LPT, DLT, x, P, std):
    """The full state x = [theta, l_p, p, phi, Q] (5n,) of z (5, n) under U, its
    covariance P (nz, nz) from the reduced Pr through T = dx/dz (plus the voltage
    sample's variance ``var_u`` on Q = C V_C), the std devs sqrt(diag P) into std;
    returns (tip, tip variance, whether z, Pr, x and P are all finite)."""
    n = z.shape[1]
    N = ROWS * n
    nx = 5 * n
    nr = Pr.shape[0]
    f = np.empty((5, n))
    aux = np.empty((_fk.AUX_ROWS, n))
    _rhs(z, U, 0.0, B, E, g_tip, CT, LPT, DLT, f, aux)
    # T (5n, 3n) is diagonal per block: theta, l_p rows from theta; p from p; phi from
    # phi; Q from theta and phi. Its nonzeros: d (l_p/theta), qth (Q/theta), qph (Q/phi)
    d = np.empty(n)
    qth = np.empty(n)
    qph = np.empty(n)
    tu = np.empty(n)
    for i in range(n):
        th = z[0, i]
        lp, VC, ga = aux[3, i], aux[1, i], aux[2, i]
        C, C_th, C_lp, di = _geometry(th, lp, i, B)
        dga = -B[13, i] * B[14, i] * math.sin(B[14, i] * th)
        x[i] = th
        x[n + i] = lp
        x[2 * n + i] = z[1, i]
        x[3 * n + i] = z[2, i]
        x[4 * n + i] = C * VC
        d[i] = di
        qth[i] = (C_th + C_lp * di) * VC + C * dga * U
        qph[i] = -C * B[7, i] / B[9, i]
        tu[i] = C * ga
    # T as a dense matrix: (5n, 3n), small
    T = np.zeros((nx, N))
    for i in range(n):
        T[i, i] = 1.0
        T[n + i, i] = d[i]
        T[2 * n + i, n + i] = 1.0
        T[3 * n + i, 2 * n + i] = 1.0
        T[4 * n + i, i] = qth[i]
        T[4 * n + i, 2 * n + i] = qph[i]
    Pzz = np.ascontiguousarray(Pr[:N, :N])
    TP = T @ Pzz
    Pxx = TP @ T.T
    for i in range(nx):
        for j in range(nx):
            P[i, j] = Pxx[i, j]
    for i in range(n):
        for j in range(n):
            P[4 * n + i, 4 * n + j] += var_u * tu[i] * tu[j]
    if nr > N:
        for i in range(nx):
            acc = 0.0
            for j in range(N):
                acc += T[i, j] * Pr[j, nr - 1]
            P[i, nx] = acc
            P[nx, i] = acc
        P[nx, nx] = Pr[nr - 1, nr - 1]
    ok = True
    for r in range(5):
        for i in range(n):
            if not math.isfinite(z[r, i]):
                ok = False
    for i in range(nr):
        for j in range(nr):
            if not math.isfinite(Pr[i, j]):
                ok = False
    for i in range(P.shape[0]):
        for j in range(P.shape[0]):
            if not math.isfinite(P[i, j]):
                ok = False
        if i < nx and not math.isfinite(x[i]):
            ok = False
        std[i] = math.sqrt(max(P[i, i], 0.0))
    # the tip and its variance from theta's block
    acc = 0.0
    tip = 0.0
    Ht = np.empty(n)
    for i in range(n):
        acc += z[0, i]
        tip += B[15, i] * math.sin(acc)
        Ht[i] = B[15, i] * math.cos(acc)
    for i in range(n - 2, -1, -1):
        Ht[i] += Ht[i + 1]
    var = 0.0
    for i in range(n):
        for j in range(n):
            var += Ht[i] * Pr[i, j] * Ht[j]
    return tip, var, ok


def warm_up() -> float:
    """Compile (or load from numba's cache) the filter's kernels once; returns the seconds
    it took. ``scripts/setup.sh`` calls it, as it calls ``hasel_model.fast.warm_up``, so
    that the first estimator start after an install does not spend 10-30 s compiling
    before it is ready."""
    import time

    from hasel_model import HaselModel, HaselParameters

    from .config import EstimatorConfig
    from .ekf import HaselEKF

    t0 = time.perf_counter()
    ekf = HaselEKF(HaselModel(HaselParameters.default(4)), EstimatorConfig(), compiled=True)
    ekf.initialize_from_measurement(0.005, 1000.0, time_s=0.0)
    for k in range(1, 4):
        ekf.step(k * 1e-3, 0.005, True, 1000.0, 0.0, False)
    return time.perf_counter() - t0
