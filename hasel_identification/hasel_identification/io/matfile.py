"""MATLAB ``.mat`` files (v4 to v7.2, through scipy.io.loadmat).

Each channel is a variable (a vector); ``a.b`` names field ``b`` of struct
``a``. Names and scale factors follow :mod:`hasel_identification.io.columns`.
MATLAB v7.3 files are HDF5 and are not read: re-save with ``save -v7``.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..dataset import Dataset
from ..errors import CorruptDataError, MissingChannelError
from .columns import REQUIRED, resolve


def read_mat(path, variables: Mapping[str, str] | None = None, scale: Mapping[str, float] | None = None,
             name: str | None = None, role: str = "estimation") -> Dataset:
    """Load a ``.mat`` file into a :class:`Dataset`.

    Parameters
    ----------
    path : str or Path
    variables : dict, optional
        ``{channel: variable name}``; default names ``t_s``, ``voltage_v``,
        ``tip_m``, ``current_a``; ``rec.x`` is field ``x`` of struct ``rec``.
    scale : dict, optional
        ``{channel: factor}`` to reach SI units.
    name, role : str
        Passed to :class:`Dataset`.
    """
    import scipy.io

    p = Path(path)
    label = name or p.name
    names, factors = resolve(variables, scale)
    if not p.is_file():
        raise CorruptDataError(f".mat file {str(p)!r} does not exist")
    try:
        mat = scipy.io.loadmat(str(p), squeeze_me=True, struct_as_record=False)
    except NotImplementedError as exc:
        raise CorruptDataError(f".mat file {str(p)!r} is MATLAB v7.3 (HDF5), which is not read; "
                               "re-save it with save(..., '-v7')") from exc
    except Exception as exc:
        raise CorruptDataError(f".mat file {str(p)!r} cannot be read: {type(exc).__name__}: {exc}") from exc
    present = sorted(k for k in mat if not k.startswith("__"))
    ch = {}
    for c, var in names.items():
        value = _lookup(mat, var)
        if value is None:
            if c in REQUIRED:
                raise MissingChannelError(
                    f".mat file {str(p)!r} has no variable {var!r} for {c}; variables present: "
                    f"{_describe(mat, present)}. Name it with the mapping, e.g. "
                    f"variables={{'{c}': '<name>'}} (CLI: --columns {c}=<name>)",
                    missing=var, available=present)
            continue
        try:
            ch[c] = np.asarray(value, dtype=float).ravel() * factors[c]
        except (TypeError, ValueError) as exc:
            raise CorruptDataError(f".mat file {str(p)!r}: variable {var!r} is not numeric") from exc
    meta = {"source": str(p), "format": "mat", "variables": {c: names[c] for c in ch},
            "scale": {c: factors[c] for c in ch}}
    return Dataset(t_s=ch["t_s"], voltage_v=ch["voltage_v"], tip_m=ch["tip_m"],
                   current_a=ch.get("current_a"), name=label, role=role, meta=meta)


def write_mat(path, dataset: Dataset) -> Path:
    """Write a dataset with the default variable names (SI units)."""
    import scipy.io

    d = {"t_s": dataset.t_s, "voltage_v": dataset.voltage_v, "tip_m": dataset.tip_m}
    if dataset.current_a is not None:
        d["current_a"] = dataset.current_a
    scipy.io.savemat(str(path), d)
    return Path(path)


def _lookup(mat, dotted: str):
    obj = mat
    for i, part in enumerate(dotted.split(".")):
        if i == 0:
            obj = obj.get(part) if isinstance(obj, dict) else None
        else:
            obj = getattr(obj, part, None)
        if obj is None:
            return None
    return obj


def _describe(mat, present):
    out = []
    for k in present:
        v = mat[k]
        fields = getattr(v, "_fieldnames", None)
        out.append(f"{k}{{{', '.join(fields)}}}" if fields else k)
    return out
