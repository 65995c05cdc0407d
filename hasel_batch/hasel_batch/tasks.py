"""One record, one task: load it, identify and/or diagnose it, return one flat table row.

The task calls only the libraries' public entry points:
``hasel_identification.io.load`` (bags, CSV, .mat; ``.npz`` through
``hasel_diagnosis.data.load_record``), ``hasel_identification.identify`` and
``hasel_diagnosis.diagnose.run``. With ``mode="both"`` the identified
parameters are the diagnosis's baseline (the pipeline hasel-identify ->
hasel-diagnose --baseline). A bad record (unreadable, wrong units, too short)
or a fit that fails gives a row with ``status="failed"``, the error's kind
("data" or "fit") and its message; anything else the task raises is caught by
the executor and reported as kind "crash". A record cut off at its end (a bag whose
recorder was killed, a CSV whose last line was cut) is done on what was complete and its
row's ``cut`` says what was cut.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

MODES = ("identify", "diagnose", "both")


@dataclasses.dataclass(frozen=True)
class Settings:
    """Everything besides the record that decides a task's result (part of the skip hash).

    Attributes
    ----------
    mode : {"identify", "diagnose", "both"}
    free : tuple of str
        Free parameters of the identification.
    dt_s : float
        Identification simulation step, s.
    dt_fit_s : float
        Diagnosis fit grid step, s.
    candidates : tuple of str or None
        Diagnosis catalogue subset (None: all).
    max_nfev : int or None
        Limit on the identification's residual evaluations.
    baseline_yaml : str
        Text of a HaselParameters YAML used as the initial/base parameters ("" = defaults).
    unit_check : bool
        Check the channels' magnitudes against their SI units.
    """

    mode: str = "both"
    free: tuple = ("K_b", "b", "L", "gamma1", "gamma2")
    dt_s: float = 0.01
    dt_fit_s: float = 0.02
    candidates: tuple | None = None
    max_nfev: int | None = None
    baseline_yaml: str = ""
    unit_check: bool = True

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r} is not one of {MODES}")
        if not (self.dt_s > 0 and self.dt_fit_s > 0):
            raise ValueError(f"dt_s and dt_fit_s must be > 0 s, got {self.dt_s}, {self.dt_fit_s}")

    def check(self) -> Settings:
        """Validate the names against the libraries (before any task runs); returns self.

        Raises ValueError naming what is allowed: an unknown free parameter, an unknown
        diagnosis candidate, a baseline YAML that is not HaselParameters.
        """
        from hasel_identification import FitSpec, IdentificationError
        from hasel_model import HaselModelError

        try:
            base = _baseline(self)
        except (HaselModelError, OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"the baseline parameters YAML cannot be read: {exc}") from exc
        if self.mode in ("identify", "both"):
            try:
                FitSpec(base=base, free=list(self.free))
            except IdentificationError as exc:
                raise ValueError(f"free parameters {list(self.free)}: {exc}") from exc
        if self.mode in ("diagnose", "both") and self.candidates is not None:
            from hasel_diagnosis.catalogue import CATALOGUE

            unknown = [c for c in self.candidates if c not in CATALOGUE]
            if unknown:
                raise ValueError(f"unknown diagnosis candidate(s) {unknown}; catalogue: {sorted(CATALOGUE)}")
        return self

    def digest(self) -> str:
        """sha256 of the settings (and the library versions, whose fits they select)."""
        text = json.dumps({"settings": dataclasses.asdict(self), "versions": _versions()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("hasel_model", "hasel_identification", "hasel_diagnosis", "hasel_batch"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = ""
    return out


def _baseline(settings: Settings):
    from hasel_model import HaselParameters

    if not settings.baseline_yaml:
        return HaselParameters.default(4)
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as fh:
        fh.write(settings.baseline_yaml)
    try:
        return HaselParameters.load_yaml(fh.name)
    finally:
        Path(fh.name).unlink(missing_ok=True)


def load_dataset(path, settings: Settings, role: str = "estimation"):
    """A uniformly sampled hasel_identification Dataset of the record at ``path``."""
    from hasel_identification import Dataset, io

    p = Path(path)
    if p.suffix.lower() == ".npz":
        from hasel_diagnosis.data import load_record

        r = load_record(p)
        ds = Dataset(t_s=r.t_s, voltage_v=r.voltage_v, tip_m=r.tip_m, name=p.stem, role=role)
    else:
        ds = io.load(p, role=role)
    if not ds.is_uniform:
        ds = ds.resample()
    if settings.unit_check:
        ds.check_units()
    return ds


def _finite(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _identify_row(result) -> dict:
    row = {}
    for k in result.free:
        row[f"id_{k}"] = _finite(result.values[k])
        row[f"id_{k}_std"] = _finite(result.std_errors[k])
    fe = [v for v in result.fit_estimation_pct.values() if v is not None]
    fv = [v for v in result.fit_validation_pct.values() if v is not None]
    row["id_fit_estimation_pct"] = _finite(sum(fe) / len(fe)) if fe else None
    row["id_fit_validation_pct"] = _finite(sum(fv) / len(fv)) if fv else None
    row["id_condition_number"] = _finite(result.condition_number)
    row["id_residual_std_m"] = _finite(result.residual_std_m)
    row["id_nfev"] = int(result.nfev)
    row["id_success"] = bool(result.success)
    return row


def _diagnose_row(summary: dict) -> dict:
    row = {f"diag_base_{k}": _finite(v) for k, v in summary["baseline"]["params"].items()}
    row.update({
        "diag_cause": summary["cause"] or "",
        "diag_verdict": summary["verdict"],
        "diag_plausible": ";".join(summary["plausible"]),
        "diag_fit_baseline_pct": _finite(summary["fit_baseline_pct"]),
        "diag_fit_extended_pct": _finite(summary["fit_extended_pct"]),
        "diag_gain_pct_points": _finite(summary["gain_pct_points"]),
        "diag_white_before": bool(summary["residual_white_before"]),
        "diag_white_after": bool(summary["residual_white_after"]),
        "diag_noise_rms_m": _finite(summary["noise_rms_m"]),
    })
    return row


def run_record(path, validate=(), settings: Settings | None = None, inner_workers: int = 1) -> dict:
    """Identify and/or diagnose one record; returns ``{"row": {...}, "detail": {...}}``.

    ``row`` holds the table's result columns and ``status``/``error_kind``/``error``;
    ``detail`` the JSON summaries of the identification and diagnosis.
    """
    from hasel_diagnosis.data import DataError as DiagDataError
    from hasel_identification import FitError, FitSpec, IdentificationError, identify
    from hasel_identification.io import cut_text
    from hasel_model import HaselModelError

    settings = Settings() if settings is None else settings
    row = {"status": "ok", "error_kind": "", "error": "", "cut": ""}
    detail = {}
    try:
        est = load_dataset(path, settings, "estimation")
        val = [load_dataset(v, settings, "validation").replace(name=f"val{i}:{Path(v).stem}")
               for i, v in enumerate(validate)]
        row["cut"] = "; ".join(c for c in (cut_text(d) for d in [est, *val]) if c)
        base = _baseline(settings)
        baseline_for_diagnosis = base
        if settings.mode in ("identify", "both"):
            spec = FitSpec(base=base, free=list(settings.free))
            res = identify([est], spec, validation=val, dt_s=settings.dt_s, workers=inner_workers,
                           max_nfev=settings.max_nfev)
            row.update(_identify_row(res))
            detail["identification"] = res.to_dict()
            if res.params is not None:
                baseline_for_diagnosis = res.params
        if settings.mode in ("diagnose", "both"):
            from hasel_diagnosis.data import Record
            from hasel_diagnosis.diagnose import run as diagnose

            rec = Record(est.t_s, est.voltage_v, est.tip_m, name=est.name)
            vrec = [Record(v.t_s, v.voltage_v, v.tip_m, name=v.name) for v in val]
            out = diagnose(rec, baseline_for_diagnosis, validation=vrec,
                           candidates=None if settings.candidates is None else list(settings.candidates),
                           workers=inner_workers, dt_fit_s=settings.dt_fit_s)
            row.update(_diagnose_row(out["summary"]))
            detail["diagnosis"] = out["summary"]
    except FitError as exc:
        row.update(status="failed", error_kind="fit", error=f"{type(exc).__name__}: {exc}")
    except (IdentificationError, DiagDataError, HaselModelError) as exc:
        row.update(status="failed", error_kind="data", error=f"{type(exc).__name__}: {exc}")
    return {"row": row, "detail": detail}
