"""System test: every node of the sim graph publishes its status on /diagnostics
(issue 26, item 4), and the recorder's bag holds them.

The fast lock-step graph of the graph tests (200 Hz sensor, 100 Hz controller) with the
real estimator (hasel_estimator, its model monitor) in the loop, the truth stand-in beside
it (its estimate remapped away from the controller), the recorder and the controller.
Each node's DiagnosticArray must be in the bag, named ``<node>: <task>``, with its
key-values; the estimator's model monitor must have tested windows of innovations.
"""
from __future__ import annotations

import copy

import pytest
from graph_helpers import FAST_GRAPH, TEST_OVERRIDES, call_service, dump_logs, read_bag, sim_time_node
from ros_helpers import ros_context

from hasel_bringup.runner import GraphDescription, GraphRunner

pytestmark = pytest.mark.graph

#: status name -> key-values it must carry
EXPECTED = {
    "hasel_recorder: bag": {"written", "dropped", "lost"},
    "hasel_sim: output": {"armed", "estop_latched", "fault", "voltage_limit_v"},
    "hasel_estimator: model monitor": {"window_samples", "rejected_total"},
    "hasel_estimator: filter": {"estimates_per_s", "rejected_measurements"},
    "hasel_controller: control": {"mode", "saturated", "integral_state_c", "stale_episodes"},
    "truth_estimator: truth stand-in": {"relayed"},
}


def test_every_node_reports_on_diagnostics(tmp_path, ros_env, ros_domain):
    from hasel_interfaces.srv import SetTipPosition

    ov = list(TEST_OVERRIDES) + [f"recorder.output_dir={tmp_path / 'bags'}",
                                 "recorder.bag_name=diag", "sim.duration_s=3.0",
                                 "sim.lockstep_timeout_s=10.0"]
    graph = GraphDescription.load(FAST_GRAPH, ov)
    relay = None
    for node in graph.nodes:
        if node.name == "estimator":
            relay = copy.deepcopy(node)
            node.exe, node.ready, node.ready_timeout_s = "hasel_estimator", "READY", 60.0
            node.params = {"dt_s": 0.005, "monitor_window": 200}
    assert relay is not None
    relay.name = "truth_relay"      # the stand-in, its estimate away from the controller
    relay.args = list(relay.args) + ["-r", "hasel/state_estimate:=hasel/sim/truth_relay"]
    graph.nodes.append(relay)
    runner = GraphRunner(graph, log_dir=tmp_path / "logs", echo=None, env=ros_env)
    try:
        runner.start(only=["recorder", "estimator", "controller", "truth_relay"])
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "scenario") as (node, ex):
            req = SetTipPosition.Request()
            req.tip_m = 0.02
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
    arrays = [m for _, m in bag.get("/diagnostics", [])]
    seen: dict = {}
    for arr in arrays:
        for st in arr.status:
            seen.setdefault(st.name, []).append(st)
    missing = sorted(set(EXPECTED) - set(seen))
    assert not missing, f"no status from {missing}; got {sorted(seen)}\n{dump_logs(runner)}"
    for name, keys in EXPECTED.items():
        got = {kv.key for kv in seen[name][-1].values}
        assert keys <= got, (name, keys - got)
        assert all(st.level in (0, 1, 2) for st in seen[name]), name
    tested = [st for st in seen["hasel_estimator: model monitor"]
              if any(kv.key == "nis_mean" for kv in st.values)]
    assert tested, [st.message for st in seen["hasel_estimator: model monitor"]]
    levels = [(st.level, st.message) for st in tested]
    print(f"model monitor in the graph: {len(tested)} windows tested; levels and messages: "
          f"{levels}")
    # the statuses are stamped on the graph's clock (sim time) and keep coming
    assert len(seen["hasel_controller: control"]) >= 2
