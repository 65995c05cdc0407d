"""Open-loop step responses at three voltages across the working range.

Writes docs/figures/open_loop_steps.png: the tip h(t), the applied voltage U, the
capacitor voltage Q/C of link 1 and the drift (inductor current phi/L), for steps to
3, 6 and 9 kV from rest (default reading of the table).

    .venv/bin/python docs/figures/open_loop_steps.py [--duration 20]
"""
import argparse
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, simulate


def run(model, U, T):
    """Fine steps through the fast transient, coarser through the drift."""
    a = simulate(model, np.linspace(0.0, 0.5, 251), U, dt_s=1e-3, energy=False)
    b = simulate(model, np.linspace(0.5, T, int(T * 20) + 1), U, x0=a.x[-1], dt_s=5e-3,
                 energy=False)
    t = np.concatenate([a.t_s, b.t_s[1:]])
    x = np.concatenate([a.x, b.x[1:]])
    return t, x


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".png")))
    a = ap.parse_args()
    model = HaselModel(HaselParameters.default(n=4))
    es = EquilibriumSolver(model)
    sl = model.layout.slices
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for U, c in ((3e3, "C0"), (6e3, "C1"), (9e3, "C2")):
        t, x = run(model, U, a.duration)
        tip = model.geometry.tip_batch(x[:, sl["theta"]])
        C = np.array([model.geometry.capacitance(xx[sl["theta"]], xx[sl["l_p"]])[0] for xx in x])
        h_inf = es.at_voltage(U).tip_m
        ax[0].plot(t, tip * 100, c, label=f"U = {U / 1e3:.0f} kV")
        ax[0].axhline(h_inf * 100, color=c, ls=":", lw=0.8)
        ax[1].plot(t, np.full_like(t, U) / 1e3, c)
        ax[2].plot(t, x[:, sl["Q"]][:, 0] / C / 1e3, c)
        ax[3].plot(t, x[:, sl["phi"]][:, 0] / model.params.L[0], c)
        print(f"U = {U:6.0f} V: peak h = {tip.max() * 100:.3f} cm at t = {t[np.argmax(tip)]:.2f} s, "
              f"h({a.duration:g} s) = {tip[-1] * 100:.3f} cm, steady {h_inf * 100:.3f} cm")
    ax[0].set_ylabel("tip h (cm)")
    ax[0].legend()
    ax[0].set_title("Open-loop steps from rest (dotted: steady state); drift tau = L/(R + r_L) = 5 s")
    ax[1].set_ylabel("U (kV)")
    ax[2].set_ylabel("Q/C link 1 (kV)")
    ax[3].set_ylabel("drift i_L = phi/L (A)")
    ax[3].set_xlabel("t (s)")
    for axx in ax:
        axx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
