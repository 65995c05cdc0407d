"""Controller gains as plain, validated data (exposable as ROS parameters).

The names follow section 4 of Cisneros et al. (IFAC 2024):

* ``K_b_tilde``  -- K~_b, weight of (theta - theta*) in H_d (also drives x_c);
* ``K_tilde``    -- K~, weight of (l_p - l_p*) in H_d (not used by beta, alpha_2 = 0);
* ``K_phi_tilde``-- K~_phi, weight of (phi - phi*) in H_d (not used by beta, alpha_4 = 0);
* ``K_Q_tilde``  -- K~_Q, weight of (Q - Q*) in H_d;
* ``r55``        -- the damping r_55 injected on the charge row;
* ``K_int``      -- the integral-action gain (1 x n), used when ``integral_action``.

Every matrix gain of the paper is diagonal; here each is a scalar (applied to
every subsystem) or a length-n sequence. The unit of each gain is the one that
makes the paper's Q-row law ``Q_dot = -K~_b (theta - theta*) - M^-1 p
- r55 K~_Q (Q - Q*) - r55 K_int (Q - x_c)`` a charge rate in C/s; see
docs/control.md.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import GainError

#: name -> (what it is, unit, strictly positive?)
GAIN_FIELDS = {
    "K_b_tilde": ("weight of theta - theta* in H_d", "C/(s*rad)", True),
    "K_tilde": ("weight of l_p - l_p* in H_d (unused by beta)", "C/(s*m)", True),
    "K_phi_tilde": ("weight of phi - phi* in H_d (unused by beta)", "C/(s*Wb)", True),
    "K_Q_tilde": ("weight of Q - Q* in H_d", "1/s per unit r55", True),
    "r55": ("damping on the charge row", "1", True),
    "K_int": ("integral-action gain (1 x n)", "1/s per unit r55", False),
}

#: The gains of the paper's section 5 (K~_b is swept in Fig. 6; 10 in Fig. 7).
PAPER_GAINS = {"K_b_tilde": 10.0, "K_tilde": 1.0, "K_phi_tilde": 1.0, "K_Q_tilde": 1000.0,
               "r55": 0.1, "K_int": (0.5, 11.0, 1.2, 0.5)}

#: Gains for the node's rate (500 Hz / 1 kHz) on the default model reading
#: (docs/control.md, "Gains that work at the node's rate"): K~_Q puts the sampled
#: charge pole at 0 for C* = 8.4e-11 F (the 2 cm state, R = 10 ohm); K~_b = 1e4
#: gives a controlled mechanical mode near -56 1/s and K_int = 150 an integral
#: mode near -8.5 1/s, at both rates.
NODE_RATE_GAINS = {"K_b_tilde": 1.0e4, "K_tilde": 1.0, "K_phi_tilde": 1.0,
                   "K_Q_tilde": 1.19e10, "r55": 0.1, "K_int": 150.0}


def _as_gain(name: str, value: Any, positive: bool):
    """A float, or a tuple of floats; finite and (strictly) positive as required."""
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, str):
        raise GainError(f"gain {name!r} must be a number or a list of numbers, got {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GainError(f"gain {name!r} must be a number or a list of numbers, got {value!r}") from exc
    if arr.ndim > 1 or arr.size == 0:
        raise GainError(f"gain {name!r} must be a scalar or a non-empty 1-D list, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GainError(f"gain {name!r} must be finite, got {arr.tolist()}")
    bad = arr <= 0.0 if positive else arr < 0.0
    if np.any(bad):
        op = "> 0" if positive else ">= 0"
        raise GainError(f"gain {name!r} = {arr.tolist()} is out of range: allowed {name} {op}")
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


@dataclasses.dataclass(frozen=True)
class Gains:
    """Validated IDA-PBC + integral-action gains.

    Each gain is a float (broadcast to the n subsystems) or a tuple of n floats;
    lengths are checked against n by :meth:`resolve`.

    Parameters
    ----------
    K_b_tilde, K_tilde, K_phi_tilde, K_Q_tilde, r55 : float or sequence of float
        Strictly positive (H_d must be positive definite, R_d >= 0 with r55 > 0).
    K_int : float or sequence of float
        Non-negative; at least one entry > 0 when ``integral_action`` is true.
    integral_action : bool
        Enable the structure-preserving integral action of section 4.1.

    Raises
    ------
    GainError
        On a non-finite, non-positive (or negative, for K_int) or malformed gain.
    """

    K_b_tilde: Any = PAPER_GAINS["K_b_tilde"]
    K_tilde: Any = PAPER_GAINS["K_tilde"]
    K_phi_tilde: Any = PAPER_GAINS["K_phi_tilde"]
    K_Q_tilde: Any = PAPER_GAINS["K_Q_tilde"]
    r55: Any = PAPER_GAINS["r55"]
    K_int: Any = PAPER_GAINS["K_int"]
    integral_action: bool = True

    def __post_init__(self):
        for name, (_doc, _unit, positive) in GAIN_FIELDS.items():
            object.__setattr__(self, name, _as_gain(name, getattr(self, name), positive))
        if not isinstance(self.integral_action, (bool, np.bool_)):
            raise GainError(f"integral_action must be true or false, got {self.integral_action!r}")
        object.__setattr__(self, "integral_action", bool(self.integral_action))
        if self.integral_action and max(np.atleast_1d(self.K_int)) <= 0.0:
            raise GainError("integral_action is on but every K_int entry is 0; "
                            "give at least one K_int > 0 or set integral_action to false")

    # ------------------------------------------------------------ builders
    @classmethod
    def paper(cls, **overrides) -> Gains:
        """The paper's section-5 gains (K~_b = 10, K~_Q = 1000, r55 = 0.1, K_int = [0.5, 11, 1.2, 0.5])."""
        vals: dict[str, Any] = dict(PAPER_GAINS)
        vals.update(overrides)
        return cls(**vals)

    @classmethod
    def node_rate(cls, **overrides) -> Gains:
        """Gains that work at the node's 500 Hz / 1 kHz rate (see :data:`NODE_RATE_GAINS`)."""
        vals: dict[str, Any] = dict(NODE_RATE_GAINS)
        vals.update(overrides)
        return cls(**vals)

    def replace(self, **changes) -> Gains:
        """A validated copy with some gains changed."""
        unknown = set(changes) - set(self.to_dict())
        if unknown:
            raise GainError(f"unknown gain(s) {sorted(unknown)}; allowed: {sorted(self.to_dict())}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain data: floats, lists of floats and one bool (ROS-parameter friendly)."""
        out = {}
        for name in GAIN_FIELDS:
            v = getattr(self, name)
            out[name] = list(v) if isinstance(v, tuple) else v
        out["integral_action"] = self.integral_action
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Gains:
        """Inverse of :meth:`to_dict`; missing keys take the paper's values."""
        if not isinstance(data, Mapping):
            raise GainError(f"gains must be a mapping of name -> value, got {type(data).__name__}")
        allowed = set(GAIN_FIELDS) | {"integral_action"}
        unknown = set(data) - allowed
        if unknown:
            raise GainError(f"unknown gain(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        return cls(**dict(data))

    # ------------------------------------------------------------- arrays
    def resolve(self, n: int) -> dict:
        """Every gain as a float array of length n (scalars broadcast).

        Raises
        ------
        GainError
            When a list gain does not have length 1 or n.
        """
        out = {}
        for name in GAIN_FIELDS:
            arr = np.atleast_1d(np.array(getattr(self, name), dtype=float))
            if arr.size == 1:
                arr = np.full(n, float(arr[0]))
            elif arr.size != n:
                raise GainError(f"gain {name!r} has {arr.size} entries; the model has n={n} "
                                f"subsystems, so give a scalar or exactly {n} values")
            out[name] = arr
        return out


def physical_charge_gain(r55: float, resistance_ohm: float, capacitance_f: float,
                         pole: float = 1.0) -> float:
    """K~_Q that places the sampled charge pole at ``1 - pole`` (see docs/control.md).

    With a sample period much longer than R*C the charge settles within one
    period, and the Q-row law becomes U_k = (1 - lam) U_(k-1) + ... with
    lam = r55 K~_Q R C. ``pole`` = lam = 1 makes the law a static state feedback
    (rate-independent); 0 < lam < 2 is required for a stable sampled loop.
    """
    for name, v in (("r55", r55), ("resistance_ohm", resistance_ohm),
                    ("capacitance_f", capacitance_f), ("pole", pole)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise GainError(f"{name} must be a positive finite number, got {v!r}")
    return float(pole / (r55 * resistance_ohm * capacitance_f))
