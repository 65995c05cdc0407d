"""Residual diagnostics: whiteness, correlation with input features, splits, spectrum,
plateau trends and lag. Each is computed as numbers (:func:`diagnose_residual`) and
can be plotted (:func:`plot_diagnostics`).

The residual is measured minus simulated tip on the validation part, on the fit
grid.
"""
from __future__ import annotations

import numpy as np
from scipy import signal, stats

#: Ljung-Box level below which the residual is called non-white.
WHITE_P = 0.01
#: A structured residual whose RMS is below this fraction of the tip's range is
#: "white for practical purposes": it changes the NRMSE fit by less than ~0.1 pp.
PRACTICAL_RMS_FRACTION = 1e-3


def acf(r, max_lag):
    r = np.asarray(r, float) - np.mean(r)
    n = r.size
    full = np.correlate(r, r, mode="full")[n - 1:n + max_lag]
    return full / full[0]


def ljung_box(r, lags):
    n = len(r)
    rho = acf(r, lags)[1:]
    q = n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, lags + 1)))
    return float(q), float(stats.chi2.sf(q, lags))


def xcorr_max(r, f, max_lag):
    """Largest |normalised cross-correlation| of r(t) with f(t - lag), lag 0..max_lag."""
    r = np.asarray(r, float) - np.mean(r)
    f = np.asarray(f, float) - np.mean(f)
    den = np.linalg.norm(r) * np.linalg.norm(f)
    if den == 0:
        return 0.0, 0
    vals = [float(np.dot(r[lag:], f[:f.size - lag]) / den) for lag in range(max_lag + 1)]
    k = int(np.argmax(np.abs(vals)))
    return vals[k], k


#: a plateau lasts while the input stays within this fraction of its largest |U| of the
#: plateau's first value: measured voltages (an amplifier's monitor) are noisy, and an
#: exact-equality test finds no plateau in them.
PLATEAU_TOL = 0.02


def change_points(u, tol_fraction=PLATEAU_TOL):
    """Indices where a new constant-input stretch starts (0 included)."""
    u = np.asarray(u, float)
    tol = tol_fraction * max(1.0, float(np.max(np.abs(u)))) if u.size else 0.0
    starts, ref = [0], u[0] if u.size else 0.0
    for k in range(1, u.size):
        if abs(u[k] - ref) > tol:
            starts.append(k)
            ref = u[k]
    return np.asarray(starts, int)


def time_in_plateau(u, dt_s):
    """Time since the input last changed (beyond PLATEAU_TOL), s (0 at each change)."""
    u = np.asarray(u, float)
    idx = np.arange(u.size)
    mark = np.zeros(u.size, int)
    mark[change_points(u)] = change_points(u)
    return (idx - np.maximum.accumulate(mark)) * dt_s


def input_features(t_s, u, y_model=None):
    """Signals derived from the input: U, |U|, U^2, sign(U), dU/dt, input history, time in
    plateau (signed by the polarity too) and, given ``y_model``, the model's tip level."""
    dt = float(np.mean(np.diff(t_s)))
    out = {"U": u, "|U|": np.abs(u), "U^2": u ** 2, "sign(U)": np.sign(u),
           "dU/dt": np.gradient(u, dt)}
    for tau in (1.0, 5.0):  # exponentially weighted history of |U|
        a = np.exp(-dt / tau)
        out[f"hist|U|_{tau:g}s"] = signal.lfilter([1 - a], [1, -a], np.abs(u))
    tp = time_in_plateau(u, dt)
    out["t_in_plateau"] = tp
    out["sign(U) t_in_plateau"] = np.sign(u) * tp
    if y_model is not None:
        y = np.asarray(y_model, float)
        out["tip"] = y
        out["tip^2"] = (y - y.mean()) ** 2
    return out


def plateaus(u, dt_s, min_s=1.0, skip_s=0.3):
    """(start, end) index pairs of constant-input stretches, the first skip_s left out."""
    edges = np.concatenate([change_points(u), [u.size]])
    skip = int(round(skip_s / dt_s))
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=False):
        if (b - a) * dt_s >= min_s:
            out.append((a + skip, b))
    return out


def lag_estimate(t_s, y_meas, y_sim, max_lag_s=0.2):
    """Delay of the measured tip behind the simulated one (s), from the cross-correlation
    of their increments, refined by a parabola through the peak."""
    dt = float(np.mean(np.diff(t_s)))
    a, b = np.diff(y_meas), np.diff(y_sim)
    a, b = a - a.mean(), b - b.mean()
    L = int(round(max_lag_s / dt))
    lags = np.arange(-L, L + 1)
    c = np.array([np.dot(a[max(0, lag):a.size + min(0, lag)], b[max(0, -lag):b.size - max(0, lag)])
                  for lag in lags])
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < c.size - 1:
        den = c[k - 1] - 2 * c[k] + c[k + 1]
        frac = 0.5 * (c[k - 1] - c[k + 1]) / den if den != 0 else 0.0
    return float((lags[k] + frac) * dt)


def diagnose_residual(t_s, u, y_meas, y_sim, noise_rms_m=None, max_lag_s=1.0):
    """Every diagnostic of one residual as plain numbers (JSON-ready)."""
    t_s, u = np.asarray(t_s, float), np.asarray(u, float)
    r = np.asarray(y_meas, float) - np.asarray(y_sim, float)
    dt = float(np.mean(np.diff(t_s)))
    n = r.size
    L = max(5, min(int(round(max_lag_s / dt)), n // 4))
    band = 1.96 / np.sqrt(n)
    rho = acf(r, L)
    q, p = ljung_box(r, min(20, L))
    rms = float(np.std(r))
    rng_tip = float(np.ptp(y_meas))
    structured = rms if noise_rms_m is None else float(np.sqrt(max(rms ** 2 - noise_rms_m ** 2, 0.0)))
    stat_white = bool(p >= WHITE_P)
    practical_white = bool(structured < PRACTICAL_RMS_FRACTION * rng_tip)
    white = stat_white or practical_white
    feats = input_features(t_s, u, y_sim)
    xc = {}
    for k, f in feats.items():
        v, lag = xcorr_max(r, f, L)
        xc[k] = {"max_abs_corr": abs(v), "corr": v, "lag_s": lag * dt,
                 "significant": bool(abs(v) > band)}
    split = {}
    for nm, m in (("U>0", u > 0), ("U<0", u < 0), ("U=0", u == 0)):
        split[nm] = {"n": int(m.sum()), "mean_m": float(r[m].mean()) if m.any() else None,
                     "rms_m": float(np.sqrt(np.mean(r[m] ** 2))) if m.any() else None}
    amp = {}
    edges = np.quantile(np.abs(u[u != 0]), [0, 1 / 3, 2 / 3, 1]) if np.any(u != 0) else []
    for i in range(len(edges) - 1):
        m = (np.abs(u) >= edges[i]) & (np.abs(u) <= edges[i + 1]) & (u != 0)
        if m.any():
            amp[f"|U| {edges[i]:.0f}-{edges[i + 1]:.0f} V"] = {
                "n": int(m.sum()), "mean_m": float(r[m].mean()),
                "rms_m": float(np.sqrt(np.mean(r[m] ** 2)))}
    nper = min(n, 256)
    f, pr = signal.welch(r, fs=1.0 / dt, nperseg=nper)
    _, pu = signal.welch(u, fs=1.0 / dt, nperseg=nper)
    _, coh = signal.coherence(r, u, fs=1.0 / dt, nperseg=nper)
    kpk = int(np.argmax(pr[1:])) + 1
    slopes = []
    for a, b in plateaus(u, dt):
        if b - a >= 10:
            tt = t_s[a:b] - t_s[a]
            slopes.append((float(np.polyfit(tt, r[a:b], 1)[0]), float(np.sign(u[a])), float(abs(u[a]))))
    sl = np.array([s[0] for s in slopes]) if slopes else np.zeros(0)
    trend = {"n_plateaus": len(slopes),
             "mean_slope_m_per_s": float(sl.mean()) if sl.size else 0.0,
             "rms_slope_m_per_s": float(np.sqrt(np.mean(sl ** 2))) if sl.size else 0.0,
             "t_stat": float(sl.mean() / (sl.std(ddof=1) / np.sqrt(sl.size)))
             if sl.size > 2 and sl.std() > 0 else 0.0,
             "by_plateau": [{"slope_m_per_s": s, "sign_U": g, "abs_U_v": a} for s, g, a in slopes]}
    return {
        "n": n, "dt_s": dt, "rms_m": rms, "structured_rms_m": structured, "tip_range_m": rng_tip,
        "noise_rms_m": noise_rms_m,
        "whiteness": {"ljung_box_q": q, "ljung_box_p": p, "lags": min(20, L), "band": band,
                      "acf_outside_band_fraction": float(np.mean(np.abs(rho[1:]) > band)),
                      "white": white, "statistically_white": stat_white,
                      "practically_white": practical_white, "p_threshold": WHITE_P,
                      "practical_rms_threshold_m": PRACTICAL_RMS_FRACTION * rng_tip},
        "cross_correlation": xc, "by_polarity": split, "by_amplitude": amp,
        "spectrum": {"peak_hz": float(f[kpk]), "residual_power_below_1hz_fraction":
                     float(pr[f < 1.0].sum() / pr.sum()), "max_coherence_with_U": float(coh.max()),
                     "freq_of_max_coherence_hz": float(f[int(np.argmax(coh))])},
        "plateau_trend": trend,
        "lag_s": lag_estimate(t_s, y_meas, y_sim),
        "_arrays": {"acf": rho, "f": f, "psd_r": pr, "psd_u": pu, "coh": coh, "r": r},
    }


def public(d: dict) -> dict:
    """The diagnostics without their arrays (for JSON)."""
    return {k: v for k, v in d.items() if not k.startswith("_")}


def whiteness_sentence(d: dict) -> str:
    """What was tested and what came out: the statistical test and the practical threshold,
    with their numbers."""
    w = d["whiteness"]
    stat = (f"Ljung-Box test over {w['lags']} lags: Q = {w['ljung_box_q']:.3g}, p = "
            f"{w['ljung_box_p']:.2g} ({'>=' if w['statistically_white'] else '<'} "
            f"{w['p_threshold']:g}: statistically "
            f"{'white' if w['statistically_white'] else 'not white'})")
    prac = (f"structured RMS {d['structured_rms_m'] * 1e6:.1f} µm above the sensor noise, "
            f"against a practical threshold of {w['practical_rms_threshold_m'] * 1e6:.1f} µm "
            f"(0.1 % of the {d['tip_range_m'] * 1e3:.1f} mm tip range; below it the fit changes by "
            f"< 0.1 pp): {'below' if w['practically_white'] else 'above'}")
    if w["statistically_white"]:
        verdict = "white (statistical test passed)"
    elif w["practically_white"]:
        verdict = ("white for practical purposes only: the test finds structure, but it is "
                   "below the practical threshold")
    else:
        verdict = "not white (both the test and the practical threshold)"
    return f"{verdict}; {stat}; {prac}"


def describe_structure(d: dict) -> str:
    """One sentence on what a structured residual correlates with: input level, its
    derivative and history, time in plateau, polarity, the tip level, plateau drift, lag."""
    xc = sorted(d["cross_correlation"].items(), key=lambda kv: -kv[1]["max_abs_corr"])
    top = [f"{k} (|r| = {v['max_abs_corr']:.2f} at lag {v['lag_s']:.2f} s)" for k, v in xc[:3]
           if v["significant"]]
    tr = d["plateau_trend"]
    parts = [f"residual RMS {d['rms_m'] * 1e6:.1f} µm (structured {d['structured_rms_m'] * 1e6:.1f} µm)"]
    if top:
        parts.append("correlates most with " + ", ".join(top))
    pol = d["by_polarity"]
    if pol["U>0"]["n"] and pol["U<0"]["n"]:
        mp, mn = pol["U>0"]["mean_m"], pol["U<0"]["mean_m"]
        if abs(mp - mn) > 2 * (d["noise_rms_m"] or 0) and abs(mp - mn) > 0.2 * d["rms_m"]:
            parts.append(f"differs by polarity (mean {mp * 1e6:.1f} µm at U > 0, "
                         f"{mn * 1e6:.1f} µm at U < 0)")
    if tr["n_plateaus"] > 2 and abs(tr["t_stat"]) > 3:
        parts.append(f"drifts during plateaus ({tr['mean_slope_m_per_s'] * 1e6:.1f} µm/s, "
                     f"t = {tr['t_stat']:.1f})")
    if abs(d["lag_s"]) >= d["dt_s"]:
        parts.append(f"measured tip lags the model by {d['lag_s'] * 1e3:.1f} ms")
    return "; ".join(parts)


def plot_diagnostics(d: dict, t_s, u, path, title="residual"):
    """One PNG with the residual, its ACF with band, PSD vs input's, xcorr bars, the
    residual by polarity and the plateau trends; a panel without data says why."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    A = d["_arrays"]
    fig, ax = plt.subplots(2, 3, figsize=(13, 6.5))
    ax[0, 0].plot(t_s, A["r"] * 1e6, lw=0.6)
    ax[0, 0].set(title=f"{title}: residual", xlabel="t [s]", ylabel="residual [µm]")
    lags = np.arange(A["acf"].size) * d["dt_s"]
    ax[0, 1].plot(lags, A["acf"])
    ax[0, 1].axhspan(-d["whiteness"]["band"], d["whiteness"]["band"], color="0.85")
    w = d["whiteness"]
    ax[0, 1].set(title=f"ACF (Ljung-Box p = {w['ljung_box_p']:.2g}; "
                 f"{'white' if w['statistically_white'] else 'not white'} at {w['p_threshold']:g})",
                 xlabel="lag [s]")
    ax[0, 2].semilogy(A["f"], A["psd_r"] / A["psd_r"].max(), label="residual")
    ax[0, 2].semilogy(A["f"], A["psd_u"] / max(A["psd_u"].max(), 1e-300), label="input U")
    ax[0, 2].set(title="spectra (normalised)", xlabel="f [Hz]")
    ax[0, 2].legend()
    xc = d["cross_correlation"]
    ax[1, 0].bar(range(len(xc)), [v["max_abs_corr"] for v in xc.values()])
    ax[1, 0].axhline(d["whiteness"]["band"], color="k", ls="--")
    ax[1, 0].set_xticks(range(len(xc)), list(xc), rotation=40, fontsize=7)
    ax[1, 0].set(title="max |xcorr| with input features")
    pol = d["by_polarity"]
    labels = [f"{k}\n(n = {v['n']})" for k, v in pol.items()]
    ax[1, 1].bar(labels, [(v["mean_m"] or 0) * 1e6 for v in pol.values()],
                 yerr=[(v["rms_m"] or 0) * 1e6 for v in pol.values()])
    missing = [k for k, v in pol.items() if v["n"] == 0]
    if missing:
        ax[1, 1].text(0.5, 0.9, f"no validation samples at {', '.join(missing)}",
                      transform=ax[1, 1].transAxes, ha="center", fontsize=8)
    ax[1, 1].set(title="residual by polarity (mean +- RMS)", ylabel="residual [µm]")
    tr = d["plateau_trend"]["by_plateau"]
    if tr:
        ax[1, 2].scatter([p["abs_U_v"] * p["sign_U"] / 1e3 for p in tr],
                         [p["slope_m_per_s"] * 1e6 for p in tr])
    else:
        ax[1, 2].text(0.5, 0.5, "no plateau of >= 1 s with >= 10 samples\nafter its first 0.3 s "
                      "in the validation part", transform=ax[1, 2].transAxes, ha="center",
                      va="center", fontsize=8)
    ax[1, 2].axhline(0, color="k", lw=0.5)
    ax[1, 2].set(title="plateau trend vs U", xlabel="U [kV]", ylabel="residual slope [µm/s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
