"""System test: sim + truth stand-in + controller + recorder as real processes.

Set 2 cm through the service, let the lock-step graph run 2 s of sim time,
then check the tip (ground truth and laser) and the recorded bag: every topic,
monotonic stamps, counts equal to what each process says it published, the
same bag through rosbags and the mcap library, and type hashes equal to ROS's.

The tip must enter the 2 % band around 2 cm, and the graph's trajectory must
equal the pure closed loop (``hasel_control.closed_loop.run_closed_loop``,
same gains, periods and plant steps): the graph adds no delay and no error.
"""
from __future__ import annotations

import math

import pytest
import yaml
from graph_helpers import call_service, count_from_output, dump_logs, make_runner, read_bag, sim_time_node
from ros_helpers import ros_context

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

SETPOINT_M = 0.02
#: The paper gives no numeric tolerance; we use the 2 % settling band (0.4 mm).
TOL_M = 0.02 * SETPOINT_M
DURATION_S = 2.0


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_graph_reaches_2cm_and_records_everything(tmp_path, ros_env, ros_domain):
    from hasel_interfaces.msg import Disturbance
    from hasel_interfaces.srv import SetTipPosition
    from hasel_model import EquilibriumSolver, HaselModel, HaselParameters

    runner = make_runner(tmp_path, ros_env, overrides=[f"sim.duration_s={DURATION_S}"])
    try:
        runner.start(only=["recorder", "estimator", "controller"])
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "scenario") as (node, ex):
            req = SetTipPosition.Request()
            req.tip_m = SETPOINT_M
            resp = call_service(node, ex, SetTipPosition, "/hasel/controller/set_tip_position",
                                req)
            assert resp.success, resp.message
            u_star = EquilibriumSolver(HaselModel(HaselParameters.default(4))).for_tip(
                SETPOINT_M).voltage_v
            assert abs(resp.equilibrium_voltage_v - u_star) < 1.0
            runner.start()   # the sim: sim time starts now
            pub = node.create_publisher(Disturbance, "/hasel/sim/disturbance", 10)
            dist = Disturbance()          # zero disturbance: the topic must be recorded too
            for _ in range(200):          # until the recorder has matched us (<= 10 s)
                if pub.get_subscription_count() >= 2:
                    break
                ex.spin_once(timeout_sec=0.05)
            pub.publish(dist)
            why = runner.wait(timeout_s=240)
            ex.spin_once(timeout_sec=0.1)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        codes = runner.stop()
    assert all(rc == 0 for rc in codes.values()), f"{codes}\n{dump_logs(runner)}"

    bag_path = runner.bag_path()
    bag = read_bag(bag_path)
    expected_topics = {"/hasel/measurement", "/hasel/voltage_command", "/hasel/state_estimate",
                       "/hasel/sim/ground_truth", "/hasel/controller/status",
                       "/hasel/output/status", "/hasel/sim/disturbance"}
    empty = [t for t in expected_topics if not bag.get(t)]
    assert not empty, f"topics without messages: {empty}"

    # --- counts equal what each process published
    sim_out, ctl_out = runner.output("sim"), runner.output("controller")
    n_meas = count_from_output(sim_out, r"after (\d+) measurements")
    n_stat = count_from_output(sim_out, r"and (\d+) output status")
    n_cmd = count_from_output(ctl_out, r"published (\d+) commands")
    n_est = count_from_output(runner.output("estimator"), r"republished (\d+) estimates")
    assert n_meas == round(DURATION_S * 200) + 1      # + the sample at t = 0
    assert len(bag["/hasel/measurement"]) == n_meas
    assert len(bag["/hasel/sim/ground_truth"]) == n_meas
    assert len(bag["/hasel/output/status"]) == n_stat
    assert len(bag["/hasel/state_estimate"]) == n_est
    assert len(bag["/hasel/voltage_command"]) == n_cmd
    assert len(bag["/hasel/controller/status"]) == n_cmd
    assert len(bag["/hasel/sim/disturbance"]) == 1
    assert count_from_output(runner.output("recorder"), r"DROPPED (\d+)") == 0

    # --- stamps: header stamps and bag times monotonic on every topic
    for topic, items in bag.items():
        times = [ts for ts, _ in items]
        assert times == sorted(times), f"{topic}: bag times not monotonic"
        if topic == "/hasel/sim/disturbance":
            continue
        if topic == "/diagnostics":     # every node publishes there, each on its own clock
            by_node: dict = {}
            for _, m in items:
                by_node.setdefault(m.status[0].name.split(":")[0], []).append(m)
            for node, msgs in by_node.items():
                stamps = [_stamp_s(m.header.stamp) for m in msgs]
                assert stamps == sorted(stamps), f"{topic}: {node}'s stamps go back"
            assert len(by_node) >= 4, sorted(by_node)   # recorder, sim, estimator, controller
            continue
        stamps = [_stamp_s(m.header.stamp) for _, m in items]
        assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)), f"{topic}: stamps go back"
    meas_t = [_stamp_s(m.header.stamp) for _, m in bag["/hasel/measurement"]]
    assert all(b > a for a, b in zip(meas_t, meas_t[1:], strict=False))
    assert abs(meas_t[-1] - DURATION_S) < 1e-6          # sim time, not wall time

    # --- the tip got to 2 cm within the tolerance, in sim time
    truth = [m for _, m in bag["/hasel/sim/ground_truth"]]
    in_band = [_stamp_s(m.header.stamp) for m in truth if abs(m.tip_m - SETPOINT_M) < TOL_M]
    assert in_band, f"tip never within {TOL_M * 1e3:g} mm of 2 cm; last {truth[-1].tip_m}"
    laser = [(_stamp_s(m.header.stamp), m.tip_m) for _, m in bag["/hasel/measurement"]]
    by_t = {round(t, 6): tip for t, tip in laser}
    # the laser (1 ms latency rounded up to the 5 ms sensor period) reads the truth
    # of one sample earlier, within its noise (2.5 um RMS) and quantisation
    for m in truth[2::20]:
        t = _stamp_s(m.header.stamp)
        prev = [x for x in truth if abs(_stamp_s(x.header.stamp) - (t - 0.005)) < 1e-6]
        assert abs(by_t[round(t, 6)] - prev[0].tip_m) < 2e-5

    from hasel_control import Gains, IdaPbcController
    from hasel_control.closed_loop import run_closed_loop
    model = HaselModel(HaselParameters.default(4))
    ref = run_closed_loop(model, IdaPbcController(model, Gains.paper(K_b_tilde=100.0)),
                          DURATION_S, 0.01, plant_step_s=0.005)
    graph_tip = {round(_stamp_s(m.header.stamp), 6): m.tip_m for m in truth}
    for t, tip in zip(ref.t_s[25::25], ref.tip_m[25::25], strict=False):
        assert abs(graph_tip[round(float(t), 6)] - tip) < 1e-4, (t, graph_tip[round(float(t), 6)],
                                                                  tip)
    assert max(abs(m.voltage_v) for m in truth) <= 10_000.0
    status = [m for _, m in bag["/hasel/controller/status"]]
    # the controller's last command, on exit, is 0 V, reported as mode "stopped" (issue 19);
    # before it the loop was running on the setpoint
    assert status[-1].mode == "stopped" and status[-1].voltage_v == 0.0
    assert bag["/hasel/voltage_command"][-1][1].voltage_v == 0.0
    assert status[-2].mode == "running" and math.isclose(status[-2].setpoint_m, SETPOINT_M)

    # --- the same bag through the mcap library; Jazzy metadata and ROS's type hashes
    from mcap.reader import make_reader
    mcap_files = [p for p in (tmp_path / "bags" / "test").iterdir() if p.suffix == ".mcap"]
    assert len(mcap_files) == 1
    with open(mcap_files[0], "rb") as f:
        reader = make_reader(f)
        n_mcap = sum(1 for _ in reader.iter_messages())
        schemas = {s.name: s.encoding for s in reader.get_summary().schemas.values()}
    assert n_mcap == sum(len(v) for v in bag.values())
    assert set(schemas.values()) == {"ros2msg"}
    meta = yaml.safe_load((tmp_path / "bags" / "test" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in info["topics_with_message_count"]}
    with ros_context(ros_domain) as ctx:
        import rclpy

        from hasel_interfaces.msg import ControllerStatus, RigMeasurement, StateEstimate
        probe = rclpy.create_node("hash_probe", context=ctx)
        for topic, typ in (("/probe/a", RigMeasurement), ("/probe/b", StateEstimate),
                           ("/probe/c", ControllerStatus)):
            node_pub = probe.create_publisher(typ, topic, 1)
            ros_hash = str(probe.get_publishers_info_by_topic(topic)[0].topic_type_hash)
            graph_topic = {"/probe/a": "/hasel/measurement", "/probe/b": "/hasel/state_estimate",
                           "/probe/c": "/hasel/controller/status"}[topic]
            assert hashes[graph_topic] == ros_hash
            probe.destroy_publisher(node_pub)
        probe.destroy_node()
