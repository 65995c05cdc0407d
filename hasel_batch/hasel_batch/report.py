"""Summary report of a batch: report.md and three plots.

- ``params_by_actuator.png``: each identified parameter of every record, one column per
  actuator (the unit-to-unit scatter), with its standard error where known;
- ``params_over_time.png``: each parameter against the record's date, one line per actuator
  (drift);
- ``causes_by_actuator.png``: how often the diagnosis named each cause (or none) per actuator.

Parameters are the identification's (``id_<name>``) where the batch identified, else the
diagnosis baseline's (``diag_base_<name>``). Duplicates and failed records are left out of
the plots and listed in the report.
"""
from __future__ import annotations

import datetime as _dt
from collections import Counter
from pathlib import Path

PARAMS = ("K_b", "b", "L", "gamma1", "gamma2")


def _param(row, name):
    for key in (f"id_{name}", f"diag_base_{name}"):
        v = row.get(key)
        if v is not None and v != "":
            return float(v), row.get(f"id_{name}_std") if key.startswith("id_") else None
    return None, None


def _fmt(v, spec=".4g"):
    if v is None or v == "":
        return ""
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def write_report(table: list[dict], out_dir) -> Path:
    """Write report.md (and the PNGs) into ``out_dir``; returns the report's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.dates as mdates
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ok = [r for r in table if r.get("status") == "ok"]
    failed = [r for r in table if r.get("status") == "failed"]
    dups = [r for r in table if r.get("status") == "duplicate"]
    actuators = sorted({r.get("actuator") or "?" for r in ok})
    params = [p for p in PARAMS if any(_param(r, p)[0] is not None for r in ok)]
    figs = []
    if ok and params:
        fig, axes = plt.subplots(1, len(params), figsize=(3.0 * len(params), 3.4), squeeze=False)
        for ax, p in zip(axes[0], params, strict=True):
            for j, a in enumerate(actuators):
                pts = [_param(r, p) for r in ok if (r.get("actuator") or "?") == a]
                ys = [v for v, _s in pts if v is not None]
                es = [(s if s not in (None, "") else 0.0) for v, s in pts if v is not None]
                xs = [j + 0.08 * (k - (len(ys) - 1) / 2) for k in range(len(ys))]
                ax.errorbar(xs, ys, yerr=es, fmt="o", ms=4, capsize=2)
            ax.set_xticks(range(len(actuators)), actuators)
            ax.set_title(p)
            ax.set_xlabel("actuator")
        fig.tight_layout()
        fig.savefig(out_dir / "params_by_actuator.png", dpi=110)
        plt.close(fig)
        figs.append(("Parameter scatter per actuator", "params_by_actuator.png"))
        dated = [r for r in ok if r.get("date")]
        if dated:
            fig, axes = plt.subplots(1, len(params), figsize=(3.2 * len(params), 3.4), squeeze=False)
            for ax, p in zip(axes[0], params, strict=True):
                for a in actuators:
                    pts = sorted((_dt.date.fromisoformat(r["date"]), _param(r, p)[0]) for r in dated
                                 if (r.get("actuator") or "?") == a and _param(r, p)[0] is not None)
                    if pts:
                        ax.plot([d for d, _v in pts], [v for _d, v in pts], "o-", ms=4, label=a)
                ax.set_title(p)
                loc = mdates.AutoDateLocator(minticks=2, maxticks=5)
                ax.xaxis.set_major_locator(loc)
                ax.xaxis.set_major_formatter(mdates.ConciseDateFormatter(loc))
            axes[0][0].legend(fontsize=7, title="actuator")
            fig.tight_layout()
            fig.savefig(out_dir / "params_over_time.png", dpi=110)
            plt.close(fig)
            figs.append(("Parameters over time", "params_over_time.png"))
    diagnosed = [r for r in ok if "diag_cause" in r]
    causes_by_act = {a: Counter((r.get("diag_cause") or "none") for r in diagnosed
                                if (r.get("actuator") or "?") == a) for a in actuators}
    if diagnosed:
        causes = sorted({c for cnt in causes_by_act.values() for c in cnt})
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(actuators) + 2), 3.4))
        bottom = [0] * len(actuators)
        for c in causes:
            h = [causes_by_act[a].get(c, 0) for a in actuators]
            ax.bar(actuators, h, bottom=bottom, label=c)
            bottom = [b + x for b, x in zip(bottom, h, strict=True)]
        ax.set_ylabel("records")
        ax.set_xlabel("actuator")
        ax.legend(fontsize=7, title="cause")
        fig.tight_layout()
        fig.savefig(out_dir / "causes_by_actuator.png", dpi=110)
        plt.close(fig)
        figs.append(("Causes found per actuator", "causes_by_actuator.png"))

    lines = ["# hasel-batch report", "",
             f"{len(table)} records: {len(ok)} ok, {len(failed)} failed, {len(dups)} duplicate(s); "
             f"{sum(1 for r in table if r.get('reused'))} reused from an earlier run (unchanged).", ""]
    for title, f in figs:
        lines += [f"## {title}", "", f"![{title}]({f})", ""]
    if ok:
        lines += ["## Records", "", "| record | actuator | date | " + " | ".join(params)
                  + " | fit est. % | cause | gain pp | wall s |",
                  "|" + "---|" * (len(params) + 7)]
        for r in ok:
            vals = " | ".join(_fmt(_param(r, p)[0]) for p in params)
            fit = r.get("id_fit_estimation_pct", r.get("diag_fit_baseline_pct"))
            lines.append(f"| {r['record']} | {r.get('actuator', '')} | {r.get('date', '')} | {vals} | "
                         f"{_fmt(fit, '.2f')} | {r.get('diag_cause', '') or ''} | "
                         f"{_fmt(r.get('diag_gain_pct_points'), '.2f')} | {_fmt(r.get('wall_s'), '.1f')} |")
        lines.append("")
    if diagnosed:
        lines += ["## Causes per actuator", ""]
        for a in actuators:
            cnt = causes_by_act[a]
            lines.append(f"- {a}: " + ", ".join(f"{c} x{n}" for c, n in sorted(cnt.items())))
        lines.append("")
    if failed:
        lines += ["## Failed records", "", "| record | kind | reason |", "|---|---|---|"]
        for r in failed:
            reason = str(r.get("error", "")).replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {r['record']} | {r.get('error_kind', '')} | {reason} |")
        lines.append("")
    cut = [r for r in table if r.get("cut") and r.get("status") != "duplicate"]
    if cut:
        lines += ["## Cut records (done on what was complete)", "", "| record | status | what was cut |",
                  "|---|---|---|"]
        for r in cut:
            text = str(r["cut"]).replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {r['record']} | {r.get('status', '')} | {text} |")
        lines.append("")
    if dups:
        lines += ["## Duplicates (same bytes as an earlier record; not run again)", ""]
        lines += [f"- {r['record']} = {r['duplicate_of']}" for r in dups]
        lines.append("")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
