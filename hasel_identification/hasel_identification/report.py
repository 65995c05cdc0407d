"""The identification report: markdown summary and compare plots (measured vs simulated)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .fit import FitResult


def compare_plot(replay_result, path, title: str = "") -> Path:
    """A MATLAB ``compare``-style plot: measured and simulated tip, fit % in the legend,
    with the input voltage below. Warm-up (unscored) samples are shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = replay_result.dataset
    t = ds.t_s
    fig, (ax, axu) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.2]})
    ax.plot(t, 1e3 * ds.tip_m, color="0.55", lw=0.8, label="measured")
    ax.plot(t, 1e3 * replay_result.tip_sim_m, color="tab:blue", lw=1.3,
            label=f"model: fit {replay_result.fit_pct:.2f} %")
    if ds.score_from_s is not None:
        for a in (ax, axu):
            a.axvspan(t[0], ds.score_from_s, color="0.9", zorder=0)
        ax.text(t[0], ax.get_ylim()[1], " warm-up (not scored)", va="top", fontsize=8, color="0.4")
    ax.set_ylabel("tip (mm)")
    ax.set_title(title or f"{ds.name} ({ds.role})")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    axu.plot(t, 1e-3 * ds.voltage_v, color="tab:red", lw=0.8)
    axu.set_ylabel("U (kV)")
    axu.set_xlabel("time (s)")
    axu.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _fmt(x):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.5g}"


def write_report(result: FitResult, folder) -> Path:
    """Write ``report.md`` and one ``compare_<k>.png`` per dataset into ``folder``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# HASEL identification report", ""]
    lines += [f"- method: least_squares '{result.method}', {result.nfev} residual evaluations, "
              f"{result.n_simulations} simulations ({result.parallel})",
              f"- simulation step dt = {result.dt_s * 1e3:g} ms, {result.sim_seconds_per_run:.3g} s per "
              f"simulation, total wall time {result.wall_s:.3g} s",
              f"- converged: {result.success} ({result.message})",
              f"- residual std: {result.residual_std_m * 1e6:.4g} µm over {result.n_residuals} samples",
              f"- condition number (unit-norm Jacobian columns): {_fmt(result.condition_number)}", ""]
    if result.failures:
        lines += [f"- {len(result.failures)} simulation(s) failed during the search (penalised), "
                  f"first: `{result.failures[0]}`", ""]
    lines += ["## Parameters", "", "| name | initial | estimate | std error | rel. std error |",
              "|---|---|---|---|---|"]
    for n in result.free:
        rel = result.rel_std_errors[n]
        lines.append(f"| {n} | {_fmt(result.initial[n])} | {_fmt(result.values[n])} | "
                     f"{_fmt(result.std_errors[n])} | {_fmt(100 * rel)} % |")
    lines += ["", "## Correlations", ""]
    lines.append("| | " + " | ".join(result.free) + " |")
    lines.append("|---" * (len(result.free) + 1) + "|")
    for i, n in enumerate(result.free):
        row = " | ".join("n/a" if not np.isfinite(v) else f"{v:+.3f}" for v in result.correlation[i])
        lines.append(f"| {n} | {row} |")
    if result.correlated_pairs:
        lines += ["", "Strongly correlated pairs (the data hardly tell them apart):", ""]
        lines += [f"- {a} / {b}: {r:+.3f}" for a, b, r in result.correlated_pairs]
    if result.identifiability:
        lines += ["", "## What the record determines", ""]
        lines += [f"- {x}" for x in result.identifiability_text()]
    lines += ["", "## Data", ""]
    lines += [f"- {name}: {rep.dataset.hygiene_text()}" for name, rep in result.replays.items()]
    lines += ["", "## Fit (NRMSE, %)", "",
              "| dataset | role | fit % | RMSE (µm) | plot |", "|---|---|---|---|---|"]
    for k, (name, rep) in enumerate(result.replays.items()):
        png = f"compare_{k}.png"
        compare_plot(rep, out / png)
        lines.append(f"| {name} | {rep.dataset.role} | {rep.fit_pct:.2f} | {rep.rmse_m * 1e6:.4g} | "
                     f"[{png}]({png}) |")
    lines += ["", "Fit % = 100 (1 - ||y - ŷ|| / ||y - mean(y)||) over the scored samples.", ""]
    for k, name in enumerate(result.replays):
        lines += [f"![{name}](compare_{k}.png)", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
