"""Identify and diagnose a real Peano-HASEL on the measured records of MadhavL/PH-HASEL-Python.

    .venv/bin/python benchmarks/real_data.py --data data/external/PH-HASEL-Python [--figures docs/figures]

Step record (Data/Step_DS.txt, position in mm, with Data/Step_Voltage_DS.txt, V;
100 Hz, 440 s, 31 pulses 0.5-8 kV): the Peano model (hasel_model.peano) is
identified on the first two thirds (t < 293.33 s, the pulses up to 5.5 kV; the
first 0.6 s, the sensor filter's start-up, not scored) and validated on the last
third (5.75-8 kV); the diagnosis (hasel_diagnosis.peano_fit) runs on the same
split. The published model (their parameters, hasel_model's canonical PH model)
is scored on the same samples. Chirp record (Data/Chirp.txt with
Data/Chirp_Voltage.txt, a different configuration): its own identification, the
moving mass m freed, estimation on chirp blocks 0-3 and validation on blocks 4-5.

The fit metric is the project's NRMSE (hasel_identification.metrics); the
published repository's own metric, 100 (1 - RMSE / mean(y)), is printed next to
it. The data has no licence: it is read from the folder given, never copied.
Timings on a shared machine are indicative only.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

WHERE = """real_data: no --data given, nothing to do.
The measured Peano-HASEL records come from the public repository MadhavL/PH-HASEL-Python
(ETH Zurich Soft Robotics Lab), folder Data/. It has NO licence: keep it out of this
repository, in a git-ignored folder such as data/external/:
    git clone https://github.com/MadhavL/PH-HASEL-Python data/external/PH-HASEL-Python
then run
    .venv/bin/python benchmarks/real_data.py --data data/external/PH-HASEL-Python
(docs/real_data.md describes the records and what this benchmark prints)."""

RATE_HZ = 100.0
#: the step record's first two thirds (samples): pulses up to 5.5 kV.
STEP_SPLIT = 29333
#: the sensor's moving-average start-up at the beginning of the step record, samples.
STEP_SKIP = 60
#: Data/Chirp.txt: 6 segments cut from one continuous run; 4.0 s at 0 V were cut out at
#: each join (docs/real_data.md). Segment starts (samples) and the lost time.
CHIRP_SEGMENTS = (0, 4150, 8750, 13350, 17950, 22550)
CHIRP_LOST_S = 4.0
#: chirp blocks whose fast part is scored only below this frequency (sensor artefacts).
CHIRP_F_MAX_HZ = 6.0



def _load() -> str:
    return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"

def find_data(path) -> Path:
    p = Path(path)
    for cand in (p / "Data", p):
        if (cand / "Step_DS.txt").is_file():
            return cand
    raise SystemExit(f"real_data: {p} holds neither Data/Step_DS.txt nor Step_DS.txt; give the folder "
                     "of the fetched MadhavL/PH-HASEL-Python repository")


def read_pair(data_dir: Path, pos: str, volt: str):
    """(voltage V, position m, assumptions) through the project's reader of paired files."""
    from hasel_identification.io.load import load

    ds = load({"tip_m": str(data_dir / pos), "voltage_v": str(data_dir / volt)}, rate_hz=RATE_HZ,
              scale={"tip_m": 1e-3})
    return np.asarray(ds.voltage_v, float), np.asarray(ds.tip_m, float), ds.meta.get("assumed", [])


def theirs_pct(y, yh) -> float:
    """The published repository's metric: 100 (1 - RMSE / mean(y))."""
    return float(100.0 * (1.0 - np.sqrt(np.mean((y - yh) ** 2)) / np.mean(y)))


def step_data(data_dir):
    from hasel_diagnosis.peano_fit import PeanoData

    u, y, assumed = read_pair(data_dir, "Step_DS.txt", "Step_Voltage_DS.txt")
    i = np.arange(y.size)
    est = (i >= STEP_SKIP) & (i < STEP_SPLIT)
    val = i >= STEP_SPLIT
    return PeanoData(1.0 / RATE_HZ, u, y, est, val, "step"), assumed


def chirp_data(data_dir):
    """The chirp with its 4 s cuts re-inserted at 0 V (unscored), held samples and the
    fast part (> CHIRP_F_MAX_HZ) of blocks 3-5 masked; est = blocks 0-3, val = 4-5."""
    from hasel_diagnosis.peano_fit import PeanoData

    u, y, assumed = read_pair(data_dir, "Chirp.txt", "Chirp_Voltage.txt")
    segs = list(CHIRP_SEGMENTS) + [y.size]
    if segs[-2] >= y.size or any(abs(u[s]) > 50.0 for s in CHIRP_SEGMENTS[1:]):
        raise SystemExit("real_data: Chirp_Voltage.txt does not have the 6 segments documented in "
                         "docs/real_data.md (0 V at every join)")
    gap = int(round(CHIRP_LOST_S * RATE_HZ))
    uu, yy, ok, block = [], [], [], []
    for b in range(6):
        a, e = segs[b], segs[b + 1]
        ub, yb = u[a:e], y[a:e]
        good = np.ones(e - a, bool)
        good[1:] &= np.diff(yb) != 0.0              # held samples (outlier filling)
        if b >= 3:                                   # fast part of the large blocks
            mid = 0.5 * (ub.max() + np.percentile(ub, 5))
            up = np.flatnonzero((ub[:-1] < mid) & (ub[1:] >= mid))
            if up.size > 2:
                f = RATE_HZ / np.diff(up)
                fast = up[1:][f > CHIRP_F_MAX_HZ]
                if fast.size:                    # up to the end of the chirp; the rest after it stays
                    end = int(np.flatnonzero(ub > 0.5 * np.percentile(ub, 5))[-1]) + 1
                    good[fast[0]:end] = False
        if b > 0:
            uu.append(np.zeros(gap))
            yy.append(np.full(gap, np.nan))
            ok.append(np.zeros(gap, bool))
            block.append(np.full(gap, -1))
        uu.append(ub)
        yy.append(yb)
        ok.append(good)
        block.append(np.full(e - a, b))
    u2, y2, ok, block = (np.concatenate(v) for v in (uu, yy, ok, block))
    est = ok & (block >= 0) & (block <= 3)
    val = ok & (block >= 4)
    assumed = assumed + [f"6 segments joined with the {CHIRP_LOST_S:g} s at 0 V cut out of each join "
                         "re-inserted (unscored)",
                         f"{int(np.sum((block >= 0) & ~ok))} samples masked (held values; blocks 3-5 "
                         f"above {CHIRP_F_MAX_HZ:g} Hz)"]
    return PeanoData(1.0 / RATE_HZ, u2, np.nan_to_num(y2), est, val, "chirp"), assumed


def published_fit(data):
    """The published parameters in hasel_model's canonical Peano model, scored on the split."""
    from hasel_diagnosis.peano_reduced import PeanoReducedSimulator
    from hasel_identification.metrics import nrmse_fit_pct
    from hasel_model.peano import PeanoParameters

    P = PeanoParameters.published()
    yh = PeanoReducedSimulator(P).run(data.dt_s, data.voltage_v)
    y = data.y_m
    return {"P": P, "y_sim": yh,
            "est_pct": nrmse_fit_pct(y[data.est], yh[data.est]),
            "val_pct": nrmse_fit_pct(y[data.val], yh[data.val]),
            "val_theirs_pct": theirs_pct(y[data.val], yh[data.val])}


def _units():
    from hasel_model.peano import PEANO_PARAMETERS

    return {k: v[0] for k, v in PEANO_PARAMETERS.items()}


def fmt_params(params: dict) -> str:
    from hasel_diagnosis.peano_fit import spec_of

    units = _units()
    out = []
    for k, v in params.items():
        if "." in k:
            cand, nm = k.split(".", 1)
            unit = spec_of(cand)[nm].unit
        else:
            unit = units.get(k, "")
        out.append(f"{k} = {v:.4g} {unit}")
    return ", ".join(out)


def run_record(label, data, assumed, free, figures, t_all):
    from hasel_diagnosis.peano_fit import diagnose_peano
    from hasel_model.peano import PeanoParameters

    print(f"\n=== {label} record: {data.voltage_v.size} samples at {RATE_HZ:g} Hz, "
          f"estimation {int(data.est.sum())} / validation {int(data.val.sum())} scored samples")
    for a in assumed:
        print(f"  assumed: {a}")
    t0 = time.perf_counter()
    pub = published_fit(data)
    t_pub = time.perf_counter() - t0
    print(f"published model (their parameters, our canonical PH model): validation fit "
          f"{pub['val_pct']:.2f} % (their metric {pub['val_theirs_pct']:.2f} %), estimation "
          f"{pub['est_pct']:.2f} %  [{t_pub:.1f} s]")
    t0 = time.perf_counter()
    out = diagnose_peano(data, PeanoParameters.published(), free=free,
                         progress=lambda m: print(f"  {m}", flush=True))
    t_diag = time.perf_counter() - t0
    base, ext = out["baseline"], out["extended"]
    y = data.y_m
    print(f"baseline (identified, free {', '.join(free)}): validation fit {out['fit_baseline_pct']:.2f} % "
          f"(their metric {theirs_pct(y[data.val], base.y_sim[data.val]):.2f} %), estimation "
          f"{base.fit_estimation_pct:.2f} %")
    print(f"  parameters: {fmt_params(base.params)}")
    print(f"  validation residual white: {out['residual_white_before']} "
          f"(Ljung-Box p = {out['diag_before']['whiteness']['ljung_box_p']:.2g}); sensor noise "
          f"{out['noise_rms_m'] * 1e6:.2f} um rms, noise-floor fit {out['noise_floor_fit_pct']:.2f} %")
    print(f"diagnosis: {out['verdict']}")
    for nm in out["ranking"]:
        s, r = out["scores"][nm], out["results"][nm]
        print(f"  {nm:17s} val {r.fit_validation_pct:7.2f} %  gain {s['gain_pct_points']:+6.2f} pp  "
              f"dAIC {s['delta_aic']:9.0f}  power removed {100 * s['power_reduction']:5.1f} %")
    cause = out["cause"] or "none"
    close = out["ranking"][:2] if out["verdict_kind"] == "ambiguous" else out["plausible"]
    print(f"cause: {cause}" + (f" ({out['verdict_kind']}: {' / '.join(close)})" if not out["cause"] else ""))
    if not out["cause"]:
        for nm in close:
            print(f"  {nm} would fit: {fmt_params(out['results'][nm].params)}")
    if out["cause"]:
        print(f"  fitted: {fmt_params(ext.params)}")
    print(f"extended model: validation fit {out['fit_extended_pct']:.2f} % (their metric "
          f"{theirs_pct(y[data.val], ext.y_sim[data.val]):.2f} %), gain {out['gain_pct_points']:+.2f} pp "
          f"over the baseline, {out['fit_extended_pct'] - pub['val_pct']:+.2f} pp over the published model")
    print(f"  residual after: rms {np.sqrt(np.mean((y[data.val] - ext.y_sim[data.val]) ** 2)) * 1e3:.3f} mm "
          f"(before {np.sqrt(np.mean((y[data.val] - base.y_sim[data.val]) ** 2)) * 1e3:.3f} mm), white "
          f"{out['residual_white_after']}")
    times = ", ".join(f"{k} {v:.1f} s" for k, v in out["times_s"].items())
    print(f"wall times: published {t_pub:.1f} s, diagnosis {t_diag:.1f} s ({times}); total so far "
          f"{time.perf_counter() - t_all:.1f} s ({_load()})")
    if figures:
        plot_record(figures, label, data, pub, base, ext, out)
    return {"published": pub, "out": out}


def plot_record(folder, label, data, pub, base, ext, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t, y = data.t_s, data.y_m * 1e3
    v = data.val
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True, dpi=80)
    tv = np.where(v, t, np.nan)
    ax[0].plot(tv, np.where(v, y, np.nan), "k", lw=1.2, label="measured")
    ax[0].plot(tv, np.where(v, pub["y_sim"] * 1e3, np.nan), lw=0.8, label=f"published {pub['val_pct']:.1f} %")
    ax[0].plot(tv, np.where(v, base.y_sim * 1e3, np.nan), lw=0.8,
               label=f"baseline {out['fit_baseline_pct']:.1f} %")
    ax[0].plot(tv, np.where(v, ext.y_sim * 1e3, np.nan), lw=0.8,
               label=f"extended ({out['cause'] or 'none'}) {out['fit_extended_pct']:.1f} %")
    ax[0].set(ylabel="position [mm]", title=f"{label}: validation part (NRMSE fit)")
    ax[0].legend(fontsize=7, loc="upper left")
    ax[1].plot(tv, np.where(v, (data.y_m - base.y_sim) * 1e3, np.nan), lw=0.6, label="baseline residual")
    ax[1].plot(tv, np.where(v, (data.y_m - ext.y_sim) * 1e3, np.nan), lw=0.6, label="extended residual")
    ax[1].set(xlabel="t [s]", ylabel="residual [mm]")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / f"real_{label}_validation.png")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=None,
                    help="folder of the fetched MadhavL/PH-HASEL-Python (holds Data/)")
    ap.add_argument("--figures", default=None, help="write real_*.png validation plots into this folder")
    ap.add_argument("--skip-chirp", action="store_true", help="only the step record")
    args = ap.parse_args(argv)
    if args.data is None:
        print(WHERE)
        return 0
    data_dir = find_data(args.data)
    t_all = time.perf_counter()
    step, assumed = step_data(data_dir)
    res = run_record("step", step, assumed, ("k", "eps_r", "b", "r"), args.figures, t_all)
    chirp_res = None
    if not args.skip_chirp:
        chirp, assumed_c = chirp_data(data_dir)
        chirp_res = run_record("chirp", chirp, assumed_c, ("k", "eps_r", "b", "r", "m"), args.figures, t_all)
    print(f"\ntotal wall time {time.perf_counter() - t_all:.1f} s ({_load()})")
    o = res["out"]
    print(f"real_fit_baseline_pct {o['fit_baseline_pct']:.2f}")
    print(f"real_fit_extended_pct {o['fit_extended_pct']:.2f}")
    print(f"real_published_fit_pct {res['published']['val_pct']:.2f}")
    print(f"real_cause {o['cause'] or o['verdict_kind'].replace(' ', '_')}")
    if chirp_res is not None:
        c = chirp_res["out"]
        print(f"real_chirp_fit_baseline_pct {c['fit_baseline_pct']:.2f}")
        print(f"real_chirp_fit_extended_pct {c['fit_extended_pct']:.2f}")
        print(f"real_chirp_published_fit_pct {chirp_res['published']['val_pct']:.2f}")
        print(f"real_chirp_cause {c['cause'] or c['verdict_kind'].replace(' ', '_')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
