"""The main job's closed-loop figures (hasel_bringup.main_report) on synthetic traces:
each figure says what it measures, so the summary lines of issue 17 cannot mislead
again ("enters the 2 % band" hiding an overshoot, a d_a line left over from d_u,
"max |U| 10000 V" read as a pass while pinned at the limit)."""
import math

import numpy as np
import pytest

from hasel_bringup import main_report

T = np.arange(0, 10.0, 0.005)


def _data(tip, cmd, unsat=None, schedule=((0.0, 0.02),)):
    st_t = T[::2]
    sp = np.full(st_t.size, np.nan)
    for t0, h in schedule:
        sp[st_t >= t0] = h
    c = np.interp(st_t, T, cmd)
    u = c if unsat is None else np.interp(st_t, T, unsat)
    return {"t": T, "tip": tip, "applied_v": cmd, "st_t": st_t,
            "setpoint": sp, "cmd_v": c, "cmd_unsat_v": u,
            "saturated": np.abs(u) > 10e3 - 1e-6, "est_t": T, "est_tip": tip + 1e-5,
            "est_status": ["ok"] * T.size}


def test_overshoot_is_reported_beside_the_band_entry():
    # a 2 cm step that overshoots by 16 % and rings down (the case "0.18 s" hid)
    tip = 0.02 * (1 - np.exp(-T / 0.08) * np.cos(T / 0.08 * 1.5))
    tip = np.where(T < 1.0, tip, 0.02)
    f = main_report.closed_loop_figures(_data(tip, np.full(T.size, 9e3)), [(0.0, 0.02)], [], 10e3)
    seg = f["segments"][0]
    peak = (tip.max() - 0.02) / 0.02 * 100
    assert math.isclose(seg["overshoot_pct"], peak)
    assert seg["overshoot_pct"] > 10
    assert seg["settled_s"] > seg["enter_band_s"]          # first entry is not settling
    line = main_report.summary_lines(f)[0]
    assert f"overshoot {peak:.1f} %" in line and "in the band from then" in line


def test_lost_actuator_fails_the_end_and_pins_the_limit():
    # d_u on [3, 5) pushes it to 0 and it never comes back: the command pinned at 10 kV
    tip = np.where(T < 3.0, 0.02, np.maximum(0.0, 0.02 - (T - 3.0) * 0.05))
    cmd = np.where(T < 3.0, 8.8e3, 10e3)
    unsat = np.where(T < 3.0, 8.8e3, 20e3)
    wins = [(3.0, 5.0, -0.04, 0.0), (7.0, 9.0, 0.0, -30.0)]
    f = main_report.closed_loop_figures(_data(tip, cmd, unsat), [(0.0, 0.02)], wins, 10e3)
    assert not f["final_in_band"]
    assert f["at_limit_fraction"] > 0.6 and f["max_unsat_v"] == 20e3
    lines = main_report.summary_lines(f)
    da = next(s for s in lines if s.startswith("d_a"))
    # the d_a line shows the error that was there before d_a began
    assert "before it: 20.000 mm" in da and "NOT back in the band" in da
    cmd_line = next(s for s in lines if s.startswith("command"))
    assert "at the limit" in cmd_line and "the law asked up to 20000 V" in cmd_line
    assert "OUTSIDE" in lines[-1]


def test_held_loop_passes_the_end():
    tip = np.full(T.size, 0.02) + 1e-5 * np.sin(T)
    sched = [(0.0, 0.02), (4.0, 0.015), (7.0, 0.02)]
    # the controller's record says the second setpoint took effect 30 ms late
    rec = [(0.0, 0.02), (4.03, 0.015), (7.0, 0.02)]
    f = main_report.closed_loop_figures(_data(tip, np.full(T.size, 8.9e3), schedule=rec),
                                        sched, [], 10e3)
    assert f["final_in_band"]                        # last setpoint 2 cm, tip at 2 cm
    assert len(f["segments"]) == 3
    assert f["segments"][1]["t0"] == pytest.approx(4.03)     # the record wins
    assert f["at_limit_fraction"] == 0.0
