"""System test: sim -> hasel_estimator -> controller (real processes, sim time).

The fast lock-step graph of the graph tests (200 Hz sensor, 100 Hz controller)
with the real estimator in place of the truth stand-in. Set 2 cm; the plant's
ground truth must enter the 2 % band around 2 cm within 2 s of sim time, the
trajectory must stay within 0.3 mm of the same controller on the true state,
and the estimator's tip must follow the ground truth.
"""
from __future__ import annotations

from collections import Counter

from graph_helpers import FAST_GRAPH, TEST_OVERRIDES, call_service, dump_logs, read_bag, sim_time_node
from ros_helpers import ros_context

from hasel_bringup.runner import GraphDescription, GraphRunner

SETPOINT_M = 0.02
TOL_M = 0.02 * SETPOINT_M
DURATION_S = 2.0


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_graph_with_estimator_reaches_2cm(tmp_path, ros_env, ros_domain):
    from hasel_interfaces.srv import SetTipPosition

    # The lock-step sim runs on without waiting once a command is later than
    # lockstep_timeout_s of wall time (schedule.LockstepScheduler); with the EKF in the
    # loop one stall of a loaded CI machine then let the 2 s run past the controller
    # (CI, 2026-12-16: the tip never left 0). A 10 s budget keeps the run lock-step.
    ov = list(TEST_OVERRIDES) + [f"recorder.output_dir={tmp_path / 'bags'}",
                                 "recorder.bag_name=est", f"sim.duration_s={DURATION_S}",
                                 "sim.lockstep_timeout_s=10.0"]
    graph = GraphDescription.load(FAST_GRAPH, ov)
    for node in graph.nodes:
        if node.name == "estimator":
            node.exe = "hasel_estimator"
            node.ready = "READY"
            node.ready_timeout_s = 60.0
            node.params = {"dt_s": 0.005, "prediction": "fast"}
        if node.name == "sim":
            # the real estimator does not subscribe to the ground truth (only the recorder)
            node.params["startup_subscribers"] = [
                s.replace("/hasel/sim/ground_truth=2", "/hasel/sim/ground_truth=1")
                for s in node.params["startup_subscribers"]]
    runner = GraphRunner(graph, log_dir=tmp_path / "logs", echo=None, env=ros_env)
    try:
        runner.start(only=["recorder", "estimator", "controller"])
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "scenario") as (node, ex):
            req = SetTipPosition.Request()
            req.tip_m = SETPOINT_M
            resp = call_service(node, ex, SetTipPosition, "/hasel/controller/set_tip_position",
                                req)
            assert resp.success, resp.message
            runner.start()
            why = runner.wait(timeout_s=400)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        codes = runner.stop()
    assert all(rc == 0 for rc in codes.values()), f"{codes}\n{dump_logs(runner)}"
    bag = read_bag(runner.bag_path())
    truth = [m for _, m in bag["/hasel/sim/ground_truth"]]
    est = [m for _, m in bag["/hasel/state_estimate"]]
    assert len(est) >= 0.9 * len(bag["/hasel/measurement"])
    in_band = [_stamp_s(m.header.stamp) for m in truth if abs(m.tip_m - SETPOINT_M) < TOL_M]
    modes = Counter((m.mode, m.reason) for _, m in bag["/hasel/controller/status"])
    assert in_band, (f"tip never within {TOL_M * 1e3:g} mm of 2 cm; last {truth[-1].tip_m}; "
                     f"controller modes {dict(modes)}\n{dump_logs(runner)}")
    # and the loop behaves as the same controller on the true state (pure closed loop,
    # same gains, periods and plant steps; with these test gains it overshoots 2 cm at 2 s)
    from hasel_control import Gains, IdaPbcController
    from hasel_control.closed_loop import run_closed_loop
    from hasel_model import HaselModel, HaselParameters
    model = HaselModel(HaselParameters.default(4))
    ref = run_closed_loop(model, IdaPbcController(model, Gains.paper(K_b_tilde=100.0)),
                          DURATION_S, 0.01, plant_step_s=0.005)
    graph_tip = {round(_stamp_s(m.header.stamp), 6): m.tip_m for m in truth}
    dev = [abs(graph_tip[round(float(t), 6)] - tip)
           for t, tip in zip(ref.t_s[25::25], ref.tip_m[25::25], strict=True)
           if round(float(t), 6) in graph_tip]
    assert dev and max(dev) < 3e-4, f"estimator loop deviates from the true-state loop by {max(dev)}"
    by_t = {round(_stamp_s(m.header.stamp), 6): m.tip_m for m in truth}
    late = [m for m in est if _stamp_s(m.header.stamp) > 1.0]
    errs = [abs(m.tip_m - by_t[round(_stamp_s(m.header.stamp), 6)]) for m in late
            if round(_stamp_s(m.header.stamp), 6) in by_t]
    assert errs and max(errs) < 2e-4, f"estimated tip off by up to {max(errs) * 1e3:.3f} mm"
    assert not any(m.diverged for m in late)
