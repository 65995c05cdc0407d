"""The registry of hardware backends: the driver's ``backend`` parameter picks one.

As ros2_control picks mock or real hardware by configuration behind one hardware
interface, the driver node builds its :class:`~hasel_driver.backend.Backend` from the
name in its ``backend`` parameter. Imports no ROS.

* ``modbus``: the networked DAQ (:class:`~hasel_driver.modbus_daq.ModbusDaqBackend`,
  register map from ``daq_config_file``, host/port/timeout overrides);
* ``mock``: :class:`~hasel_driver.mock_backend.MockBackend`, an in-process stand-in
  (voltage monitor = programmed voltage, a first-order tip): the driver node without
  hardware or network, for a dry run of a graph or a test;
* ``package.module:factory``: a backend outside this package; ``factory(settings)``
  returns a Backend.

A factory takes the node's parameter values (a mapping; it reads the keys it needs)
and returns an unconnected Backend. Nothing is imported until a backend is built, so
choosing ``mock`` never imports pymodbus.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping

from .backend import Backend

__all__ = ["BACKENDS", "BackendConfigError", "make_backend", "register_backend"]


class BackendConfigError(ValueError):
    """The ``backend`` setting names no registered backend, or its factory failed."""


BackendFactory = Callable[[Mapping], Backend]


def _modbus(settings: Mapping) -> Backend:
    from .modbus_daq import DaqConfig, ModbusDaqBackend

    daq = DaqConfig.from_yaml(settings.get("daq_config_file") or None,
                              host=settings.get("daq_host") or None,
                              port=settings.get("daq_port") or None,
                              timeout_s=settings.get("daq_timeout_s") or None)
    return ModbusDaqBackend(daq)


def _mock(settings: Mapping) -> Backend:
    from .mock_backend import make_mock_backend

    return make_mock_backend(settings)


#: name -> factory(settings) -> Backend
BACKENDS: dict[str, BackendFactory] = {"modbus": _modbus, "mock": _mock}


def register_backend(name: str, factory: BackendFactory) -> None:
    """Add (or replace) a named backend factory."""
    if not isinstance(name, str) or not name or ":" in name:
        raise BackendConfigError(f"backend name must be a non-empty string without ':', "
                                 f"got {name!r}")
    if not callable(factory):
        raise BackendConfigError(f"backend factory for {name!r} is not callable")
    BACKENDS[name] = factory


def _resolve(name: str) -> BackendFactory:
    if name in BACKENDS:
        return BACKENDS[name]
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise BackendConfigError(f"backend {name!r}: cannot load {attr!r} from "
                                     f"{module!r}: {exc}") from exc
        if not callable(factory):
            raise BackendConfigError(f"backend {name!r} is not callable")
        return factory
    raise BackendConfigError(f"unknown backend {name!r}; registered: "
                             f"{', '.join(sorted(BACKENDS))}, or 'package.module:factory'")


def make_backend(name: str, settings: Mapping | None = None) -> Backend:
    """Build the backend called ``name`` from ``settings`` (the driver's parameters).

    Raises
    ------
    BackendConfigError
        For an unknown name, a factory that cannot be loaded, or one that does not
        return a :class:`Backend`.
    """
    factory = _resolve(str(name).strip())
    backend = factory(dict(settings or {}))
    if not isinstance(backend, Backend):
        raise BackendConfigError(f"backend {name!r} returned {type(backend).__name__}, "
                                 "not a hasel_driver.backend.Backend")
    return backend
