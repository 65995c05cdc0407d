"""What is fitted: :class:`FitSpec` (parameter names, free/fixed, bounds, scaling).

Parameters are addressed by name:

* a base parameter of :class:`hasel_model.HaselParameters` (``K_b``, ``b``,
  ``L``, ``gamma1``, ``gamma2``, ``R``, ``m``, ``g``, ...): one value for all
  subsystems;
* ``<name>[i]``: subsystem ``i`` only (0-based), e.g. ``K_b[2]``;
* ``<extension>.<param>``: a parameter of a model extension (a subclass of
  ``hasel_model.extensions.ModelElement``) declared with :class:`ExtensionSpec`,
  or any name a custom ``model_builder`` understands.

The model for a set of values is built by ``model_builder(values)`` where
``values`` maps every named parameter (free and fixed) to a float. The default
builder applies base names to ``base`` with ``HaselParameters.replace`` and
constructs each extension as ``cls(**its params)``. A custom builder must be a
picklable callable (a module-level function or an instance of a module-level
class) for the fit to run its simulations in worker processes.
"""
from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from hasel_model import PER_SUBSYSTEM, SCALARS, HaselModel, HaselParameters

from .errors import FitSpecError

#: The paper's free set (sec. 3).
DEFAULT_FREE = ("K_b", "b", "L", "gamma1", "gamma2")

_INDEXED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


@dataclasses.dataclass(frozen=True)
class ExtensionSpec:
    """A model extension whose parameters the fit may address.

    Parameters
    ----------
    cls : type
        A ``ModelElement`` subclass, constructed as ``cls(**params)``.
    params : dict
        Its parameters and their initial (or fixed) values.
    name : str, optional
        Prefix of its parameter names (default ``cls.name``).
    """

    cls: type
    params: Mapping[str, float]
    name: str | None = None

    @property
    def prefix(self) -> str:
        fallback: str = getattr(self.cls, "name", self.cls.__name__)
        return self.name or fallback


class DefaultBuilder:
    """Builds a HaselModel from ``base``, the values of base names and the extensions."""

    def __init__(self, base: HaselParameters, extensions: Sequence[ExtensionSpec] = ()):
        self.base = base
        self.extensions = tuple(extensions)

    def parameters(self, values: Mapping[str, float]) -> HaselParameters:
        """The base parameters with every base-named value applied."""
        changes: dict[str, Any] = {}
        arrays: dict[str, np.ndarray] = {}
        for key, v in values.items():
            if "." in key:
                continue
            m = _INDEXED.match(key)
            if m:
                pname, i = m.group(1), int(m.group(2))
                arr = arrays.setdefault(pname, np.array(changes.get(pname, self.base.values[pname]),
                                                        dtype=float).copy())
                arr[i] = v
            else:
                changes[key] = float(v)
                if key in arrays:  # a scalar set after an element: scalar wins, then elements
                    arrays[key][:] = v
        changes.update(arrays)
        return self.base.replace(**changes) if changes else self.base

    def __call__(self, values: Mapping[str, float]) -> HaselModel:
        params = self.parameters(values)
        exts = []
        for e in self.extensions:
            kw = {k: float(values.get(f"{e.prefix}.{k}", v)) for k, v in e.params.items()}
            exts.append(e.cls(**kw))
        return HaselModel(params, extensions=exts)


class FitSpec:
    """The parameters of a fit: which are free, their start, bounds and scaling.

    Parameters
    ----------
    base : HaselParameters, optional
        Values of every base parameter not named otherwise (default
        ``HaselParameters.default(4)``).
    free : sequence of str
        Names of the free parameters (default: the paper's K_b, b, L, gamma1, gamma2).
    initial : dict, optional
        Initial guesses of free parameters and values of fixed named ones
        (override ``base`` and the extensions' params).
    bounds : dict, optional
        ``{name: (lower, upper)}``; ``None`` for an open side. With any finite
        bound the fit uses 'trf' instead of 'lm'.
    log_scale : bool or sequence of str
        True (default): fit log(theta) for every free parameter whose initial
        value is positive and whose lower bound is >= 0 (positivity kept,
        better conditioning). A sequence: only those names.
    extensions : sequence of ExtensionSpec
        Model extensions and their parameters (named ``<prefix>.<param>``).
    model_builder : callable, optional
        ``values -> HaselModel``; replaces the default builder. Names it
        understands must appear in ``initial`` (or ``extensions``).

    Raises
    ------
    FitSpecError
        Unknown names, free parameters with no value, bad bounds.
    """

    def __init__(self, base: HaselParameters | None = None, free: Sequence[str] = DEFAULT_FREE,
                 initial: Mapping[str, float] | None = None,
                 bounds: Mapping[str, tuple] | None = None, log_scale=True,
                 extensions: Sequence[ExtensionSpec] = (),
                 model_builder: Callable[[Mapping[str, float]], HaselModel] | None = None):
        self.base = HaselParameters.default(4) if base is None else base
        if not isinstance(self.base, HaselParameters):
            raise FitSpecError(f"base must be HaselParameters, got {type(self.base).__name__}")
        self.extensions = tuple(extensions)
        self.custom_builder = model_builder is not None
        self.builder = (model_builder if model_builder is not None
                        else DefaultBuilder(self.base, self.extensions))
        if isinstance(free, str):
            free = [s for s in (x.strip() for x in free.split(",")) if s]
        self.free = tuple(free)
        if len(set(self.free)) != len(self.free):
            raise FitSpecError(f"free parameters must be distinct, got {list(self.free)}")
        if not self.free:
            raise FitSpecError("at least one free parameter is needed")
        initial = dict(initial or {})
        # every named value: extensions' params, then the free set, then 'initial'
        values: dict[str, float] = {}
        for e in self.extensions:
            for k, v in e.params.items():
                values[f"{e.prefix}.{k}"] = float(v)
        for name in self.free:
            if name not in initial and name not in values:
                values[name] = self._base_value(name)
        for name, v in initial.items():
            self._check_name(name)
            try:
                values[name] = float(v)
            except (TypeError, ValueError) as exc:
                raise FitSpecError(f"initial value of {name!r} must be a number, got {v!r}") from exc
        for name in self.free:
            self._check_name(name)
        for name, v in values.items():
            if not math.isfinite(v):
                raise FitSpecError(f"initial value of {name!r} must be finite, got {v}")
        self.values0 = values
        self.bounds = {}
        for name, b in (bounds or {}).items():
            if name not in self.free:
                raise FitSpecError(f"bound given for {name!r}, which is not free; free: {list(self.free)}")
            try:
                lo, hi = b
                lo = -math.inf if lo is None else float(lo)
                hi = math.inf if hi is None else float(hi)
            except (TypeError, ValueError) as exc:
                raise FitSpecError(f"bounds of {name!r} must be (lower, upper), got {b!r}") from exc
            if not lo < hi:
                raise FitSpecError(f"bounds of {name!r}: lower {lo} must be below upper {hi}")
            if not lo <= values[name] <= hi:
                raise FitSpecError(f"initial value of {name!r} = {values[name]:g} lies outside its "
                                   f"bounds [{lo:g}, {hi:g}]")
            self.bounds[name] = (lo, hi)
        if log_scale is True:
            self.log = tuple(n for n in self.free
                             if values[n] > 0 and self.bounds.get(n, (0.0, 0.0))[0] >= 0)
        elif log_scale is False or log_scale is None:
            self.log = ()
        else:
            self.log = tuple(log_scale)
            for n in self.log:
                if n not in self.free:
                    raise FitSpecError(f"log_scale names {n!r}, which is not free; free: {list(self.free)}")
                if values[n] <= 0:
                    raise FitSpecError(f"log_scale needs a positive initial value, {n!r} = {values[n]:g}")

    # ----------------------------------------------------------- naming
    def known_names(self) -> list:
        ext = [f"{e.prefix}.{k}" for e in self.extensions for k in e.params]
        return sorted(PER_SUBSYSTEM) + sorted(SCALARS) + ext

    def _check_name(self, name: str) -> None:
        if name in PER_SUBSYSTEM or name in SCALARS:
            return
        m = _INDEXED.match(name)
        if m and m.group(1) in PER_SUBSYSTEM:
            i = int(m.group(2))
            if i >= self.base.n:
                raise FitSpecError(f"{name!r}: subsystem index {i} out of range 0..{self.base.n - 1}")
            return
        if "." in name:
            prefixes = {e.prefix: e for e in self.extensions}
            pre, par = name.split(".", 1)
            if pre in prefixes and par in prefixes[pre].params:
                return
            if self.custom_builder:
                return
            raise FitSpecError(f"unknown extension parameter {name!r}; declared: "
                               f"{[f'{e.prefix}.{k}' for e in self.extensions for k in e.params] or 'none'}"
                               " (declare it with ExtensionSpec, or pass a model_builder)")
        if self.custom_builder:
            return
        raise FitSpecError(f"unknown parameter {name!r}; allowed: {self.known_names()} or name[i] "
                           "for one subsystem")

    def _base_value(self, name: str) -> float:
        self._check_name(name)
        m = _INDEXED.match(name)
        if m:
            return float(self.base.values[m.group(1)][int(m.group(2))])
        if name in SCALARS:
            return float(getattr(self.base, name))
        if name in PER_SUBSYSTEM:
            arr = self.base.values[name]
            if not np.all(arr == arr[0]):
                raise FitSpecError(f"{name!r} differs across subsystems ({arr.tolist()}); free it per "
                                   f"subsystem as {name}[i], or give an initial value for all")
            return float(arr[0])
        raise FitSpecError(f"{name!r} has no base value; give it in 'initial'")

    # ------------------------------------------------------ coordinates
    def to_z(self, values: Mapping[str, float]) -> np.ndarray:
        """Fitted coordinates z of the free values (0 at the initial guess)."""
        z = np.empty(len(self.free))
        for j, n in enumerate(self.free):
            v0 = self.values0[n]
            z[j] = math.log(values[n] / v0) if n in self.log else (values[n] - v0) / _lin_scale(v0)
        return z

    def from_z(self, z) -> dict:
        """Every named value for fitted coordinates z."""
        vals = dict(self.values0)
        for j, n in enumerate(self.free):
            v0 = self.values0[n]
            vals[n] = v0 * math.exp(z[j]) if n in self.log else v0 + z[j] * _lin_scale(v0)
        return vals

    def dtheta_dz(self, z) -> np.ndarray:
        """Diagonal of d(theta)/dz (the chain rule for the covariance)."""
        vals = self.from_z(z)
        return np.array([vals[n] if n in self.log else _lin_scale(self.values0[n]) for n in self.free])

    def z_bounds(self):
        """(lower, upper) arrays in z coordinates."""
        lo = np.full(len(self.free), -np.inf)
        hi = np.full(len(self.free), np.inf)
        for j, n in enumerate(self.free):
            if n not in self.bounds:
                continue
            a, b = self.bounds[n]
            v0 = self.values0[n]
            if n in self.log:
                lo[j] = math.log(a / v0) if a > 0 else -np.inf
                hi[j] = math.log(b / v0) if math.isfinite(b) else np.inf
            else:
                s = _lin_scale(v0)
                lo[j], hi[j] = (a - v0) / s, (b - v0) / s
        return lo, hi

    @property
    def bounded(self) -> bool:
        lo, hi = self.z_bounds()
        return bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))

    def build(self, values: Mapping[str, float]) -> HaselModel:
        """The model for a set of named values."""
        return self.builder(values)

    def parameters(self, values: Mapping[str, float]) -> HaselParameters | None:
        """The HaselParameters for the values (None with a custom builder)."""
        if isinstance(self.builder, DefaultBuilder):
            return self.builder.parameters(values)
        model = self.builder(values)
        return model.params

    def __repr__(self) -> str:
        return f"FitSpec(free={list(self.free)}, log={list(self.log)}, bounds={self.bounds})"


def _lin_scale(v0: float) -> float:
    return abs(v0) if v0 != 0 else 1.0
