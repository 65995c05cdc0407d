"""Reference solutions with scipy's stiff solvers (Radau/BDF), for tests and benchmarks.

Slow but independent of the fitted discrete-gradient scheme: it integrates the
continuous right-hand side ``HaselModel.rhs`` with error control.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..inputs import as_signal


def state_scale(model) -> np.ndarray:
    """Typical magnitude of every state entry (for absolute tolerances)."""
    p = model.params
    vc = 1e3
    C0 = model.geometry.capacitance(np.zeros(model.n), p.L_p)
    parts = {"theta": np.full(model.n, 0.1), "l_p": 1e-3 * p.L_p, "p": model.M * 1.0,
             "phi": p.L * vc / (p.R + p.r_L), "Q": C0 * vc}
    for e in model.extensions:
        for blk, size in e.blocks(model.n):
            parts[blk] = np.full(size, getattr(e, "scale", {}).get(blk, 1.0))
    return model.layout.join(parts)


def solve_reference(model, t_s, voltage, x0=None, d_u=None, d_a=None, method="Radau",
                    rtol=1e-10, atol_scale=1e-10, max_step=np.inf, breakpoints=()):
    """Integrate with scipy ``solve_ivp`` and return (t_s, x) at the output times.

    Inputs are evaluated pointwise (``Signal.value``). The solver restarts at each
    time in ``breakpoints`` (where an input jumps), so no step straddles a jump.
    """
    u, du, da = as_signal(voltage), as_signal(d_u), as_signal(d_a)
    t = np.asarray(t_s, dtype=float)
    x = model.rest_state() if x0 is None else np.asarray(x0, dtype=float)
    atol = atol_scale * state_scale(model)

    def f(tt, xx):
        return model.rhs(xx, u.value(tt), du.value(tt), da.value(tt))

    cuts = sorted({t[0], t[-1], *[float(b) for b in breakpoints if t[0] < b < t[-1]]})
    X = np.empty((t.size, model.size))
    X[0] = x
    for a, b in zip(cuts[:-1], cuts[1:], strict=False):
        sel = (t > a) & (t <= b)
        t_eval = np.unique(np.append(t[sel], b))
        sol = solve_ivp(f, (a, b), x, method=method, rtol=rtol, atol=atol, max_step=max_step,
                        t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"reference solver failed on [{a}, {b}]: {sol.message}")
        X[sel] = sol.y[:, :np.count_nonzero(sel)].T
        x = sol.y[:, -1]
    return t, X
