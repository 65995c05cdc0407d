"""Model-mismatch monitor: are the estimator's innovations what its model predicts? Pure Python.

A Kalman filter whose model and noise levels are right produces innovations
nu_k = y_k - h(x_k|k-1) that are zero-mean, white and of the variance S_k it
predicts. The normalised innovation e_k = nu_k / sqrt(S_k) is then N(0, 1), white.
A wrong model (a hidden effect: retention, creep, friction, a latency, ...) breaks
at least one of the three, so over a sliding window of the last N accepted tip
samples the monitor tests (docs/estimation.md, "The model monitor"):

* **NIS**: the mean of e^2. Under the model N * mean ~ chi^2(N); outside
  [chi^2_{a/2}(N), chi^2_{1-a/2}(N)] / N it WARNs (above: the innovations are larger
  than predicted; below: the filter's noise settings are too pessimistic).
* **whiteness**: the lag-``lag`` autocorrelation r of e; under whiteness r ~ N(0, 1/N),
  it WARNs when |r| > z / sqrt(N). A model that misses a slow effect leaves a slowly
  varying part in the innovations: r near 1 at the graph's rates (1 kHz, 500 Hz).
* **bias**: the mean of e against its standard error s / sqrt(N) (s: the window's
  standard deviation, so this is independent of the NIS test); it WARNs when
  |mean| / (s / sqrt(N)) > z.

``a`` is the two-sided tail of ``warn_z`` standard deviations: z = 5 gives a =
5.7e-7 per test and window, so a 10 minute run evaluated once a second (600
windows, 3 tests) raises a false WARN with probability ~1e-3.

ERROR: the NIS mean is ``error_nis_ratio`` (10) times its expected 1 or more (the
innovations are ~3 times larger than the filter believes: its estimates cannot be
trusted), or the filter re-acquired (diverged) since the last evaluation.

Cost: :meth:`InnovationMonitor.add` writes one float into a ring buffer (no sums, so
no drift); :meth:`InnovationMonitor.evaluate` does the window's arithmetic in numpy,
O(N), at the publish rate (1 Hz). Samples rejected by the filter's gate are counted,
not put in the window (one laser glitch would dominate a window's NIS); so are the
re-acquisitions. The lag pairs are consecutive accepted samples (dropouts between
them are ignored).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2, norm

__all__ = ["OK", "WARN", "ERROR", "LEVEL_NAMES", "MonitorConfig", "MonitorError",
           "Verdict", "InnovationMonitor"]

#: levels: the values of diagnostic_msgs/DiagnosticStatus (OK, WARN, ERROR)
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


class MonitorError(ValueError):
    """A monitor setting is out of its allowed range."""


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of :class:`InnovationMonitor` (module docstring for the tests).

    window : samples in the sliding window (1000: 1 s at 1 kHz, 2 s at 500 Hz)
    min_samples : fewer accepted samples in the window: no test (level OK, "collecting")
    warn_z : two-sided threshold of each test in standard deviations
    error_nis_ratio : NIS mean at or above this: ERROR
    lag : lag of the whiteness test, samples
    disturbance_z : WARN when the filter's disturbance estimate d_u is this many of its
        standard deviations from 0 (0: no such test)
    warn_reacquisitions, error_reacquisitions : this many re-acquisitions between two
        evaluations: WARN, ERROR (one alone is no sign: the filter's reduced model re-acquires
        now and then on a large voltage step of the model it runs)
    """

    window: int = 1000
    min_samples: int = 200
    warn_z: float = 5.0
    error_nis_ratio: float = 10.0
    lag: int = 1
    disturbance_z: float = 5.0
    warn_reacquisitions: int = 2
    error_reacquisitions: int = 5

    def __post_init__(self):
        if not (10 <= int(self.window) <= 1_000_000):
            raise MonitorError(f"window must be 10..1000000 samples, got {self.window!r}")
        if not (2 + self.lag <= int(self.min_samples) <= int(self.window)):
            raise MonitorError(f"min_samples must be in [lag + 2, window] = [{self.lag + 2}, "
                               f"{self.window}], got {self.min_samples!r}")
        if not (1.0 <= float(self.warn_z) <= 20.0):
            raise MonitorError(f"warn_z must be in [1, 20] standard deviations, got {self.warn_z!r}")
        if not (1.0 < float(self.error_nis_ratio) <= 1e6):
            raise MonitorError(f"error_nis_ratio must be in (1, 1e6], got {self.error_nis_ratio!r}")
        if not (1 <= int(self.lag) < int(self.window) // 4):
            raise MonitorError(f"lag must be in [1, window / 4), got {self.lag!r}")
        if not (float(self.disturbance_z) == 0.0 or 1.0 <= float(self.disturbance_z) <= 1e3):
            raise MonitorError(f"disturbance_z must be 0 (off) or in [1, 1000] standard "
                               f"deviations, got {self.disturbance_z!r}")
        if not (1 <= int(self.warn_reacquisitions) <= int(self.error_reacquisitions)):
            raise MonitorError(f"need 1 <= warn_reacquisitions <= error_reacquisitions, got "
                               f"{self.warn_reacquisitions!r}, {self.error_reacquisitions!r}")


@dataclass
class Verdict:
    """One evaluation: level, a one-line message, the numbers (name -> value) and
    which tests failed."""

    level: int
    message: str
    values: dict = field(default_factory=dict)
    failed: tuple = ()


class InnovationMonitor:
    """Sliding-window tests of the normalised innovations (module docstring)."""

    def __init__(self, config: MonitorConfig | None = None):
        self.cfg = cfg = config if config is not None else MonitorConfig()
        self._buf = np.zeros(int(cfg.window))
        self._next = 0            # where the next sample goes
        self._filled = 0          # samples in the buffer (<= window)
        self.accepted = 0         # totals since the start
        self.rejected = 0
        self.reacquired = 0
        self.evaluations = 0
        self._seen = (0, 0, 0)    # (accepted, rejected, reacquired) at the last evaluation
        self._du_z = 0.0          # largest |d_u| / std since the last evaluation, and d_u there
        self._du = 0.0
        self._last = None         # the estimate observed last
        self._bounds: dict[int, tuple[float, float]] = {}
        self._alpha = 2.0 * float(norm.sf(cfg.warn_z))

    # ------------------------------------------------------------ per sample (cheap)
    def add(self, e: float) -> None:
        """One accepted sample's normalised innovation nu / sqrt(S)."""
        i = self._next
        self._buf[i] = e
        i += 1
        self._next = 0 if i == self._buf.shape[0] else i
        if self._filled < self._buf.shape[0]:
            self._filled += 1
        self.accepted += 1

    def add_innovation(self, innovation: float, variance: float) -> None:
        """One accepted sample's innovation and its predicted variance S (> 0)."""
        self.add(innovation / math.sqrt(variance))

    def observe(self, estimate) -> None:
        """Take what one :class:`hasel_estimation.ekf.Estimate` says about its tip sample:
        the normalised innovation when it was accepted, a rejection when the gate refused
        it, a re-acquisition when the filter diverged. A sample without a tip adds nothing,
        nor does the same estimate again (the filter's answer to a re-sent sample)."""
        if estimate is self._last:
            return
        self._last = estimate
        e = estimate.normalized_innovation
        status = estimate.status
        if estimate.diverged:
            self.reacquired += 1
        sd = estimate.disturbance_std_nm
        if sd > 0.0:
            z = abs(estimate.disturbance_nm) / sd
            if z > self._du_z:
                self._du_z, self._du = z, estimate.disturbance_nm
        if e != e:                         # NaN: no tip sample
            return
        if "outlier_rejected" in status:
            self.rejected += 1
        else:
            self.add(e)

    def reset(self) -> None:
        """Empty the window (the filter restarted on another model or settings)."""
        self._next = self._filled = 0

    # ------------------------------------------------------------ at the publish rate
    def window(self) -> np.ndarray:
        """The window's normalised innovations, oldest first."""
        b, n = self._buf, self._filled
        if n < b.shape[0]:
            return b[:n].copy()
        return np.concatenate((b[self._next:], b[:self._next]))

    def _nis_bounds(self, n: int) -> tuple[float, float]:
        if n not in self._bounds:
            if len(self._bounds) > 64:
                self._bounds.clear()
            a = self._alpha
            self._bounds[n] = (float(chi2.ppf(0.5 * a, n)) / n, float(chi2.isf(0.5 * a, n)) / n)
        return self._bounds[n]

    def evaluate(self) -> Verdict:
        """The tests on the current window, and the counts since the last evaluation."""
        cfg = self.cfg
        self.evaluations += 1
        acc, rej, reacq = self.accepted, self.rejected, self.reacquired
        d_acc, d_rej, d_reacq = (acc - self._seen[0], rej - self._seen[1],
                                 reacq - self._seen[2])
        self._seen = (acc, rej, reacq)
        du_z, du = self._du_z, self._du
        self._du_z = self._du = 0.0
        values: dict = {"window_samples": self._filled, "accepted_since_last": d_acc,
                        "rejected_since_last": d_rej, "reacquired_since_last": d_reacq,
                        "rejected_total": rej, "reacquired_total": reacq,
                        "disturbance_nm": du, "disturbance_z": du_z}
        failed, why = [], []
        level = OK
        if d_reacq >= cfg.warn_reacquisitions:
            level = ERROR if d_reacq >= cfg.error_reacquisitions else WARN
            failed.append("reacquired")
            why.append(f"filter re-acquired {d_reacq} times (the model lost the tip)")
        if cfg.disturbance_z and du_z > cfg.disturbance_z:
            level = max(level, WARN)
            failed.append("disturbance")
            why.append(f"disturbance estimate {du:.3g} N*m = {du_z:.3g} standard deviations "
                       "(an applied load, or an effect the model lacks)")
        n = self._filled
        if n < cfg.min_samples:
            values["collecting"] = f"{n}/{cfg.min_samples}"
            why.append(f"collecting innovations ({n} of {cfg.min_samples})")
            return Verdict(level, "; ".join(why), values, tuple(failed))
        e = self.window()
        nis = float(np.mean(e * e))
        mean = float(np.mean(e))
        d = e - mean
        var = float(np.mean(d * d))
        sd = math.sqrt(var)
        lag = cfg.lag
        r = float(np.dot(d[:-lag], d[lag:]) / (n * var)) if var > 0 else 0.0
        t_bias = mean / (sd / math.sqrt(n)) if sd > 0 else (0.0 if mean == 0 else math.inf)
        lo, hi = self._nis_bounds(n)
        r_bound = cfg.warn_z / math.sqrt(n)
        cautious = nis < lo or r < -r_bound
        values.update({"nis_mean": nis, "nis_low": lo, "nis_high": hi,
                       f"autocorrelation_lag{lag}": r, "autocorrelation_bound": r_bound,
                       "bias_mean": mean, "bias_t": t_bias, "bias_bound": cfg.warn_z,
                       "filter_cautious": cautious})
        if nis > hi:
            failed.append("nis")
            why.append(f"NIS mean {nis:.3g} above {hi:.3g}")
        if r > r_bound:
            failed.append("whiteness")
            why.append(f"lag-{lag} autocorrelation {r:.3g} above {r_bound:.3g}")
        if abs(t_bias) > cfg.warn_z:
            failed.append("bias")
            why.append(f"bias {mean:.3g} = {t_bias:.3g} standard errors (bound {cfg.warn_z:g})")
        if failed:
            level = max(level, WARN)
        if nis >= cfg.error_nis_ratio:
            level = ERROR
            why.insert(0, f"innovations {math.sqrt(nis):.3g}x larger than predicted")
        msg = "; ".join(why) if why else "innovations consistent with the model"
        if failed:
            msg = "model mismatch: " + msg
        elif cautious:
            msg += (f" (the filter is more cautious than needed: NIS {nis:.3g}, lag-{lag} "
                    f"autocorrelation {r:.3g}; its process noise exceeds the rig's)")
        return Verdict(level, msg, values, tuple(failed))
