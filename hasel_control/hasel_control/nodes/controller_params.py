"""The controller node's parameter table (hasel_ros.params format) and the cores it builds.

``hasel_control/config/controller.yaml`` holds the same defaults (a test checks
that the two agree).
"""
from __future__ import annotations

import numpy as np

from hasel_ros.model_params import MODEL_PARAMETERS

from ..gains import NODE_RATE_GAINS, Gains
from ..supervisor import SupervisorConfig

GAIN_PARAMS = ("K_b_tilde", "K_tilde", "K_phi_tilde", "K_Q_tilde", "r55", "K_int",
               "integral_action")
#: changeable at run time: the supervisor is rebuilt with them
SUPERVISOR_PARAMS = ("stale_timeout_s", "stale_periods", "status_decimation", "stale_hold_s",
                     "stale_ramp_v_per_s")

# name -> (default, description, (min, max) or None, read_only)
PARAMETERS = {
    "rate_hz": (500.0, "command rate, Hz", (1.0, 5000.0), True),
    "trigger": ("estimate", "'estimate': run on each estimate (decimated to rate_hz); "
                "'timer': run on a timer at rate_hz", None, True),
    "stale_timeout_s": (0.05, "no state estimate for longer than this (or stale_periods "
                        "measured input periods, if longer): the law stops, hold, then "
                        "ramp_down, then stale (0 V), s",
                        (0.001, 10.0), False),
    "stale_periods": (5.0, "the stale timeout is at least this many measured intervals "
                      "between estimates (a slower estimate stream does not flap)",
                      (1.0, 1000.0), False),
    "stale_hold_s": (0.5, "a stale estimate holds the law's last voltage (integral frozen) "
                     "this long after the estimate it came from, then ramps (mode 'hold'); "
                     "keep <= the output's watchdog_timeout_s, s", (0.0, 10.0), False),
    "stale_ramp_v_per_s": (2000.0, "after the hold the command ramps to 0 V at this rate "
                           "(mode 'ramp_down'), then 0 V (mode 'stale'), V/s",
                           (1.0, 1e6), False),
    "voltage_limit_v": (10_000.0, "upper command limit; setpoints needing more are refused, V",
                        (1.0, 100_000.0), True),
    "min_voltage_v": (-10_000.0, "lower command limit, V", (-100_000.0, 0.0), True),
    **MODEL_PARAMETERS,
    "reading": ("", "table reading for HaselParameters.from_table; empty = default", None,
                True),
    "status_decimation": (10, "publish the status every k-th command (and on every mode "
                          "change)", (1, 10000), False),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
    # gains: Gains.node_rate() (docs/control.md: the paper's sec. 5 gains do not converge
    # at the node's rate; they are K_b_tilde 10, K_Q_tilde 1000, K_int [0.5, 11, 1.2, 0.5])
    "K_b_tilde": (NODE_RATE_GAINS["K_b_tilde"], "IDA-PBC weight of theta - theta*, C/(s*rad)",
                  (1e-12, 1e12), False),
    "K_tilde": (NODE_RATE_GAINS["K_tilde"], "weight of l_p - l_p* (unused by beta), C/(s*m)",
                (1e-12, 1e12), False),
    "K_phi_tilde": (NODE_RATE_GAINS["K_phi_tilde"], "weight of phi - phi* (unused by beta), "
                    "C/(s*Wb)", (1e-12, 1e12), False),
    "K_Q_tilde": (NODE_RATE_GAINS["K_Q_tilde"], "weight of Q - Q*, 1/s per unit r55",
                  (1e-12, 1e15), False),
    "r55": (NODE_RATE_GAINS["r55"], "damping on the charge row", (1e-12, 1e12), False),
    "K_int": ([float(v) for v in np.atleast_1d(NODE_RATE_GAINS["K_int"])],
              "integral-action gains (1 or n values), 1/s per unit r55", None, False),
    "integral_action": (True, "enable the integral action (paper sec. 4.1)", None, False),
}


def gains_from(values: dict) -> Gains:
    """Gains from parameter values (raises hasel_control.GainError when invalid)."""
    kw = {k: values[k] for k in GAIN_PARAMS}
    kw["K_int"] = tuple(float(v) for v in kw["K_int"])
    if len(kw["K_int"]) == 1:
        kw["K_int"] = kw["K_int"][0]
    return Gains(**kw)


def supervisor_config_from(values: dict) -> SupervisorConfig:
    """SupervisorConfig from parameter values (raises SupervisorConfigError)."""
    return SupervisorConfig(rate_hz=float(values["rate_hz"]),
                            stale_timeout_s=float(values["stale_timeout_s"]),
                            stale_periods=float(values["stale_periods"]),
                            status_decimation=int(values["status_decimation"]),
                            trigger=str(values["trigger"]),
                            stale_hold_s=float(values["stale_hold_s"]),
                            stale_ramp_v_per_s=float(values["stale_ramp_v_per_s"]))


def validate_changes(current: dict, changes: dict, n: int):
    """``(gains, supervisor_config)`` for a parameter change (each None if untouched).

    Raises
    ------
    ControlError, ValueError, TypeError
        When the merged values are not valid gains or supervisor settings.
    """
    merged = {**current, **changes}
    gains = cfg = None
    if set(changes) & set(GAIN_PARAMS):
        gains = gains_from(merged)
        gains.resolve(n)
    if set(changes) & set(SUPERVISOR_PARAMS):
        cfg = supervisor_config_from(merged)
    return gains, cfg
