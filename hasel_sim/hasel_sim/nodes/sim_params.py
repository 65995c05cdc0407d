"""The sim node's parameter table (hasel_ros's table format), the ``sensor.*`` table
built from :class:`~hasel_sim.sensor_model.SensorConfig`, and the rig built from the
values (:func:`build_rig`). Imports no rclpy.

A table maps ``name -> (default, description, (min, max) or None, read_only)``;
``hasel_sim/config/sim.yaml`` lists the same defaults (a test checks that).
"""
from __future__ import annotations

from hasel_driver.nodes.output_params import GUARD_PARAMETERS, guard_config_from

from ..plant_factory import build_model, build_parameters
from ..sensor_model import SensorConfig
from ..sim_core import SimRig

__all__ = ["PARAMETERS", "build_rig", "sensor_parameters"]

PARAMETERS = {
    # --- time
    "sensor_rate_hz": (1000.0, "sensor (DAQ) rate: one plant advance + one measurement per "
                       "period, Hz", (1.0, 10000.0), True),
    "integration_step_s": (0.0, "largest internal integrator step, s; 0 = one step per sensor "
                           "period", (0.0, 0.1), True),
    "real_time_factor": (1.0, "sim time per wall time; 0 = lock-step, as fast as possible",
                         (0.0, 100.0), True),
    "publish_clock": (False, "publish /clock (sim time) and stamp with sim time; forced on "
                      "when real_time_factor != 1 or use_sim_time is true (the sim owns /clock); "
                      "reads back the value in effect; fixed at start", None, False),
    "lockstep_period_s": (0.002, "lock-step mode: sim time advanced between waits for the "
                          "controller (= its period), s", (1e-4, 1.0), True),
    "lockstep_timeout_s": (0.2, "lock-step mode: longest wall-time wait for a command, s",
                           (0.0, 60.0), True),
    "lockstep_resend_s": (0.05, "lock-step mode: re-send the first sample (t = 0) every this "
                          "long (wall) until a command answers it (a sample lost in "
                          "discovery), s; 0 = never", (0.0, 60.0), True),
    "startup_wait_s": (10.0, "lock-step mode: wait at most this long (wall) for the startup "
                       "conditions (a matched publisher on hasel/voltage_command, "
                       "startup_subscribers, startup_ready_topics) before sim time starts, "
                       "then start anyway and log what is missing, s", (0.0, 600.0), True),
    "startup_subscribers": (list, "lock-step mode: also wait (within startup_wait_s) until "
                            "these of the sim's topics have that many subscribers, "
                            "'topic=count' (e.g. 'hasel/sim/ground_truth=2', '/clock=3')",
                            None, True),
    "startup_ready_topics": (list, "lock-step mode: also wait (within startup_wait_s) until "
                             "the latest std_msgs/Bool on each of these transient-local topics "
                             "is true (e.g. the recorder's 'hasel/recorder/ready': every "
                             "recorded publisher matched)", None, True),
    "startup_settle_s": (1.0, "lock-step mode: wait this long (wall) after the startup "
                         "conditions hold, for discovery to settle, s", (0.0, 60.0), True),
    "duration_s": (0.0, "stop and exit after this much sim time, s; 0 = run until stopped",
                   (0.0, 1e6), True),
    "max_catchup_ticks": (20, "paced modes: a late timer callback runs at most this many "
                          "due ticks at once; more are skipped (counted as overruns, logged)",
                          (1, 100000), True),
    "status_rate_hz": (20.0, "OutputStatus rate (sim time), Hz; also on every change",
                       (0.1, 1000.0), True),
    # --- plant
    "integrator": ("fast", "plant integrator: 'fast' (hasel_model.fast, compiled, adaptive; "
                   "base model only) or 'dg' (structure-preserving discrete gradient, "
                   "~100x slower); a model with extensions always runs on 'dg'", None, True),
    "refit_rtol": (1e-6, "integrator ('dg' plants): relative mismatch of the fitted d, C that "
                   "triggers a refit (hasel_model.FittedDiscreteGradient fit_rtol; 1e-6 is its "
                   "default and what the sim always ran with, docs/model.md)",
                   (1e-9, 1.0), True),
    "n_subsystems": (4, "number of subsystems n of the model", (1, 64), True),
    "parameters_file": ("", "model parameters YAML (HaselParameters.save_yaml); empty = "
                        "HaselParameters.default(n)", None, True),
    "reading": ("", "table reading for HaselParameters.from_table (e.g. gamma1_percent, "
                "table_literal); empty = default; ignored with parameters_file", None, True),
    "extensions": (list, "model extensions to switch on: registered names or "
                   "'module:Class' (see hasel_sim.plant_factory)", None, True),
    "extension_params": ("", "YAML mapping {extension: {param: value}}", None, True),
    "seed": (0, "seed of the sensor noise", (0, 2**31 - 1), True),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
    # --- output guard: the driver's own parameter table (hasel_driver.nodes.output_params)
    "start_armed": (True, "start with the output armed (the real driver never does)",
                    None, True),
    **GUARD_PARAMETERS,
}

_SENSOR_DESCRIPTIONS = {
    "scale_si_per_v": "SI units per DAQ volt",
    "offset_si": "SI value that reads 0 V at the DAQ",
    "noise_v_rms": "white noise at the DAQ input, V RMS",
    "sensor_noise_si_rms": "sensor noise before the analog chain, SI RMS",
    "adc_bits": "ADC bits over the input range (0 = no quantisation)",
    "input_range_v": "DAQ input range, +-V",
    "valid_range_v": "beyond +-this the reading is flagged invalid, V",
    "latency_s": "delay from the physical quantity to the DAQ sample, s",
}


def sensor_parameters() -> dict:
    """The ``sensor.*`` parameter table, defaults from :class:`SensorConfig`."""
    table = {}
    for key, value in SensorConfig().to_flat().items():
        chan, _, field = key.partition("_")
        desc = ("simulate the current monitor channel (false: current_valid is false)"
                if key == "current_wired" else f"{chan}: {_SENSOR_DESCRIPTIONS[field]}")
        if isinstance(value, bool):
            table["sensor." + key] = (value, desc, None, True)
        elif isinstance(value, int):
            table["sensor." + key] = (value, desc, (0, 32), True)
        else:
            table["sensor." + key] = (float(value), desc, None, True)
    return table


def build_rig(p: dict) -> SimRig:
    """The :class:`SimRig` (model, guard, sensors) of the parameter values ``p``
    (both tables); raises on a bad model, guard or sensor configuration."""
    period_s = 1.0 / p["sensor_rate_hz"]
    model = build_model(build_parameters(p["n_subsystems"], p["parameters_file"], p["reading"]),
                        p["extensions"], p["extension_params"])
    sensors = SensorConfig.from_flat({k[len("sensor."):]: v for k, v in p.items()
                                      if k.startswith("sensor.")})
    return SimRig(model, period_s, guard_config=guard_config_from(p), sensor_config=sensors,
                  integration_step_s=p["integration_step_s"] or period_s,
                  start_armed=p["start_armed"], seed=p["seed"], refit_rtol=p["refit_rtol"],
                  integrator=p["integrator"])
