"""Residual evaluation for the fit, serial or on worker processes.

One task is one simulation: a point z of the fitted coordinates and one
dataset. A batch of tasks (the Jacobian's columns times the datasets) runs on
a ``ProcessPoolExecutor``; the problem (spec, datasets, step) is sent to each
worker once, at start-up.
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from hasel_model import HaselModelError

from .dataset import Dataset
from .simulation import simulate_tip
from .spec import FitSpec


@dataclass
class Problem:
    """What every simulation of the fit needs."""

    spec: FitSpec
    datasets: Sequence[Dataset]
    dt_s: float

    def penalty(self, d: int) -> np.ndarray:
        """Residual returned when the model fails (a cost far above any fit)."""
        ds = self.datasets[d]
        y = ds.tip_m[ds.scored]
        scale = max(10.0 * float(np.sqrt(np.mean(y * y))), 1e-3)
        return np.full(y.size, scale)

    def evaluate(self, z, d: int, replay=None):
        """Residual (sim - measured) of dataset d at z, with bookkeeping.

        ``replay``: step end times of an earlier simulation of dataset d to follow
        (finite-difference columns of the Jacobian). Returns (residual, steps,
        seconds, error message or None, this run's step end times or None).
        """
        ds = self.datasets[d]
        t0 = time.perf_counter()
        times = None
        try:
            model = self.spec.build(self.spec.from_z(z))
            tip, steps, times = simulate_tip(model, ds, self.dt_s, steps=replay,
                                             return_steps=True)
            r = (tip - ds.tip_m)[ds.scored]
            if not np.all(np.isfinite(r)):
                raise FloatingPointError("non-finite simulated tip")
            err = None
        except (HaselModelError, FloatingPointError, ValueError, ArithmeticError) as exc:
            r, steps, err = self.penalty(d), 0, f"{type(exc).__name__}: {exc}"
        return r, steps, time.perf_counter() - t0, err, times


_WORKER_PROBLEM: Problem | None = None


def _init_worker(blob: bytes) -> None:
    global _WORKER_PROBLEM
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER_PROBLEM = pickle.loads(blob)


def _run(task):
    z, d, replay = task
    return _WORKER_PROBLEM.evaluate(np.asarray(z), d, replay)


class Evaluator:
    """Evaluates residuals for batches of points, in parallel when workers > 1.

    Attributes
    ----------
    n_simulations : int
        Simulations run so far.
    sim_seconds : float
        Their summed wall time (per-simulation cost = sim_seconds / n_simulations).
    steps : int
        Integrator steps taken in all.
    failures : list of str
        Messages of simulations that failed (the penalty residual was used).
    """

    def __init__(self, problem: Problem, workers: int = 2):
        self.problem = problem
        self.workers = max(1, int(workers))
        self.n_simulations = 0
        self.sim_seconds = 0.0
        self.steps = 0
        self.failures: list = []
        self._pool = None
        if self.workers > 1:
            try:
                blob = pickle.dumps(problem)
            except Exception as exc:  # a custom builder that does not pickle
                self.parallel_note = f"serial: the problem does not pickle ({type(exc).__name__}: {exc})"
                self.workers = 1
            else:
                ctx = multiprocessing.get_context("fork") if hasattr(os, "fork") else None
                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                                 initializer=_init_worker, initargs=(blob,))
                self.parallel_note = f"{self.workers} worker processes"
        if self.workers == 1 and not hasattr(self, "parallel_note"):
            self.parallel_note = "serial"

    @property
    def n_datasets(self) -> int:
        return len(self.problem.datasets)

    def residuals(self, points, replay=None) -> list:
        """For each point z, the residual vector concatenated over the datasets.

        ``replay``: per dataset, step end times to follow (or None); the step end
        times of every run are left in :attr:`last_step_times` (per point, per dataset).
        """
        rep = list(replay) if replay is not None else [None] * self.n_datasets
        tasks = [(np.asarray(z, dtype=float), d, rep[d]) for z in points
                 for d in range(self.n_datasets)]
        if self._pool is not None and len(tasks) > 1:
            outs = list(self._pool.map(_run, tasks))
        else:
            outs = [self.problem.evaluate(z, d, r) for z, d, r in tasks]
        res = []
        self.last_step_times = []
        for i in range(len(points)):
            parts = outs[i * self.n_datasets:(i + 1) * self.n_datasets]
            res.append(np.concatenate([p[0] for p in parts]))
            self.last_step_times.append([p[4] for p in parts])
            for _r, steps, secs, err, _times in parts:
                self.n_simulations += 1
                self.sim_seconds += secs
                self.steps += steps
                if err is not None:
                    self.failures.append(err)
        return res

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
