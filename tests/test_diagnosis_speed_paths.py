"""The diagnosis' speed paths (issue 28) change its cost, never its result: the fits run the
graded quasi-static schedule and the tip load's inertial path at reduced.INERTIAL_RTOL; a
diagnosis on two workers (candidate starts as separate jobs, the baseline's columns on
threads, the leaders' polish beside the refits) gives the serial run's fits exactly; and
a candidate's fit stays within its budget of simulations."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hidden_effects import draw_base, generate
from record_cache import cached

from hasel_diagnosis import diagnose, fit
from hasel_diagnosis.data import Record
from hasel_diagnosis.reduced import INERTIAL_RTOL, JUMP_FRACTION
from hasel_model import HaselParameters
from hasel_model.fast import FastSimulator


def _record(kind, seed, duration_s):
    P, _ = draw_base(np.random.default_rng(seed + 1), 0.2)
    d = cached(generate, kind, seed=seed, duration_s=duration_s, P=P)
    return Record(d["t_s"], d["voltage_v"], d["tip_m"])


def _spy(monkeypatch, name):
    calls = []
    orig = getattr(FastSimulator, name)

    def spy(self, *a, **kw):
        run = orig(self, *a, **kw)
        calls.append((self, kw, run))
        return run
    monkeypatch.setattr(FastSimulator, name, spy)
    return calls


def test_fits_run_the_graded_schedule(monkeypatch):
    data = fit.prepare(_record("creep", 5, 6.0))
    calls = _spy(monkeypatch, "quasistatic")
    model = fit.CandidateModel(data, HaselParameters.default(n=4), "creep")
    model.simulate(np.array([0.202, 0.0199, 150.0, 1.0433, 7.67, 0.01, 1.0]))
    (_, kw, run), = calls
    assert kw["jump_v"] == pytest.approx(JUMP_FRACTION * np.max(np.abs(data.u_native)))
    assert run.stats["steps"] >= data.t_fit.size - 1          # graded steps were counted


def test_tip_load_runs_the_inertial_path_at_the_diagnosis_tolerance(monkeypatch):
    data = fit.prepare(_record("tip_load", 5, 4.0))
    calls = _spy(monkeypatch, "simulate")
    model = fit.CandidateModel(data, HaselParameters.default(n=4), "tip_load")
    model.simulate(np.array([0.202, 0.0199, 150.0, 1.0433, 7.67, 5e-3]))
    assert calls and all(sim.rtol == INERTIAL_RTOL for sim, _, _ in calls)


def test_a_candidate_fit_stays_within_its_simulation_budget(monkeypatch):
    """One start of one candidate: grid scan + stage 1 (10 evaluations) + joint polish
    (6), each evaluation with its finite-difference columns. A change that made the fits
    longer (more evaluations, a second polish) would show here before in a benchmark."""
    data = fit.prepare(_record("retention", 7, 6.0))
    base = fit.fit(data, HaselParameters.default(n=4), None, max_nfev=10)
    n = [0]
    orig = fit.CandidateModel.simulate

    def counted(self, values):
        n[0] += 1
        return orig(self, values)
    monkeypatch.setattr(fit.CandidateModel, "simulate", counted)
    res = fit.fit_candidate_from(data, base.base, "retention")
    grid = int(np.prod([len(s.initial) for s in fit.CATALOGUE["retention"].PARAMS]))
    n_ext = len(fit.CATALOGUE["retention"].PARAMS)
    n_all = n_ext + len(fit.BASE_FREE)
    budget = grid + (10 * (1 + n_ext) + 2) + (6 * (1 + n_all) + 2)
    assert res is not None and res.nfev <= 16
    assert 0 < n[0] <= budget, (n[0], budget)


def test_two_workers_give_the_serial_diagnosis():
    """About 5 s on 2 cores (an 8 s record, every candidate fitted)."""
    rec = _record("retention", 7, 8.0)
    one = diagnose.run(rec, workers=1, fit_when_white=True)
    two = diagnose.run(rec, workers=2, fit_when_white=True)
    s1, s2 = one["summary"], two["summary"]
    assert s1["candidates_fitted"] and len(s1["candidates"]) == len(fit.CATALOGUE)
    assert s1["baseline"]["params"] == s2["baseline"]["params"]
    for name, c in s1["candidates"].items():
        assert c["params"] == s2["candidates"][name]["params"], name
    for key in ("cause", "status", "ranking", "plausible", "baseline_refits"):
        assert s1[key] == s2[key], key
