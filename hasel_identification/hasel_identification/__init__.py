"""Identification of the curling HASEL model from recorded data (pure Python, no rclpy).

>>> from hasel_identification import io, Dataset, FitSpec, identify, replay
>>> est = io.load("bags/run1").resample()
>>> result = identify([est], FitSpec(free=["K_b", "b", "L", "gamma1", "gamma2"]), dt_s=0.01)
>>> result.params.save_yaml("identified.yaml")

See docs/identification.md.
"""
from . import io
from .dataset import Dataset
from .errors import (
                     CorruptDataError,
                     DataError,
                     EmptyDataError,
                     FitError,
                     FitSpecError,
                     IdentificationError,
                     MissingChannelError,
                     ModelMismatchError,
                     NaNSampleError,
                     NonMonotonicTimeError,
                     PlausibilityError,
                     UnitError,
)
from .fit import FitResult, identify, uncertainty
from .metrics import nrmse_fit_pct, rmse
from .replay import ReplayResult, replay
from .simulation import DEFAULT_DT_S, simulate_tip
from .spec import DEFAULT_FREE, DefaultBuilder, ExtensionSpec, FitSpec

__all__ = ["io", "Dataset", "FitSpec", "ExtensionSpec", "DefaultBuilder", "DEFAULT_FREE", "identify",
           "FitResult", "uncertainty", "replay", "ReplayResult", "simulate_tip", "DEFAULT_DT_S",
           "nrmse_fit_pct", "rmse", "IdentificationError", "DataError", "EmptyDataError",
           "CorruptDataError", "MissingChannelError", "NaNSampleError", "NonMonotonicTimeError",
           "UnitError", "FitSpecError", "FitError", "PlausibilityError", "ModelMismatchError"]
