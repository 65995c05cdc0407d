"""Catalogue of candidate causes of model discrepancy, looked up by name.

PH model elements (subclasses of :class:`hasel_model.extensions.ModelElement`):
``retention``, ``leakage``, ``creep``, ``friction``, ``tip_load``.
Signal-chain stages (pure functions of sample sequences, outside the PH core), the
rig's input and measurement chain: ``amplifier_bandwidth``, ``slew_limit`` (input,
the amplifier), ``sensor_latency``, ``sensor_averaging``, ``sensor_offset``,
``sensor_gain`` (output, the laser sensor and its DAQ channel).

>>> from hasel_diagnosis.catalogue import CATALOGUE, build_extensions
>>> elems = build_extensions(["retention"], {"retention": {"C_r": 2e-10}})
>>> HaselModel(P, extensions=elems)
"""
from __future__ import annotations

from .amplifier_bandwidth import AmplifierBandwidth
from .creep import ViscoelasticCreep
from .friction import Friction
from .leakage import Leakage
from .retention import ChargeRetention
from .sensor_averaging import SensorAveraging
from .sensor_latency import SensorLatency
from .sensor_offset_gain import SensorGain, SensorOffset
from .signal_chain import SignalStage
from .slew_limit import SlewLimit
from .spec import ParamSpec
from .tip_load import TipLoad

#: name -> class, every candidate of the catalogue.
CATALOGUE = {c.name: c for c in (ChargeRetention, Leakage, ViscoelasticCreep, Friction, TipLoad,
                                 AmplifierBandwidth, SlewLimit, SensorLatency, SensorAveraging,
                                 SensorOffset, SensorGain)}
#: the PH elements only (what HaselModel(extensions=...) accepts).
PH_ELEMENTS = {k: c for k, c in CATALOGUE.items() if c.kind == "ph"}
#: the signal-chain stages only.
SIGNAL_STAGES = {k: c for k, c in CATALOGUE.items() if c.kind != "ph"}


def lookup(name: str):
    """The catalogue class of ``name``; KeyError listing the names otherwise."""
    try:
        return CATALOGUE[name]
    except KeyError:
        raise KeyError(f"unknown candidate {name!r}; catalogue: {sorted(CATALOGUE)}") from None


def build_extensions(names, params=None) -> list:
    """Instances of the named PH elements, for ``HaselModel(P, extensions=...)``.

    Parameters
    ----------
    names : iterable of str
        Catalogue names of PH elements.
    params : dict, optional
        ``{name: {param: value}}`` or flat ``{"name.param": value}``.
    """
    params = dict(params or {})
    nested: dict[str, dict] = {}
    for k, v in params.items():
        if isinstance(v, dict):
            nested.setdefault(k, {}).update(v)
        elif "." in k:
            head, _, tail = k.partition(".")
            nested.setdefault(head, {})[tail] = v
        else:
            raise ValueError(f"parameter key {k!r} must be 'element.param' or map to a dict")
    out = []
    for name in names:
        cls = lookup(name)
        if cls.kind != "ph":
            raise ValueError(f"{name!r} is a signal-chain stage ({cls.kind}), not a PH model "
                             f"element; PH elements: {sorted(PH_ELEMENTS)}")
        out.append(cls(**nested.get(name, {})))
    stray = set(nested) - set(names)
    if stray:
        raise ValueError(f"parameters given for candidates not named: {sorted(stray)}")
    return out


def build_stages(names, params=None):
    """(input_stages, output_stages) instances of the named signal-chain stages."""
    params = dict(params or {})
    ins, outs = [], []
    for name in names:
        cls = lookup(name)
        if cls.kind == "ph":
            raise ValueError(f"{name!r} is a PH element, not a signal-chain stage")
        st = cls(**params.get(name, {}))
        (ins if cls.kind == "input" else outs).append(st)
    return ins, outs


__all__ = ["CATALOGUE", "PH_ELEMENTS", "SIGNAL_STAGES", "lookup", "build_extensions",
           "build_stages", "ParamSpec", "SignalStage", "ChargeRetention", "Leakage",
           "ViscoelasticCreep", "Friction", "TipLoad", "AmplifierBandwidth", "SlewLimit",
           "SensorLatency", "SensorAveraging", "SensorOffset", "SensorGain"]
