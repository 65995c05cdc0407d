"""Short experiments that separate causes a record cannot tell apart, as playable signals.

Some causes leave similar residuals on a step record (docs/diagnosis.md, "Telling close
causes apart"). When the ranking is ambiguous between two of them, the report names the
experiment below that would separate them and writes it as a voltage signal file.

Signal file format (``*.csv``, written by :func:`write_signal`, read by :func:`load_signal`):

- lines starting with ``#`` are comments (what the experiment is for, its duration and
  its peak voltage);
- a header line ``t_s,voltage_v``;
- rows of time (s, from 0, strictly increasing) and voltage (V); each value is held
  until the next row (zero-order hold), the last one until the end time given in the
  last row (the file ends with a row at the end time holding 0 V).

:func:`load_signal` returns a :class:`hasel_model.inputs.Samples` (``hold="zoh"``):
a ``t -> V`` callable the open-loop player
(``hasel_bringup.open_loop_player.open_loop_player(node, profile)``) plays on the
sim or the driver, and a signal the simulators accept as their voltage input.
Every design stays within +-10 kV and starts and ends at 0 V.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: the catalogue's candidates grouped by the signature they leave on a step record.
SIGNATURE = {
    "leakage": "slow_electrical", "retention": "slow_electrical",
    "creep": "slow_mechanical", "friction": "amplitude_dependent", "tip_load": "static_mechanical",
    "sensor_latency": "delay", "amplifier_bandwidth": "delay", "sensor_averaging": "delay",
    "slew_limit": "amplitude_dependent",
    "sensor_offset": "static_sensor", "sensor_gain": "static_sensor",
}

#: experiment name -> (what it shows, how it separates).
EXPERIMENTS = {
    "long_hold_reversal": (
        "long holds at constant voltage, a rest at 0 V and a direct polarity reversal",
        "a leakage is a static divider: the level settles within the drift time and the "
        "response to +U and -U is the same; retained charge relaxes over R_r C_r (seconds "
        "to minutes), keeps the actuator bent at 0 V after a long hold and adds to the "
        "reversed voltage; creep is mechanical (force ~ U^2) and is polarity-blind"),
    "high_rate_chirp": (
        "a chirp 0.2-20 Hz of +-2 kV around a 6 kV bias",
        "a pure latency delays every frequency by the same time at full amplitude; a "
        "first-order amplifier or sensor low-pass attenuates above its corner; a moving "
        "average has notches at multiples of 1/window"),
    "amplitude_step_train": (
        "steps of 1, 2, 4 and 8 kV from 0 V and back, each held 3 s",
        "a slew limit's rise time grows with the step size while a bandwidth's does not; "
        "friction takes a fixed torque, a large share of small steps and a small share of "
        "large ones, while creep scales with the step"),
}


def experiment_for(a: str, b: str) -> str:
    """The experiment of :data:`EXPERIMENTS` that separates candidates ``a`` and ``b``."""
    sa, sb = SIGNATURE.get(a, a), SIGNATURE.get(b, b)
    kinds = {sa, sb}
    if kinds <= {"slow_electrical", "slow_mechanical"}:
        return "long_hold_reversal"
    if "delay" in kinds and kinds <= {"delay", "amplitude_dependent"} and sa != sb:
        return "amplitude_step_train"
    if kinds == {"delay"}:
        return "high_rate_chirp"
    if "slow_electrical" in kinds:
        return "long_hold_reversal"
    return "amplitude_step_train"


def design(name: str, v_max: float = 8000.0) -> tuple:
    """(t_s, voltage_v) rows of the experiment ``name`` (zero-order hold, see module)."""
    if not 0 < v_max <= 10e3:
        raise ValueError(f"v_max must be in (0, 10000] V, got {v_max}")
    if name == "long_hold_reversal":
        seg = [(2.0, 0.0), (30.0, v_max), (20.0, 0.0), (30.0, -v_max), (15.0, v_max),
               (20.0, 0.0)]
    elif name == "amplitude_step_train":
        seg = [(2.0, 0.0)]
        for frac in (0.125, 0.25, 0.5, 1.0):
            seg += [(3.0, frac * v_max), (3.0, 0.0)]
        for frac in (0.125, 0.25, 0.5, 1.0):
            seg += [(3.0, -frac * v_max), (3.0, 0.0)]
    elif name == "high_rate_chirp":
        bias, amp, f0, f1, dur, dt = 0.75 * v_max, 0.25 * v_max, 0.2, 20.0, 30.0, 1e-3
        t = np.arange(0.0, dur, dt)
        k = np.log(f1 / f0) / dur
        ph = 2 * np.pi * f0 * (np.exp(k * t) - 1.0) / k
        ramp = np.minimum(1.0, t / 2.0)   # 2 s ramp to the bias
        v = ramp * bias + np.minimum(1.0, np.maximum(t - 2.0, 0.0) / 1.0) * amp * np.sin(ph)
        t = np.concatenate([[0.0], 2.0 + t, [2.0 + dur, 4.0 + dur]])
        v = np.concatenate([[0.0], v, [0.0, 0.0]])
        return t, np.clip(v, -10e3, 10e3)
    else:
        raise KeyError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    t = np.concatenate([[0.0], np.cumsum([d for d, _ in seg])])
    v = np.array([lvl for _, lvl in seg] + [0.0])
    return t, v


def write_signal(path, name: str, v_max: float = 8000.0, why: str = "") -> Path:
    """Write the experiment ``name`` as a signal file (format: module docstring)."""
    t, v = design(name, v_max)
    what, how = EXPERIMENTS[name]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    head = [f"# hasel experiment {name}: {what}", f"# separates: {how}",
            f"# duration {t[-1]:.1f} s, peak |U| {np.max(np.abs(v)):.0f} V, zero-order hold"]
    if why:
        head.append(f"# why: {why}")
    with open(p, "w") as fh:
        fh.write("\n".join(head) + "\nt_s,voltage_v\n")
        np.savetxt(fh, np.column_stack([t, v]), delimiter=",", fmt="%.6g")
    return p


def load_signal(path):
    """A signal file as a :class:`hasel_model.inputs.Samples` (zero-order hold), checked:
    header ``t_s,voltage_v``, increasing times from 0, |U| <= 10 kV."""
    from hasel_model.inputs import Samples

    p = Path(path)
    lines = [ln for ln in p.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    if not lines or [c.strip() for c in lines[0].split(",")] != ["t_s", "voltage_v"]:
        raise ValueError(f"{p}: a signal file starts with the header 't_s,voltage_v' "
                         "(after '#' comments)")
    arr = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]], float).reshape(-1, 2)
    if arr.shape[0] < 2 or arr[0, 0] != 0.0 or np.any(np.diff(arr[:, 0]) <= 0):
        raise ValueError(f"{p}: times must start at 0 and increase strictly")
    if np.max(np.abs(arr[:, 1])) > 10e3:
        raise ValueError(f"{p}: |U| {np.max(np.abs(arr[:, 1])):.0f} V exceeds 10 kV")
    return Samples(arr[:, 0], arr[:, 1], hold="zoh")
