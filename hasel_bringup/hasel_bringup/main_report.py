"""The main job's closed-loop figures and its report (markdown + PNGs). No ROS.

Every figure printed in the summary is computed here from the closed-loop bag, and
the same arrays are what the plot draws, so the two cannot disagree.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hasel_ros import names

#: band around a setpoint that counts as "there": 2 % of the setpoint (as fig. 7's reading)
BAND_FRACTION = 0.02


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_closed_loop(bag: Path) -> dict:
    """Arrays from the closed-loop bag: ground truth, commands, controller status, estimates."""
    from rosbags.rosbag2 import Reader

    from .bag_writer import make_typestore

    rows = {"truth": [], "status": [], "estimate": []}
    with Reader(bag) as reader:
        store = make_typestore([c.msgtype for c in reader.connections])
        for conn, _ts, raw in reader.messages():
            if conn.topic == names.absolute(names.GROUND_TRUTH):
                m = store.deserialize_cdr(raw, conn.msgtype)
                rows["truth"].append((_stamp_s(m.header.stamp), m.tip_m, m.voltage_v))
            elif conn.topic == names.absolute(names.CONTROLLER_STATUS):
                m = store.deserialize_cdr(raw, conn.msgtype)
                rows["status"].append((_stamp_s(m.header.stamp), m.setpoint_m, m.voltage_v,
                                       m.voltage_unsaturated_v, float(m.saturated)))
            elif conn.topic == names.absolute(names.STATE_ESTIMATE):
                m = store.deserialize_cdr(raw, conn.msgtype)
                rows["estimate"].append((_stamp_s(m.header.stamp), m.tip_m, m.status))
    if not rows["truth"]:
        raise ValueError(f"{bag}: no ground truth recorded")
    tr = np.array(sorted(rows["truth"]))
    st = np.array(sorted(rows["status"])) if rows["status"] else np.empty((0, 5))
    es = sorted(rows["estimate"], key=lambda r: r[0])
    return {"t": tr[:, 0], "tip": tr[:, 1], "applied_v": tr[:, 2],
            "st_t": st[:, 0], "setpoint": st[:, 1], "cmd_v": st[:, 2], "cmd_unsat_v": st[:, 3],
            "saturated": st[:, 4].astype(bool),
            "est_t": np.array([r[0] for r in es]), "est_tip": np.array([r[1] for r in es]),
            "est_status": [r[2] for r in es]}


def _segments(schedule, t_end):
    """[(t0, t1, setpoint_m)] from a setpoint schedule [(t_s, tip_m)]."""
    sched = sorted(schedule)
    return [(t, sched[i + 1][0] if i + 1 < len(sched) else t_end, h)
            for i, (t, h) in enumerate(sched) if t < t_end]


def recorded_schedule(d: dict) -> list:
    """[(t_s, tip_m)] where the controller status's setpoint changed (NaN skipped)."""
    out = []
    for t, h in zip(d["st_t"], d["setpoint"], strict=True):
        if math.isfinite(h) and (not out or h != out[-1][1]):
            out.append((float(t), float(h)))
    if out:
        out[0] = (0.0, out[0][1])
    return out


def _s(v):
    return "never" if math.isnan(v) else f"{v:.2f} s"


def closed_loop_figures(d: dict, schedule, disturbances, voltage_limit_v: float) -> dict:
    """Figures of the closed-loop run (the summary and the plot use these).

    ``schedule``: [(t_s, tip_m)] setpoints as sent; ``disturbances``:
    [(t0, t1, d_u_nm, d_a_v)] windows as sent.
    """
    t, tip = d["t"], d["tip"]
    t_end = float(t[-1])
    recorded = recorded_schedule(d)
    if recorded:
        # the controller's own record of when each setpoint took effect (a setpoint sent
        # while the lock-step graph runs arrives a few control periods after its time)
        schedule = recorded
    segs = []
    for t0, t1, h in _segments(schedule, t_end):
        sel = (t >= t0) & (t < t1)
        if not sel.any():
            continue
        ts, ys = t[sel], tip[sel]
        band = BAND_FRACTION * abs(h)
        start = float(ys[0])
        step = h - start
        inside = np.abs(ys - h) <= band
        enter = float(ts[np.argmax(inside)] - t0) if inside.any() else math.nan
        # settled: from the last exit of the band on (within this segment)
        settled = math.nan
        if inside[-1]:
            out = np.flatnonzero(~inside)
            settled = float(ts[out[-1] + 1] - t0) if out.size else 0.0
        if abs(step) > band:
            peak = float(ys.max() if step > 0 else ys.min())
            over = max(0.0, (peak - h) / step * 100.0)
        else:
            over = math.nan
        segs.append({"t0": t0, "t1": min(t1, t_end), "setpoint_m": h, "start_m": start,
                     "enter_band_s": enter, "settled_s": settled, "overshoot_pct": over,
                     "end_m": float(ys[-1]), "band_m": band})
    dist = []
    for t0, t1, du, da in disturbances:
        sel = (t >= t0) & (t < t1)
        if not sel.any():
            continue
        h_at = [s["setpoint_m"] for s in segs if s["t0"] <= t0] or [math.nan]
        h = h_at[-1]
        seg0 = max([s["t0"] for s in segs if s["t0"] <= t0] or [0.0])
        # "before": the 0.5 s before the window, within the same setpoint's segment
        pre = (t >= max(t0 - 0.5, seg0)) & (t < t0)
        err = np.abs(tip[sel] - h)
        after = t >= t1
        band = BAND_FRACTION * abs(h)
        back = math.nan
        if after.any():
            ins = np.abs(tip[after] - h) <= band
            if ins.any():
                back = float(t[after][np.argmax(ins)] - t1)
        dist.append({"t0": t0, "t1": t1, "d_u_nm": du, "d_a_v": da, "setpoint_m": h,
                     "max_err_m": float(err.max()),
                     "err_before_m": float(np.abs(tip[pre] - h).max()) if pre.any() else math.nan,
                     "err_end_m": float(err[-1]), "back_in_band_s": back})
    sat = d["saturated"]
    at_limit = np.abs(d["cmd_v"]) >= voltage_limit_v - 1e-6
    last = segs[-1] if segs else None
    final_in_band = bool(last and abs(tip[-1] - last["setpoint_m"]) <= last["band_m"])
    return {"segments": segs, "disturbances": dist, "t_end_s": t_end,
            "final_tip_m": float(tip[-1]), "final_in_band": final_in_band,
            "max_cmd_v": float(np.abs(d["cmd_v"]).max()) if d["cmd_v"].size else math.nan,
            "max_unsat_v": float(np.abs(d["cmd_unsat_v"]).max()) if d["cmd_v"].size else math.nan,
            "saturated_fraction": float(sat.mean()) if sat.size else math.nan,
            "at_limit_fraction": float(at_limit.mean()) if at_limit.size else math.nan,
            "est_reacquired": sum("reacquired" in s for s in d["est_status"]),
            "est_rejected": sum("outlier_rejected" in s for s in d["est_status"]),
            "est_max_err_m": _est_err(d), "voltage_limit_v": voltage_limit_v}


def _est_err(d):
    if not d["est_t"].size:
        return math.nan
    truth = np.interp(d["est_t"], d["t"], d["tip"])
    return float(np.abs(d["est_tip"] - truth).max())


def summary_lines(f: dict) -> list:
    """Plain statements of the figures (each names what it measures)."""
    out = []
    for s in f["segments"]:
        txt = (f"setpoint {s['setpoint_m'] * 100:.2f} cm on [{s['t0']:g}, {s['t1']:.2f}) s from "
               f"{s['start_m'] * 100:.2f} cm: ")
        if math.isnan(s["overshoot_pct"]):
            txt += "no step (already there); "
        else:
            txt += (f"first in the 2 % band after {_s(s['enter_band_s'])}, overshoot "
                    f"{s['overshoot_pct']:.1f} % of the step, ")
        txt += ("in the band from then to the segment's end (disturbances included) after "
                f"{s['settled_s']:.2f} s" if not math.isnan(s["settled_s"])
                else "NOT settled in the band at the segment's end")
        txt += f"; tip at the segment's end {s['end_m'] * 100:.3f} cm"
        out.append(txt)
    for w in f["disturbances"]:
        what = (f"d_u = {w['d_u_nm'] * 1e3:g} mN*m" if w["d_u_nm"] else f"d_a = {w['d_a_v']:g} V")
        back = (f"back in the band {_s(w['back_in_band_s'])} after it"
                if not math.isnan(w["back_in_band_s"]) else "NOT back in the band afterwards")
        out.append(f"{what} on [{w['t0']:g}, {w['t1']:g}) s: max |tip - h*| {w['max_err_m'] * 1e3:.3f} mm "
                   f"(before it: {w['err_before_m'] * 1e3:.3f} mm), at its end "
                   f"{w['err_end_m'] * 1e3:.3f} mm; {back}")
    lim = f["voltage_limit_v"]
    out.append(f"command: max |U| {f['max_cmd_v']:.0f} V of the {lim:.0f} V limit; at the limit "
               f"{100 * f['at_limit_fraction']:.1f} % of the controller's samples "
               f"(saturated {100 * f['saturated_fraction']:.1f} %, the law asked up to "
               f"{f['max_unsat_v']:.0f} V)")
    out.append(f"estimator: max |estimate - truth| of the tip {f['est_max_err_m'] * 1e3:.3f} mm; "
               f"{f['est_rejected']} samples rejected, {f['est_reacquired']} re-acquisitions")
    verdict = "within" if f["final_in_band"] else "OUTSIDE"
    last = f["segments"][-1] if f["segments"] else None
    if last:
        out.append(f"end ({f['t_end_s']:.2f} s): tip {f['final_tip_m'] * 100:.3f} cm, {verdict} the "
                   f"2 % band of the last setpoint {last['setpoint_m'] * 100:.2f} cm")
    return out


def plot_closed_loop(d: dict, f: dict, path: Path) -> Path:
    """Tip (truth, estimate, setpoint) and voltage, with the disturbance windows, the
    saturated samples and the estimator's re-acquisitions marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    for ax in (a1, a2):
        for w in f["disturbances"]:
            ax.axvspan(w["t0"], w["t1"], color="tab:orange" if w["d_u_nm"] else "tab:purple",
                       alpha=0.12, lw=0)
    a1.plot(d["t"], d["tip"] * 1e3, "k", lw=1.2, label="tip (truth)")
    if d["est_t"].size:
        a1.plot(d["est_t"], d["est_tip"] * 1e3, "tab:blue", lw=0.8, alpha=0.8, label="tip (EKF)")
        re = [t for t, s in zip(d["est_t"], d["est_status"], strict=True) if "reacquired" in s]
        if re:
            a1.plot(re, np.interp(re, d["t"], d["tip"]) * 1e3, "rv", ms=6, label="EKF re-acquired")
    if d["st_t"].size:
        a1.step(d["st_t"], d["setpoint"] * 1e3, "g--", where="post", lw=1, label="setpoint")
        for s in f["segments"]:
            a1.fill_between([s["t0"], s["t1"]], (s["setpoint_m"] - s["band_m"]) * 1e3,
                            (s["setpoint_m"] + s["band_m"]) * 1e3, color="g", alpha=0.12, lw=0)
        a2.plot(d["st_t"], d["cmd_unsat_v"] / 1e3, color="0.6", lw=0.8, label="law, unsaturated")
        a2.plot(d["st_t"], d["cmd_v"] / 1e3, "tab:red", lw=1, label="command")
        sat = d["saturated"]
        if sat.any():
            a2.plot(d["st_t"][sat], d["cmd_v"][sat] / 1e3, "r.", ms=2, label="saturated")
    lim = f["voltage_limit_v"] / 1e3
    a2.axhline(lim, color="r", ls=":", lw=0.8)
    a2.axhline(-lim, color="r", ls=":", lw=0.8)
    a2.set_ylim(-1.2 * lim, 1.6 * lim)
    a1.set_ylabel("tip, mm")
    a2.set_ylabel("voltage, kV")
    a2.set_xlabel("sim time, s (orange: d_u window, purple: d_a window)")
    a1.legend(loc="lower right", fontsize=8)
    a2.legend(loc="lower right", fontsize=8)
    a1.set_title("closed loop on the EKF's estimates (green: setpoint and its 2 % band)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(run_dir: Path, summary: list, sections: list) -> Path:
    """report.md in run_dir: the summary, then (title, markdown body) sections."""
    lines = ["# hasel main job", "", "## Summary", ""]
    lines += [f"- {s}" for s in summary]
    for title, body in sections:
        lines += ["", f"## {title}", "", body]
    path = Path(run_dir) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
