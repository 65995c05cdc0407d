"""Markdown report with PNG plots of a diagnosis (see :func:`hasel_diagnosis.diagnose.run`)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .experiments import write_signal
from .residuals import describe_structure, plot_diagnostics, public, whiteness_sentence


def _spans(mask):
    """(start, end) index pairs of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(int)))
    return list(zip(d[::2], d[1::2], strict=True))


def _compare_plot(out, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d, base = out["data"], out["baseline"]
    s = out["summary"]
    best = s["compared_candidate"]
    fig, ax = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    ax[0].plot(d.t_fit, d.y_fit * 1e3, "k", lw=0.7, label="measured")
    ax[0].plot(d.t_fit, base.y_sim * 1e3, lw=0.9,
               label=f"baseline ({base.fit_validation_pct:.2f} % val.)")
    if best:
        r = out["results"][best]
        ax[0].plot(d.t_fit, r.y_sim * 1e3, lw=0.9, label=f"+ {best} ({r.fit_validation_pct:.2f} % val.)")
    ax[0].axvspan(d.t_fit[d.val][0], d.t_fit[-1], color="0.92", label="validation")
    # samples scored by neither part (invalid samples, gaps, excluded windows) are marked
    excluded = ~(d.est | d.val)
    for k, (a, b) in enumerate(_spans(excluded)):
        t1 = d.t_fit[min(b, d.t_fit.size - 1)]
        for axis in ax:
            axis.axvspan(d.t_fit[a], t1, color="tab:red", alpha=0.15,
                         label="not scored (invalid / gap / excluded)" if k == 0 and axis is ax[0]
                         else None)
    ax[0].set(ylabel="tip [mm]", title=f"{int(excluded.sum())} of {excluded.size} fit samples "
              "not scored" if excluded.any() else "every fit sample scored")
    ax[0].legend(fontsize=8)
    u = np.append(d.u_native[::d.k], d.u_native[-1])[: d.t_fit.size]
    ax[1].plot(d.t_fit, u / 1e3, lw=0.8)
    ax[1].set(xlabel="t [s]", ylabel="U [kV]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_json(out: dict, json_path) -> Path:
    """The JSON summary alone (with the diagnostics before and after, without arrays)."""
    summ = dict(out["summary"])
    summ["diagnostics_before"] = public(out["diag_before"])
    summ["diagnostics_after"] = public(out["diag_after"])
    p = Path(json_path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(summ, indent=1, default=float))
    return p


def write_report(out: dict, report_dir, json_path=None) -> Path:
    """Write report.md + PNGs into report_dir (and the JSON summary)."""
    rd = Path(report_dir)
    rd.mkdir(parents=True, exist_ok=True)
    s = out["summary"]
    d = out["data"]
    tv = d.t_fit[d.val]
    _compare_plot(out, rd / "compare.png")
    plot_diagnostics(out["diag_before"], tv, out["u_val"], rd / "residual_before.png", "baseline")
    if s["compared_candidate"]:
        plot_diagnostics(out["diag_after"], tv, out["u_val"], rd / "residual_after.png",
                         f"+ {s['compared_candidate']}")
    db, da = out["diag_before"], out["diag_after"]
    best = s["compared_candidate"]
    lines = [f"# Discrepancy diagnosis: {d.record.name}", "", f"**{s['verdict']}**", "",
             f"- baseline: start {s['baseline']['start']}, "
             f"{'refitted on the estimation part' if s['baseline']['refitted'] else 'not refitted'}"
             f" (first fit {s['fit_first_baseline_pct']:.2f} % on validation, best baseline "
             f"{s['fit_baseline_pct']:.2f} %)",
             f"- validation fit: baseline {s['fit_baseline_pct']:.2f} %, "
             + (f"with {s['cause']} {s['fit_extended_pct']:.2f} % (gain {s['gain_pct_points']:.2f} pp)"
                if s["cause"] else
                f"no cause named (best candidate {best}: {s['best_candidate_gain_pct_points']:+.2f} pp)"),
             f"- baseline residual: {whiteness_sentence(db)}"]
    if best:
        lines += [f"- residual after {best}: {whiteness_sentence(da)}"
                  + ("; **a misfit remains**" if s["misfit_remains"] else ""),
                  f"- share of the baseline's structured residual power removed by {best}: "
                  f"{100 * (s['structure_removed'] or 0):.0f} %"]
    else:
        lines.append("- candidates not fitted: the baseline's residual is white, so no cause "
                     "could be named (rule 1 of `hasel_diagnosis.rank`)")
    lines += [
             f"- sensor noise (from raw samples): {s['noise_rms_m'] * 1e6:.1f} µm RMS; noise-floor "
             f"fit {s['noise_floor_fit_pct']:.2f} %",
             f"- baseline residual: {describe_structure(db)}"]
    if best:
        lines.append(f"- after the best candidate ({best}): {describe_structure(da)}")
    lines += ["", "![measured vs baseline vs extended](compare.png)", ""]
    ex = s.get("experiment")
    if ex:
        f = write_signal(rd / f"{ex['name']}.csv", ex["name"],
                         why=f"separate {ex['separates'][0]} from {ex['separates'][1]}")
        s["experiment"]["file"] = str(f)
        lines += ["## Experiment to separate the close candidates", "",
                  f"{ex['separates'][0]} and {ex['separates'][1]} cannot be told apart on this "
                  f"record. Play [{f.name}]({f.name}) ({ex['what']}) on the rig or the sim "
                  "(format: `hasel_diagnosis.experiments`; `load_signal()` gives a `t -> V` "
                  f"profile for the open-loop player) and diagnose that record: {ex['how']}.", ""]
    lines += ["## Candidates (best first)", "",
              "| candidate | val. fit % | gain pp | residual power removed | dAIC | dBIC | parameters |",
              "|---|---|---|---|---|---|---|"]
    for nme in s["ranking"]:
        c = s["candidates"][nme]
        ps = ", ".join(f"{k}={v:.3g}" for k, v in c["params"].items() if k.startswith(nme))
        lines.append(f"| {nme} | {c['fit_validation_pct']:.2f} | {c['gain_pct_points']:.2f} | "
                     f"{100 * c['power_reduction']:.0f} % | {c['delta_aic']:.0f} | "
                     f"{c['delta_bic']:.0f} | {ps} |")
    lines += ["", "Thresholds: see `hasel_diagnosis.rank` and docs/diagnosis.md.", "",
              "## Residual diagnostics: baseline", "", "![before](residual_before.png)", "",
              "```json", json.dumps(public(db), indent=1, default=float)[:6000], "```", "",
              f"## Residual diagnostics: after the best candidate ({best})", "",
              "![after](residual_after.png)" if best else
              "Left out: no candidate was fitted (the baseline's residual is white).", ""]
    (rd / "report.md").write_text("\n".join(lines))
    if json_path:
        write_json(out, json_path)
    return rd / "report.md"
