"""The Peano family behind ``hasel-identify --family peano`` and ``hasel-diagnose --family peano``.

Until the two families share one pipeline (issue 24), the command lines reach the
Peano code of today: :func:`hasel_diagnosis.peano_fit.diagnose_peano` (the
diagnosis, and its baseline fit as the identification) on a :class:`PeanoData`
built here from the datasets the shared reader loaded
(:func:`hasel_identification.cli_inputs.load_split`).

Split: one estimation recording; ``--split FRACTION`` scores its first FRACTION
of the duration as estimation and the rest as validation (samples as recorded,
t < t0 + FRACTION * duration estimates). ``--validate`` recordings are appended
after a rest at 0 V (``GAP_S``, unscored), as the curling diagnosis joins them.
Samples the reader does not score (``--window``'s warm-up, masked or held
samples) are scored in neither part.
"""
from __future__ import annotations

import numpy as np

from hasel_identification.errors import DataError

from .peano_fit import BASE_FREE, PEANO_CANDIDATES, PeanoData, diagnose_peano, fit_peano

#: rest at 0 V between the record and each separate validation record, s (unscored).
GAP_S = 30.0


def peano_data(est: list, val: list, fraction: float | None, name: str | None = None) -> PeanoData:
    """One uniform series with estimation/validation masks (see the module docstring)."""
    if len(est) != 1:
        raise DataError(f"the Peano family is fitted on one estimation recording, got {len(est)}")
    if fraction is None and not val:
        raise DataError("the Peano fit scores a validation part: give --split FRACTION (e.g. "
                        "0.667: the last third validates) or --validate DATA")
    d = est[0] if est[0].is_uniform else est[0].resample()
    dt = d.dt_s
    t = d.t_s - d.t_s[0]
    scored = np.asarray(d.scored, bool)
    u, y = [np.asarray(d.voltage_v, float)], [np.asarray(d.tip_m, float)]
    if fraction is not None:
        t_split = float(fraction) * (t[-1])
        e_mask, v_mask = [scored & (t < t_split)], [scored & (t >= t_split)]
    else:
        e_mask, v_mask = [scored], [np.zeros(t.size, bool)]
    for v in val:
        v = v if v.is_uniform else v.resample()
        if abs(v.dt_s - dt) > 1e-3 * dt:
            raise DataError(f"validation record {v.name} has spacing {v.dt_s:g} s, the data {dt:g} s")
        ng = int(round(GAP_S / dt))
        u += [np.zeros(ng), np.asarray(v.voltage_v, float)]
        y += [np.zeros(ng), np.asarray(v.tip_m, float)]
        e_mask += [np.zeros(ng, bool), np.zeros(v.n_samples, bool)]
        v_mask += [np.zeros(ng, bool), np.asarray(v.scored, bool)]
    yy = np.concatenate(y)
    e, vm = np.concatenate(e_mask), np.concatenate(v_mask)
    ok = np.isfinite(yy)
    try:
        return PeanoData(dt, np.concatenate(u), np.nan_to_num(yy), e & ok, vm & ok,
                         name or d.name)
    except ValueError as exc:
        raise DataError(str(exc)) from exc


def describe_split(data: PeanoData) -> str:
    """``"t >= 293.33 s of the record (14667 scored samples; 29273 estimate)"``."""
    iv = np.flatnonzero(data.val)
    start = f"from t = {iv[0] * data.dt_s:.6g} s" if iv.size else "none"
    return (f"{start} ({int(data.val.sum())} scored samples; {int(data.est.sum())} estimate), "
            f"integration step {data.h_s * 1e3:g} ms")


def check_free(free) -> tuple:
    free = tuple(free)
    from .peano_fit import BASE_BOUNDS

    bad = [f for f in free if f not in BASE_BOUNDS]
    if bad or not free:
        raise DataError(f"--free {','.join(bad) or '(empty)'}: the Peano family frees a subset of "
                        f"{','.join(BASE_BOUNDS)} (default {','.join(BASE_FREE)})")
    return free


def identify(data: PeanoData, base, free=BASE_FREE, elements=None, progress=None):
    """The identified Peano model: the diagnosis's baseline fit (its two base starts) when the
    model has no element; with one element (a model file's), its parameters start at the
    file's values and are fitted with the free base ones (``fit_peano``)."""
    elements = dict(elements or {})
    if len(elements) > 1:
        raise DataError(f"the Peano fit takes one element at a time; the model has {sorted(elements)}")
    if not elements:
        return diagnose_peano(data, base, candidates=[], free=free, progress=progress)["baseline"]
    (name, values), = elements.items()
    specs = PEANO_CANDIDATES[name][1]
    start = [tuple(float(values[s.name]) for s in specs)]
    return fit_peano(data, base, name, free=free, starts_ext=start, max_nfev=25)


def element_values(result) -> dict:
    """``{element: {param: value}}`` of a Peano fit result (its candidate's parameters)."""
    if not result.candidate:
        return {}
    pre = f"{result.candidate}."
    return {result.candidate: {k[len(pre):]: float(v) for k, v in result.params.items()
                               if k.startswith(pre)}}


__all__ = ["peano_data", "identify", "element_values", "check_free", "describe_split", "GAP_S"]
