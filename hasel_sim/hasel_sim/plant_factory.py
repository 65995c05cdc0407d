"""Build the simulated plant's model from names and settings. Imports no ROS.

Every plant of the sim goes through :func:`build_model`, so the model
extensions ("unknown" effects recorded on purpose for the diagnosis work) are
switched on by name:

* a registered short name: the ``name`` attribute of any
  :class:`hasel_model.extensions.ModelElement` subclass found in the modules of
  :data:`EXTENSION_MODULES` (those that exist);
* or a dotted path ``package.module:ClassName`` to any ModelElement subclass.

Extension settings come as ``{extension_name: {param: value}}`` (the sim node
takes them as one YAML string).
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil

import yaml

from hasel_model import HaselModel, HaselParameters
from hasel_model.extensions import ModelElement

__all__ = ["EXTENSION_MODULES", "UnknownExtensionError", "available_extensions",
           "build_model", "build_parameters", "parse_extension_params", "resolve_extension"]

#: Packages searched (with their submodules) for ModelElement subclasses.
EXTENSION_MODULES = ("hasel_model.extensions", "hasel_diagnosis.extensions",
                     "hasel_diagnosis.elements")


class UnknownExtensionError(LookupError):
    """An extension name that maps to no ModelElement subclass."""


def _iter_modules(root: str):
    try:
        mod = importlib.import_module(root)
    except ImportError:
        return
    yield mod
    for info in pkgutil.iter_modules(getattr(mod, "__path__", []) or []):
        try:
            yield importlib.import_module(f"{root}.{info.name}")
        except ImportError:
            continue


def available_extensions() -> dict:
    """Registered short names -> ModelElement subclasses (found at call time)."""
    found: dict[str, type[ModelElement]] = {}
    for root in EXTENSION_MODULES:
        for mod in _iter_modules(root):
            for _, cls in inspect.getmembers(mod, inspect.isclass):
                if issubclass(cls, ModelElement) and cls is not ModelElement:
                    found.setdefault(getattr(cls, "name", cls.__name__), cls)
    return found


def resolve_extension(name: str) -> type:
    """The ModelElement subclass for a short name or a ``module:Class`` path."""
    if not isinstance(name, str) or not name.strip():
        raise UnknownExtensionError(f"extension name must be a non-empty string, got {name!r}")
    name = name.strip()
    if ":" in name:
        mod_name, _, cls_name = name.partition(":")
        try:
            cls = getattr(importlib.import_module(mod_name), cls_name)
        except (ImportError, AttributeError) as exc:
            raise UnknownExtensionError(f"cannot import extension {name!r}: {exc}") from exc
        if not (inspect.isclass(cls) and issubclass(cls, ModelElement)):
            raise UnknownExtensionError(f"{name!r} is not a ModelElement subclass")
        return cls
    registry = available_extensions()
    if name not in registry:
        raise UnknownExtensionError(
            f"unknown model extension {name!r}; available: {sorted(registry) or '(none yet)'}"
            " (or give 'package.module:ClassName')")
    return registry[name]


def parse_extension_params(text) -> dict:
    """``{name: {param: value}}`` from a YAML mapping string (empty -> {})."""
    if text is None or (isinstance(text, str) and not text.strip()):
        return {}
    data = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError("extension_params must be a YAML mapping {extension: {param: value}}, "
                         f"got {text!r}")
    return {str(k): dict(v) for k, v in data.items()}


def build_parameters(n: int = 4, parameters_file: str = "", reading: str = "") -> HaselParameters:
    """Model parameters: from a YAML file, from the table with a reading, or the default."""
    if parameters_file:
        params = HaselParameters.load_yaml(parameters_file)
        if params.n != n:
            raise ValueError(f"{parameters_file} has n = {params.n} subsystems, "
                             f"but n_subsystems = {n}")
        return params
    if reading:
        return HaselParameters.from_table(n, reading)
    return HaselParameters.default(n=n)


def build_model(params: HaselParameters, extensions=(), extension_params=None) -> HaselModel:
    """A HaselModel with the named extensions instantiated with their settings.

    Raises
    ------
    UnknownExtensionError
        For a name that resolves to no element.
    ValueError
        For settings of an extension that is not enabled.
    """
    extension_params = parse_extension_params(extension_params)
    names = [str(e).strip() for e in extensions if str(e).strip()]
    elements = []
    for name in names:
        cls = resolve_extension(name)
        kwargs = extension_params.get(name, extension_params.get(getattr(cls, "name", ""), {}))
        elements.append(cls(**kwargs))
    stray = set(extension_params) - set(names) - {getattr(e, "name", "") for e in elements}
    if stray:
        raise ValueError(f"extension_params given for extensions that are not enabled: "
                         f"{sorted(stray)} (enabled: {names})")
    return HaselModel(params, extensions=elements)
