"""Replay: the recorded voltage through the model, compared with the measured tip."""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from hasel_model import HaselModel, HaselParameters

from .dataset import Dataset
from .metrics import nrmse_fit_pct, rmse
from .simulation import DEFAULT_DT_S, simulate_tip


@dataclasses.dataclass
class ReplayResult:
    """Measured against simulated tip of one dataset.

    Attributes
    ----------
    dataset : Dataset
    tip_sim_m : (N,) ndarray
        Simulated tip at the dataset's times (from rest at t_s[0]).
    fit_pct : float
        NRMSE fit (%) over the scored samples.
    rmse_m : float
        RMS error over the scored samples, m.
    steps : int
        Integrator steps.
    wall_s : float
        Simulation wall time, s.
    """

    dataset: Dataset
    tip_sim_m: np.ndarray
    fit_pct: float
    rmse_m: float
    steps: int
    wall_s: float

    @property
    def residual_m(self) -> np.ndarray:
        """Measured minus simulated tip at every sample, m."""
        return self.dataset.tip_m - self.tip_sim_m


def replay(dataset: Dataset, model, dt_s: float = DEFAULT_DT_S) -> ReplayResult:
    """Simulate ``model`` (a HaselModel or HaselParameters) on the dataset's voltage.

    Parameters
    ----------
    dataset : Dataset
        Uniformly sampled (see :meth:`Dataset.resample`).
    model : HaselModel or HaselParameters
    dt_s : float
        Simulation step, s.
    """
    if isinstance(model, HaselParameters):
        model = HaselModel(model)
    if not isinstance(model, HaselModel):
        raise TypeError(f"model must be a HaselModel or HaselParameters, got {type(model).__name__}")
    t0 = time.perf_counter()
    tip, steps = simulate_tip(model, dataset, dt_s)
    wall = time.perf_counter() - t0
    m = dataset.scored
    return ReplayResult(dataset=dataset, tip_sim_m=tip, fit_pct=nrmse_fit_pct(dataset.tip_m[m], tip[m]),
                        rmse_m=rmse(dataset.tip_m[m], tip[m]), steps=steps, wall_s=wall)
