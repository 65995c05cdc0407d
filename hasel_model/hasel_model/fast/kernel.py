"""Compiled kernel of the fast path: the quasi-static-charge model and its stiff integrator.

The model (see ``docs/model.md``, "The fast path")
--------------------------------------------------
Two exact facts and one singular perturbation reduce the PH model of
``hasel_model.HaselModel`` to the states ``[theta, p, phi, creep_z, retention_qd]``
per subsystem (rows of a (5, n) array, :data:`hasel_model.fast.arrays.STATE_ROWS`):

* l_p is not a free state: l_p' = d(theta, l_p) theta', so from rest l_p = f(theta)
  on the invariant curve df/dtheta = d(theta, f) (``hasel_model.equilibrium``).
  It is tabulated once per geometry (cubic Hermite, :func:`curve`). Keeping l_p
  as a state is also numerically fragile: at rest the pouch sits on the edge of
  its geometry (a = L_v cos(theta/2) / l_p = 1), and an l_p error of 1e-10 m
  crosses into the unphysical continuation of asin.
* The charge Q is not a state: the electrical R*C mode (~1e-9 s) is eliminated
  by singular perturbation, so the capacitor sits at the node voltage of its
  circuit, V_node = (ga U - R i_L) / (1 + R / R_leak), i_L = phi / L (with charge
  retention, the series pair C, C_r shares V_node and the retained charge
  difference q_d relaxes through R_r). The error is of relative order
  R*C / (mechanical time scale), below 1e-6.
* The inertia is kept: the b/M mode (~5.7e3 1/s) lags the tip by ~0.1 mm
  during a fast rise.

    theta' = w,  w = p / M_eff,  l_p = f(theta),  d = f'(theta),
    p'     = -dH/dtheta - d dH/dl_p - b w - f_friction(w) - K_c z + d_u,
    phi'   = V_node - r_L i_L,  z' = w - z / tau_c,  q_d' = (V_node - V_C) / R_r.

The integrator
--------------
TR-BDF2 (Bank et al. 1985; Hosea & Shampine, Appl. Numer. Math. 1996): an
L-stable, stiffly accurate ESDIRK of order 2 with an embedded order-3 estimate
(filtered through the iteration matrix, after Shampine), adaptive steps, and a
cubic Hermite dense output at the requested times. Each implicit stage is solved
by a simplified Newton iteration whose matrix is block-diagonal (one 5x5 block
per subsystem, from a finite-difference Jacobian that perturbs one state row of
all subsystems at once: 5 right-hand sides whatever n is) plus the exact gravity
coupling between links, a semiseparable matrix solved by Woodbury and an O(n)
sweep (:func:`_solve`). Leaving that coupling out made long chains (n = 64: the
base joint carries ~35 K_b of gravity stiffness) fail Newton and shrink the steps.
The cost per step is linear in n.

Inputs are zero-order-hold knots ``(tu, u, d_u)``. Each implicit stage takes the
exact mean of the held signals over its share of the step ([t, t + gamma h] for
the trapezoid, [t + gamma h, t + h] for BDF2), as the discrete-gradient
integrator does over its steps, so a step may span many small changes of a
1 kHz record. Knots flagged as breakpoints (by default every change of a
sampled input) are never stepped across; a step shortened to land on one does
not shrink the next step's proposal.

numba compiles the kernel when it is installed; without it the same code runs as
plain Python (correct, but ~100x slower).
"""
from __future__ import annotations

import math

import numpy as np

try:  # numba is an optional accelerator
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

from ..geometry import ASIN_KNEE
from .elements import creep, friction, friction_slope, leakage_conductance

S = 5                      # state rows per subsystem
_KNEE_V = float(np.arcsin(ASIN_KNEE))
_KNEE_S = float(1.0 / np.sqrt(1.0 - ASIN_KNEE ** 2))
# TR-BDF2 coefficients
_GAMMA = 2.0 - math.sqrt(2.0)
# a replayed step whose error estimate exceeds this many tolerances ends the replay
_REPLAY_BREAK = 1e3
_D = 0.5 * _GAMMA
_W = math.sqrt(2.0) / 4.0
_E1 = (4.0 * _W - 1.0) / 3.0
_E2 = -1.0 / 3.0
_E3 = 2.0 * _D / 3.0


@njit(cache=True)
def _hermite(th, i, t0, dt, G, off, LPT, DLT):
    u = (th - t0) / dt
    if u <= 0.0:
        return LPT[i, off] + DLT[i, off] * (th - t0), DLT[i, off]
    if u >= G - 1:
        e = off + G - 1
        return LPT[i, e] + DLT[i, e] * (th - t0 - (G - 1) * dt), DLT[i, e]
    k = int(u)
    if k > G - 2:
        k = G - 2
    s = u - k
    s2 = s * s
    s3 = s2 * s
    y0, y1 = LPT[i, off + k], LPT[i, off + k + 1]
    m0, m1 = DLT[i, off + k] * dt, DLT[i, off + k + 1] * dt
    lp = ((2.0 * s3 - 3.0 * s2 + 1.0) * y0 + (s3 - 2.0 * s2 + s) * m0
          + (-2.0 * s3 + 3.0 * s2) * y1 + (s3 - s2) * m1)
    dl = ((6.0 * s2 - 6.0 * s) * y0 + (3.0 * s2 - 4.0 * s + 1.0) * m0
          + (-6.0 * s2 + 6.0 * s) * y1 + (3.0 * s2 - 2.0 * s) * m1) / dt
    return lp, dl


@njit(cache=True)
def curve(th, i, CT, LPT, DLT):
    """l_p = f(theta) and f'(theta) of subsystem i: cubic Hermite on uniform grids.

    CT = [theta_0, dtheta, G, theta_f0, dtheta_f, G_f]: a coarse grid of G knots
    and, near rest where the geometry is singular (a -> 1), a fine grid of G_f
    knots stored after it in the rows of LPT, DLT (n, G + G_f): the tabulated f
    and f'. Linear extrapolation beyond the coarse table.
    """
    G = int(CT[2])
    Gf = int(CT[5])
    if CT[3] < th < CT[3] + (Gf - 1) * CT[4]:
        return _hermite(th, i, CT[3], CT[4], Gf, G, LPT, DLT)
    return _hermite(th, i, CT[0], CT[1], G, 0, LPT, DLT)


@njit(cache=True)
def curve_batch(theta, CT, LPT, DLT, out):
    """out[j, i] = f_i(theta[j, i]) for a (N, n) array of angles."""
    for j in range(theta.shape[0]):
        for i in range(theta.shape[1]):
            out[j, i] = curve(theta[j, i], i, CT, LPT, DLT)[0]


@njit(cache=True)
def rhs(x, U, du, B, E, g_tip, CT, LPT, DLT, out, aux):
    """Right-hand side of the reduced model into ``out`` (5, n).

    ``aux`` (5, n) receives the node voltage, the capacitor voltage, the input
    gain ga, l_p and the capacitance C of every subsystem (Q = C V_C).
    """
    n = x.shape[1]
    Cr, Rr, Rleak, Kc, tauc = E[0], E[1], E[2], E[3], E[4]
    Fc, ws, mL = E[5], E[6], E[7]
    G = leakage_conductance(Rleak)
    # gravity torque on joint i: sum over links j >= i of grav_j sin(phi_j), phi_j absolute
    acc = 0.0
    for i in range(n):
        acc += x[0, i]
        out[4, i] = acc                      # absolute angle, scratch in out[4]
    acc = 0.0
    for i in range(n - 1, -1, -1):
        s = math.sin(out[4, i])
        acc += (B[16, i] + mL * g_tip * B[15, i]) * s
        out[3, i] = acc                      # gravity torque, scratch in out[3]
    for i in range(n):
        th, p, ph, z, qd = x[0, i], x[1, i], x[2, i], x[3, i], x[4, i]
        lp, d = curve(th, i, CT, LPT, DLT)
        Lv, Le, Xh = B[0, i], B[2, i], B[3, i]
        cz, cu, AT, R, rL, L = B[4, i], B[5, i], B[6, i], B[7, i], B[8, i], B[9, i]
        a = (Lv / lp) * math.cos(0.5 * th)
        if abs(a) <= ASIN_KNEE:
            beta_a = 1.0 / math.sqrt(1.0 - a * a)
            beta = math.asin(a)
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
        dC = cz - cu
        le = min(max(le_raw, 0.0), Le)
        # one-sided zipping force at rest (on the curve l_e >= 0 up to round-off)
        if le_raw < Le:
            C_th = dC * A_th / Xh
            C_lp = dC * A_lp / Xh
        else:
            C_th = 0.0
            C_lp = 0.0
        C = cz * le + cu * (Le - le)
        ga = B[13, i] * math.cos(B[14, i] * th)
        iL = ph / L
        Vn = (ga * U - R * iL) / (1.0 + R * G)
        if Cr > 0.0:
            VC = (Vn + qd / Cr) / (1.0 + C / Cr)
            dqd = (Vn - VC) / Rr
        else:
            VC = Vn
            dqd = 0.0
        hv2 = 0.5 * VC * VC
        gth = B[11, i] * th + out[3, i] - hv2 * C_th
        glp = 0.5 * B[10, i] * (lp - B[1, i]) - hv2 * C_lp
        w = p / B[17, i]
        fz, dz = creep(w, z, Kc, tauc)
        dp = -gth - d * glp - B[12, i] * w + du - fz - friction(w, Fc, ws)
        out[0, i] = w
        out[1, i] = dp
        out[2, i] = Vn - rL * iL
        out[3, i] = dz
        out[4, i] = dqd
        aux[0, i] = Vn
        aux[1, i] = VC
        aux[2, i] = ga
        aux[3, i] = lp
        aux[4, i] = C


#: rows of the ``aux`` array of :func:`rhs`
AUX_ROWS = 5


@njit(cache=True)
def observe_batch(X, u, B, E, g_tip, CT, LPT, DLT, out):
    """For every sample j: out[j] = (node voltage, capacitor voltage, ga, l_p) (4, n)
    of state X[j] (5, n) under voltage u[j]."""
    n = X.shape[2]
    f = np.empty((S, n))
    aux = np.empty((AUX_ROWS, n))
    for j in range(X.shape[0]):
        rhs(X[j], u[j], 0.0, B, E, g_tip, CT, LPT, DLT, f, aux)
        for q in range(4):
            for i in range(n):
                out[j, q, i] = aux[q, i]


@njit(cache=True)
def rhs_quasistatic(y, U, du, B, E, g_tip, CT, LPT, DLT, out, aux):
    """The model with the inertia also eliminated (the b/M mode at ~5.7e3 1/s):
    the velocity solves b w + f_friction(w) = tau at once. ``y`` is a (5, n) state
    whose p row is ignored (kept 0); out[1] is 0."""
    n = y.shape[1]
    for i in range(n):
        y[1, i] = 0.0
    rhs(y, U, du, B, E, g_tip, CT, LPT, DLT, out, aux)   # out[1] = tau + d_u - K_c z at w = 0
    Fc, ws, Kc = E[5], E[6], E[3]
    for i in range(n):
        tau = out[1, i]
        b = B[12, i]
        if Fc > 0.0:
            if abs(tau) > Fc:
                w = (tau - math.copysign(Fc, tau)) / b
            else:
                w = tau / (b + Fc / ws)
            for _ in range(30):
                res = b * w + friction(w, Fc, ws) - tau
                step = res / (b + friction_slope(w, Fc, ws))
                w -= step
                if abs(step) <= 1e-13 * (abs(w) + 1e-12):
                    break
        else:
            w = tau / b
        out[0, i] = w
        out[1, i] = 0.0
        if Kc > 0.0:
            out[3, i] += w


@njit(cache=True)
def _rk4_qs(x, u, du, h, B, E, g_tip, CT, LPT, DLT, k1, k2, k3, k4, xt, aux):
    n = x.shape[1]
    rhs_quasistatic(x, u, du, B, E, g_tip, CT, LPT, DLT, k1, aux)
    for r in range(S):
        for i in range(n):
            xt[r, i] = x[r, i] + 0.5 * h * k1[r, i]
    rhs_quasistatic(xt, u, du, B, E, g_tip, CT, LPT, DLT, k2, aux)
    for r in range(S):
        for i in range(n):
            xt[r, i] = x[r, i] + 0.5 * h * k2[r, i]
    rhs_quasistatic(xt, u, du, B, E, g_tip, CT, LPT, DLT, k3, aux)
    for r in range(S):
        for i in range(n):
            xt[r, i] = x[r, i] + h * k3[r, i]
    rhs_quasistatic(xt, u, du, B, E, g_tip, CT, LPT, DLT, k4, aux)
    for r in range(S):
        for i in range(n):
            x[r, i] += h / 6.0 * (k1[r, i] + 2.0 * k2[r, i] + 2.0 * k3[r, i] + k4[r, i])


@njit(cache=True)
def quasistatic_run(u_native, k, dt, fine_intervals, B, E, g_tip, CT, LPT, DLT, x0, X):
    """Fixed-step RK4 of :func:`rhs_quasistatic` on a grid of step dt = k native samples.

    ``u_native`` holds k (N-1) zero-order-hold voltage samples; X (N, 5, n) receives
    the states at the grid points. An interval with a constant input is one RK4 step;
    an interval in which the input changes, and the ``fine_intervals`` after it, are
    stepped at the native rate. Fixed steps make the result smooth in the parameters
    (finite-difference Jacobians of fits).
    """
    N = X.shape[0]
    n = x0.shape[1]
    x = x0.copy()
    for r in range(S):
        for i in range(n):
            X[0, r, i] = x[r, i]
    k1 = np.empty((S, n))
    k2 = np.empty((S, n))
    k3 = np.empty((S, n))
    k4 = np.empty((S, n))
    xt = np.empty((S, n))
    aux = np.empty((AUX_ROWS, n))
    h = dt / k
    fine = 0
    prev = u_native[0]
    for j in range(N - 1):
        base = j * k
        changed = False
        for s in range(k):
            if u_native[base + s] != prev:
                changed = True
            prev = u_native[base + s]
        if changed:
            fine = fine_intervals + 1
        if fine > 0:
            for s in range(k):
                _rk4_qs(x, u_native[base + s], 0.0, h, B, E, g_tip, CT, LPT, DLT, k1, k2, k3,
                        k4, xt, aux)
            fine -= 1
        else:
            _rk4_qs(x, u_native[base], 0.0, dt, B, E, g_tip, CT, LPT, DLT, k1, k2, k3, k4, xt,
                    aux)
        for r in range(S):
            for i in range(n):
                X[j + 1, r, i] = x[r, i]


@njit(cache=True)
def tip(theta_row, link):
    """h = sum_k l_k sin(phi_k), phi_k = theta_1 + ... + theta_k."""
    acc = 0.0
    h = 0.0
    for i in range(theta_row.shape[0]):
        acc += theta_row[i]
        h += link[i] * math.sin(acc)
    return h


@njit(cache=True)
def _input_index(tu, t, left):
    """Index of the knot holding at t: the last knot < t (left) or <= t (right)."""
    lo, hi = 0, tu.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if (tu[mid] < t) if left else (tu[mid] <= t):
            lo = mid + 1
        else:
            hi = mid
    return max(lo - 1, 0)


@njit(cache=True)
def _zoh_integral(tu, uu, cum, t):
    """Integral of the zero-order-hold signal from tu[0] to t."""
    if t <= tu[0]:
        return uu[0] * (t - tu[0])
    k = _input_index(tu, t, False)
    return cum[k] + uu[k] * (t - tu[k])


@njit(cache=True)
def _zoh_mean(tu, uu, cum, a, b):
    """Mean of the zero-order-hold signal over [a, b] (its value at a if b <= a)."""
    if b <= a:
        return uu[_input_index(tu, a, False)]
    return (_zoh_integral(tu, uu, cum, b) - _zoh_integral(tu, uu, cum, a)) / (b - a)


@njit(cache=True)
def _jacobian(x, f0, U, du, B, E, g_tip, CT, LPT, DLT, scale, J, xp, fp, aux, GR):
    """Block-diagonal finite-difference Jacobian J (n, 5, 5), one row of all blocks at once,
    without the gravity coupling between links, whose coefficients
    c_j = (grav_j + m_L g l_j) cos(phi_j) go to GR[0] (see :func:`_solve`).

    ``f0`` is scratch: the base f(x) is evaluated here, never taken from a stage
    (a stage derivative (z - psi) / (h d) differs from f(z) by the Newton residual,
    which divided by the tiny increments of p would make J garbage).
    """
    n = x.shape[1]
    rhs(x, U, du, B, E, g_tip, CT, LPT, DLT, f0, aux)
    for r in range(S):
        for i in range(n):
            for q in range(S):
                xp[q, i] = x[q, i]
        for i in range(n):
            xp[r, i] = x[r, i] + 1.5e-8 * max(abs(x[r, i]), scale[r])
        rhs(xp, U, du, B, E, g_tip, CT, LPT, DLT, fp, aux)
        for i in range(n):
            eps = xp[r, i] - x[r, i]
            for q in range(S):
                J[i, q, r] = (fp[q, i] - f0[q, i]) / eps
        if r == 0:
            # The theta column saw every link's gravity at once: the p row of block i
            # holds sum_k G_ik eps_k / eps_i, G_ik = -sum_{j >= max(i,k)} c_j. Remove it
            # all (the exact coupling, diagonal included, enters through _solve).
            acc = 0.0
            for j in range(n):
                acc += x[0, j]
                GR[0, j] = (B[16, j] + E[7] * g_tip * B[15, j]) * math.cos(acc)
                GR[2, j] = xp[0, j] - x[0, j]          # eps_j (scratch)
            cum = 0.0
            for j in range(n):
                cum += GR[2, j]
                GR[3, j] = GR[0, j] * cum              # c_j * sum_{k <= j} eps_k
            tail = 0.0
            for i in range(n - 1, -1, -1):
                tail += GR[3, i]
                J[i, 1, 0] += tail / GR[2, i]


@njit(cache=True)
def _factor(J, hd, LU, piv, GR):
    """LU (partial pivoting) of every block of I - hd J, and the O(n) factorisation of
    the gravity coupling (see :func:`_solve`) into GR."""
    _factor_blocks(J, hd, LU, piv)
    n = J.shape[0]
    e = np.zeros(S)
    beta = 0.0
    for i in range(n):
        for a in range(S):
            e[a] = 0.0
        e[1] = 1.0
        _lu_solve(LU, piv, i, e)
        for a in range(S):
            GR[5 + a, i] = e[a]                    # g_i = D_i^-1 e_p
        gam = e[0]
        hc = hd * GR[0, i]
        GR[1, i] = hc
        den = 1.0 + hc * (gam + beta)               # the sweep's pivots (b-independent)
        GR[4, i] = den
        GR[2, i] = gam
        beta = (beta + gam) / den


@njit(cache=True)
def _factor_blocks(J, hd, LU, piv):
    """LU (partial pivoting) of every block of I - hd J."""
    n = J.shape[0]
    for i in range(n):
        for a in range(S):
            for b in range(S):
                LU[i, a, b] = (1.0 if a == b else 0.0) - hd * J[i, a, b]
        for k in range(S):
            pk = k
            big = abs(LU[i, k, k])
            for a in range(k + 1, S):
                if abs(LU[i, a, k]) > big:
                    big = abs(LU[i, a, k])
                    pk = a
            piv[i, k] = pk
            if pk != k:
                for b in range(S):
                    tmp = LU[i, k, b]
                    LU[i, k, b] = LU[i, pk, b]
                    LU[i, pk, b] = tmp
            if LU[i, k, k] == 0.0:
                LU[i, k, k] = 1e-300
            for a in range(k + 1, S):
                LU[i, a, k] /= LU[i, k, k]
                for b in range(k + 1, S):
                    LU[i, a, b] -= LU[i, a, k] * LU[i, k, b]


@njit(cache=True)
def _lu_solve(LU, piv, i, y):
    """In place: y (5,) <- D_i^-1 y with the LU factors of block i."""
    for k in range(S):
        pk = piv[i, k]
        if pk != k:
            tmp = y[k]
            y[k] = y[pk]
            y[pk] = tmp
    for a in range(1, S):
        for b in range(a):
            y[a] -= LU[i, a, b] * y[b]
    for a in range(S - 1, -1, -1):
        for b in range(a + 1, S):
            y[a] -= LU[i, a, b] * y[b]
        y[a] /= LU[i, a, a]


@njit(cache=True)
def _solve(LU, piv, v, GR):
    """In place: v (5, n) <- W^-1 v, W = D + hd P A diag(c) A^T P^T.

    D is the block-diagonal part (I - hd J_blocks), and the second term the gravity
    coupling: dp_i'/dtheta_k = -sum_{j >= max(i,k)} c_j, i.e. -A diag(c) A^T with
    A_ij = [i <= j]. By Woodbury, W^-1 = D^-1 - D^-1 U K^-1 C V D^-1 with U = P A,
    V = A^T P^T, C = hd diag(c) and K = I + C V D^-1 U, K_mj = delta_mj
    + hd c_m Gamma(min(m, j)), Gamma(m) = sum_{k <= m} gamma_k, gamma_k the theta
    entry of g_k = D_k^-1 e_p. K t = b is solved in O(n) by a forward-backward
    sweep over R_m = sum_{k <= m} gamma_k S_k, S_m = sum_{j >= m} t_j; and
    D^-1 U t = g_i S_i per block. So the exact Newton step costs O(n).
    """
    _solve_blocks(LU, piv, v)                       # x = D^-1 v
    n = LU.shape[0]
    # b_m = hd c_m (V x)_m, (V x)_m = sum_{k <= m} x_theta,k; forward sweep for alpha
    s = 0.0
    alpha = 0.0
    beta = 0.0
    bvec = np.empty(n)
    apv = np.empty(n)
    for m in range(n):
        s += v[0, m]
        b = GR[1, m] * s
        bvec[m] = b
        den = GR[4, m]
        apv[m] = alpha                              # alpha_{m-1}
        gam = GR[2, m]
        alpha = alpha + (beta + gam) * (b - GR[1, m] * alpha) / den
        beta = (beta + gam) / den
    # backward sweep: S_m = (S_{m+1} + b_m - hd c_m alpha_{m-1}) / den_m; y_i = g_i S_i
    Snext = 0.0
    for m in range(n - 1, -1, -1):
        Sm = (Snext + bvec[m] - GR[1, m] * apv[m]) / GR[4, m]
        for a in range(S):
            v[a, m] -= GR[5 + a, m] * Sm
        Snext = Sm


@njit(cache=True)
def _solve_blocks(LU, piv, v):
    """In place: v (5, n) <- blockwise (I - hd J)^-1 v."""
    y = np.empty(S)
    for i in range(LU.shape[0]):
        for a in range(S):
            y[a] = v[a, i]
        _lu_solve(LU, piv, i, y)
        for a in range(S):
            v[a, i] = y[a]


@njit(cache=True)
def _wnorm(v, x, atol, rtol):
    """Max over entries of |v| / (atol_row + rtol |x|)."""
    m = 0.0
    for r in range(v.shape[0]):
        for i in range(v.shape[1]):
            q = abs(v[r, i]) / (atol[r] + rtol * abs(x[r, i]))
            if q > m:
                m = q
    return m


@njit(cache=True)
def _newton(z, psi, hd, U, du, B, E, g_tip, CT, LPT, DLT, LU, piv, atol, rtol, f, r, aux,
            eta0, GR):
    """Solve z = psi + hd f(z) in place (z holds the predictor).

    Returns (converged, iterations, eta): eta is the last contraction estimate.
    """
    n = z.shape[1]
    dn_prev = 0.0
    eta = eta0
    for it in range(10):
        rhs(z, U, du, B, E, g_tip, CT, LPT, DLT, f, aux)
        for q in range(S):
            for i in range(n):
                r[q, i] = psi[q, i] + hd * f[q, i] - z[q, i]
        _solve(LU, piv, r, GR)
        for q in range(S):
            for i in range(n):
                z[q, i] += r[q, i]
        dn = _wnorm(r, z, atol, rtol)
        if it > 0:
            rate = dn / dn_prev if dn_prev > 0 else 0.0
            if rate >= 1.5 or (it >= 4 and rate >= 0.9):
                return False, it + 1, 1.0
            eta = rate / (1.0 - rate)
        # first correction: converged only if already tiny (a stale contraction
        # estimate from an earlier stage must not accept an unconverged stage)
        if (it > 0 and eta * dn <= 0.05) or dn <= 0.01:
            return True, it + 1, max(eta, 1e-3)
        dn_prev = dn
    return False, 10, 1.0


@njit(cache=True)
def integrate(t_out, tu, uu, duu, brk, x0, B, E, g_tip, CT, LPT, DLT, rtol, atol, scale, h_init,
              h_max, restart_v, rejac_v, max_attempts, max_failures, steps_in, steps_out,
              X_out, stats):
    """Integrate from ``x0`` at ``t_out[0]``; states at every ``t_out`` into X_out (N, 5, n).

    Parameters
    ----------
    tu, uu, duu : (K,) arrays
        Zero-order-hold knots: the voltage uu[k] (V, incl. any d_a) and torque
        duu[k] (N*m) hold on [tu[k], tu[k+1]); before tu[0] the first values hold.
    brk : (K,) bool
        Knots that must not be stepped across (jumps).
    rtol, atol : float, (5,) array
        Tolerances of the local error (max norm) per state row.
    scale : (5,) array
        Typical magnitude of each row (finite-difference increments).
    CT, LPT, DLT : arrays
        The invariant-curve table (see :func:`curve`).
    h_init, h_max : float
        First step (also after a breakpoint whose voltage jump exceeds
        ``restart_v``) and largest step, s.
    restart_v : float
        A breakpoint whose voltage jump exceeds this (V) starts a new initial
        layer: the step restarts from ``h_init``. Smaller jumps keep the step
        size proposed before the step was shortened to land on the breakpoint.
    rejac_v : float
        A breakpoint whose voltage jump exceeds this (V) refreshes the Jacobian.
    max_attempts, max_failures : int
        Budgets of step attempts (accepted, rejected and failed) and of Newton
        failures. Spent, the run stops (returns False) instead of crawling: at a
        kink of the model's right-hand side Newton can fail at every step size
        above 1e-14 s (seen after a replay broke off in a diagnosis fit).
    steps_in : (M,) array
        If M > 0, replay these step end times (from ``steps_out`` of an earlier
        run) without error control: a smooth function of the parameters near
        that run, for finite-difference Jacobians. A Newton failure ends the
        replay (adaptive from there on).
    steps_out : (C,) array
        Receives the end times of the accepted steps (as many as fit; their
        count is ``stats[7]``, -1 if they did not fit).
    stats : (9,) float array
        Out: [next step size, accepted, rejected, Newton failures, Jacobians,
        right-hand sides, time reached, steps stored (above), why it stopped early
        (1 step size underflow, 2 a budget spent)]. ``stats[0] > 0`` on entry is used
        as the first step.

    Returns
    -------
    ok : bool
        False if the step size fell below 1e-14 s or the attempts ran out
        (``stats[8]`` says which; X_out is incomplete).
    """
    n = x0.shape[1]
    N = t_out.shape[0]
    K = tu.shape[0]
    x = x0.copy()
    xn = np.empty((S, n))
    k1 = np.empty((S, n))
    k2 = np.empty((S, n))
    k3 = np.empty((S, n))
    psi = np.empty((S, n))
    f = np.empty((S, n))
    r = np.empty((S, n))
    err = np.empty((S, n))
    aux = np.empty((AUX_ROWS, n))
    J = np.empty((n, S, S))
    LU = np.empty((n, S, S))
    piv = np.empty((n, S), dtype=np.int64)
    GR = np.zeros((5 + S, n))
    xp = np.empty((S, n))
    fp = np.empty((S, n))
    for q in range(S):
        for i in range(n):
            X_out[0, q, i] = x[q, i]
    t = t_out[0]
    t_end = t_out[N - 1]
    j_out = 1
    # next breakpoint strictly after t
    kb = 0
    while kb < K and (not brk[kb] or tu[kb] <= t):
        kb += 1
    h = stats[0] if stats[0] > 0 else h_init
    need_k1 = True
    need_jac = True
    h_fact = -1.0
    grow_cap = 4.0
    eta = 1.0
    n_acc = 0
    n_rej = 0
    n_fail = 0
    n_jac = 0
    n_rhs = 0
    cu = np.zeros(K)
    cdu = np.zeros(K)
    for q in range(1, K):
        cu[q] = cu[q - 1] + uu[q - 1] * (tu[q] - tu[q - 1])
        cdu[q] = cdu[q - 1] + duu[q - 1] * (tu[q] - tu[q - 1])
    u_k1 = np.nan
    du_k1 = np.nan
    replay = steps_in.shape[0] > 0
    h_free = h_max
    k_in = 0
    n_out = 0
    C_out = steps_out.shape[0]
    while j_out < N:
        t_stop = t_end
        if kb < K and tu[kb] < t_stop:
            t_stop = tu[kb]
        if replay and k_in >= steps_in.shape[0]:
            replay = False
        if replay:
            hh = steps_in[k_in] - t
        else:
            hh = min(h, h_max)
            h_free = hh
            if t + hh >= t_stop - 1e-12 * max(1.0, abs(t_stop)):
                hh = t_stop - t
        if hh < 1e-14 or n_acc + n_rej + n_fail >= max_attempts or n_fail >= max_failures:
            stats[0] = h
            stats[1] = n_acc
            stats[2] = n_rej
            stats[3] = n_fail
            stats[6] = t
            stats[8] = 1.0 if hh < 1e-14 else 2.0
            return False
        # inputs of the stages: exact means of the held signals over
        # [t, t + gamma h] (trapezoid) and [t + gamma h, t + h] (BDF2)
        u2 = _zoh_mean(tu, uu, cu, t, t + _GAMMA * hh)
        du2 = _zoh_mean(tu, duu, cdu, t, t + _GAMMA * hh)
        u3 = _zoh_mean(tu, uu, cu, t + _GAMMA * hh, t + hh)
        du3 = _zoh_mean(tu, duu, cdu, t + _GAMMA * hh, t + hh)
        if need_k1 or u2 != u_k1 or du2 != du_k1:
            rhs(x, u2, du2, B, E, g_tip, CT, LPT, DLT, k1, aux)
            u_k1 = u2
            du_k1 = du2
            n_rhs += 1
            need_k1 = False
        if need_jac:
            _jacobian(x, r, u2, du2, B, E, g_tip, CT, LPT, DLT, scale, J, xp, fp, aux, GR)
            n_jac += 1
            n_rhs += S + 1
            need_jac = False
            h_fact = -1.0
        if hh != h_fact:
            _factor(J, _D * hh, LU, piv, GR)
            h_fact = hh
        # stage 2: trapezoid to t + gamma h
        for q in range(S):
            for i in range(n):
                psi[q, i] = x[q, i] + _D * hh * k1[q, i]
                xn[q, i] = x[q, i] + _GAMMA * hh * k1[q, i]
        ok, its, eta = _newton(xn, psi, _D * hh, u2, du2, B, E, g_tip, CT, LPT, DLT, LU,
                               piv, atol, rtol, f, r, aux, eta, GR)
        n_rhs += its
        if ok:
            for q in range(S):
                for i in range(n):
                    k2[q, i] = (xn[q, i] - psi[q, i]) / (_D * hh)
            # stage 3: BDF2 to t + h
            for q in range(S):
                for i in range(n):
                    psi[q, i] = x[q, i] + _W * hh * (k1[q, i] + k2[q, i])
                    xn[q, i] = x[q, i] + hh * (k1[q, i] + (k2[q, i] - k1[q, i]) / (2.0 * _GAMMA))
            ok, its, eta = _newton(xn, psi, _D * hh, u3, du3, B, E, g_tip, CT, LPT, DLT,
                                   LU, piv, atol, rtol, f, r, aux, eta, GR)
            n_rhs += its
        if not ok:
            n_fail += 1
            replay = False
            h = 0.25 * hh
            need_jac = True
            grow_cap = 1.0
            continue
        for q in range(S):
            for i in range(n):
                k3[q, i] = (xn[q, i] - psi[q, i]) / (_D * hh)
        for q in range(S):
            for i in range(n):
                err[q, i] = hh * (_E1 * k1[q, i] + _E2 * k2[q, i] + _E3 * k3[q, i])
        _solve(LU, piv, err, GR)
        en = _wnorm(err, xn, atol, rtol)
        fac = 0.9 * (1.0 / max(en, 1e-10)) ** (1.0 / 3.0)
        if replay and en > _REPLAY_BREAK:
            # the replayed step is far outside the tolerance (the parameters moved too
            # far from the run that chose the steps): accepting it without error
            # control can carry the state where Newton fails at every step size
            replay = False
        if en > 1.0 and not replay:
            n_rej += 1
            h = hh * max(0.2, fac)
            grow_cap = 1.0                 # no growth right after a rejection
            if eta > 0.3:
                need_jac = True
            continue
        # accepted: dense output on (t, t + hh]
        t_new = t + hh
        while j_out < N and t_out[j_out] <= t_new + 1e-12 * max(1.0, abs(t_new)):
            s = (t_out[j_out] - t) / hh
            s2 = s * s
            s3 = s2 * s
            h00 = 2.0 * s3 - 3.0 * s2 + 1.0
            h10 = s3 - 2.0 * s2 + s
            h01 = -2.0 * s3 + 3.0 * s2
            h11 = s3 - s2
            for q in range(S):
                for i in range(n):
                    X_out[j_out, q, i] = (h00 * x[q, i] + h10 * hh * k1[q, i]
                                          + h01 * xn[q, i] + h11 * hh * k3[q, i])
            j_out += 1
        for q in range(S):
            for i in range(n):
                x[q, i] = xn[q, i]
                k1[q, i] = k3[q, i]
        u_k1 = u3
        du_k1 = du3
        t = t_new
        n_acc += 1
        if replay:
            k_in += 1
        if n_out < C_out:
            steps_out[n_out] = t
            n_out += 1
        else:
            n_out = C_out + 1
        h = hh * min(grow_cap, max(0.2, fac))
        if not replay and hh < h_free:
            h = max(h, h_free)             # shortened to land on a knot or the end
        grow_cap = min(4.0, grow_cap * 1.5)
        if eta > 0.5:
            need_jac = True
        if kb < K and t >= tu[kb] - 1e-12 * max(1.0, abs(tu[kb])):
            t = tu[kb] if abs(t - tu[kb]) < 1e-9 else t
            while kb < K and (not brk[kb] or tu[kb] <= t + 1e-12 * max(1.0, abs(t))):
                kb += 1
            need_k1 = True
            # a big jump starts a new initial layer (the b/M mode): restart small
            ki = _input_index(tu, t, False)
            jump = abs(uu[ki] - uu[max(ki - 1, 0)])
            if jump > rejac_v or duu[ki] != duu[max(ki - 1, 0)]:
                need_jac = True
            if jump > restart_v:
                h = min(h, h_init)
    stats[0] = h
    stats[1] = n_acc
    stats[2] = n_rej
    stats[3] = n_fail
    stats[4] = n_jac
    stats[5] = n_rhs
    stats[6] = t
    stats[7] = n_out if n_out <= C_out else -1
    return True
