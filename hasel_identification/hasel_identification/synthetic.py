"""Synthetic identification data: an excitation profile and a noisy simulated record.

Used by the tests, the benchmark and the docs' worked example. The excitation
is a staircase of steps of both polarities followed by a chirp, all within
+-``peak_v``; every level is held long enough to show the slow inductor drift
(L / (R + r_L), 5 s in the default parameters) and the chirp spans the
mechanical corner (K_b / b, about 10 rad/s).
"""
from __future__ import annotations

import numpy as np

from hasel_model import HaselModel, HaselParameters, inputs

from .dataset import Dataset
from .simulation import simulate_tip


def excitation(duration_s: float, dt_s: float = 1e-3, peak_v: float = 10e3, seed: int | None = 0,
               chirp_share: float = 0.35, f1_hz: float = 3.0) -> tuple:
    """Steps (both polarities) then a chirp, sampled at ``dt_s``.

    Parameters
    ----------
    duration_s : float
        Record length, s.
    dt_s : float
        Sample step, s.
    peak_v : float
        Largest |voltage|, V.
    seed : int, optional
        Seed of the step levels and hold times (None: the fixed default sequence).
    chirp_share : float
        Share of the record taken by the chirp (0.1 Hz to ``f1_hz``).

    Returns
    -------
    (t_s, voltage_v) : ndarrays
    """
    t = np.arange(int(round(duration_s / dt_s)) + 1) * dt_s
    rng = np.random.default_rng(seed)
    t_chirp = (1.0 - chirp_share) * duration_s
    levels = [0.9, 0.5, -0.8, 0.3, 1.0, -0.5, 0.7, -1.0, 0.2, 0.6]
    if seed is not None:
        rng.shuffle(levels)
        levels = [lv * rng.uniform(0.85, 1.0) for lv in levels]
    v = np.zeros_like(t)
    hold = t_chirp / (len(levels) + 1)
    for i, lv in enumerate(levels):
        jitter = rng.uniform(-0.2, 0.2) if seed is not None else 0.0
        a = (i + 0.5 + jitter) * hold
        v[t >= a] = lv * peak_v
    chirp = inputs.Chirp(0.45 * peak_v, 0.1, f1_hz, duration_s - t_chirp, offset=0.5 * peak_v,
                         t_start_s=t_chirp)
    m = t >= t_chirp
    v[m] = [chirp.value(ti) for ti in t[m]]
    return t, v


def synthetic_dataset(params: HaselParameters, t_s, voltage_v, noise_m: float = 20e-6,
                      voltage_noise_v: float = 0.0, seed: int | None = 0, dt_sim_s: float = 2e-3,
                      name: str = "synthetic", role: str = "estimation") -> Dataset:
    """A record simulated with ``params`` and white sensor noise.

    The truth is simulated with step ``dt_sim_s`` (finer than the fits use),
    then ``noise_m`` (tip, m, std) and ``voltage_noise_v`` (voltage monitor, V,
    std) are added. ``meta['tip_true_m']`` keeps the noise-free tip.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(voltage_v, dtype=float)
    clean = Dataset(t_s=t, voltage_v=v, tip_m=np.zeros_like(t), name=name)
    tip, _steps = simulate_tip(HaselModel(params), clean, dt_sim_s)
    rng = np.random.default_rng(seed)
    y = tip + noise_m * rng.standard_normal(t.size)
    vm = v + voltage_noise_v * rng.standard_normal(t.size) if voltage_noise_v > 0 else v
    return Dataset(t_s=t, voltage_v=vm, tip_m=y, name=name, role=role,
                   meta={"source": "synthetic", "noise_m": noise_m, "tip_true_m": tip,
                         "truth": params.to_dict(), "dt_sim_s": dt_sim_s})


#: The benchmark's truth: the default parameters times these factors (benchmarks/identify_speed.py).
BENCHMARK_FACTORS = {"K_b": 1.12, "b": 0.9, "L": 1.15, "gamma1": 0.93, "gamma2": 1.08}


def benchmark_record(duration_s: float = 60.0, rate_hz: float = 1000.0, n: int = 4, seed: int = 0,
                     dt_sim_s: float = 0.01):
    """``(truth, nominal, dataset)`` of benchmarks/identify_speed.py: 60 s at 1 kHz, 20 µm noise.

    The truth is the default parameters times :data:`BENCHMARK_FACTORS`; the fit
    starts from the defaults. One home for the record, so that the test bounding
    the evaluation count (test_identification_speed.py) fits exactly what the
    benchmark times.
    """
    P = HaselParameters.default(n)
    truth = P.replace(**{k: float(P.values[k][0]) * f for k, f in BENCHMARK_FACTORS.items()})
    t, v = excitation(duration_s, 1.0 / rate_hz, seed=seed)
    data = synthetic_dataset(truth, t, v, noise_m=20e-6, seed=seed, dt_sim_s=dt_sim_s)
    return truth, P, data
