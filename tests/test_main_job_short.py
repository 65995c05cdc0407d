"""A short version of the main job, end to end (graph runs, identification, diagnosis,
report): its exit status agrees with what its figures say, and the report's figures
are those of the bag.

Short means little to identify (a 6 s open-loop record, 20 fit evaluations, two
diagnosis candidates): the test asserts the job's bookkeeping, not the quality of
the findings (the full job's figures are in the closing note of issue 17).
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from hasel_bringup import main_report


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_short_main_job_status_and_report(tmp_path, ros_env):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hasel_bringup.main_job", "--out", str(out), "--duration", "3",
           "--open-loop-s", "6", "--max-nfev", "20", "--candidates", "retention", "creep",
           "--identify-timeout-s", "600"]
    p = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=1150)
    runs = list(out.glob("main_*"))
    assert len(runs) == 1, p.stdout + p.stderr
    run = runs[0]
    assert p.returncode in (0, 1), p.stdout[-3000:] + p.stderr[-3000:]
    fig = json.loads((run / "closed_loop_figures.json").read_text())
    # the figures are the bag's: the last ground-truth sample and the last setpoint
    data = main_report.read_closed_loop(run / "closed_loop")
    assert fig["final_tip_m"] == pytest.approx(float(data["tip"][-1]), abs=1e-12)
    last_h = [h for h in data["setpoint"] if np.isfinite(h)][-1]
    assert fig["segments"][-1]["setpoint_m"] == pytest.approx(last_h)
    in_band = abs(data["tip"][-1] - last_h) <= 0.02 * last_h
    assert fig["final_in_band"] == in_band
    assert np.abs(data["cmd_v"]).max() <= 10e3 + 1e-6
    # three setpoints were applied (the controller's record)
    assert len(main_report.recorded_schedule(data)) == 3
    # the exit status says the same as the figures and the tools' outputs
    ident = json.loads((run / "identification.json").read_text())
    assert (run / "diagnosis.json").exists()
    reasons = []
    if not in_band:
        reasons.append("outside the 2 % band")
    if not ident["success"]:
        reasons.append("did not converge")
    if not json.loads((run / "diagnosis.json").read_text()).get("verdict"):
        reasons.append("the diagnosis did not run through")
    if reasons:
        assert p.returncode == 1
        for r in reasons:
            assert r in p.stderr
    elif p.returncode == 1:
        # the one other reason: a fit that wandered to absurd parameters
        assert "identification wandered" in p.stderr, p.stderr[-2000:]
    else:
        assert p.returncode == 0 and "FAILED" not in p.stderr
    # the report is written, with the plot and the truth beside the findings
    report = (run / "report.md").read_text()
    assert (run / "closed_loop.png").stat().st_size > 10_000
    assert "Truth beside the findings" in report and "retention" in report
    assert f"tip {fig['final_tip_m'] * 100:.3f} cm" in report
