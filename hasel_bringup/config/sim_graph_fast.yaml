# The simulated graph, lock-step faster than real time (the sim publishes /clock,
# every other node runs on sim time).
#   hasel_run hasel_bringup/config/sim_graph_fast.yaml
# The sim's lockstep_period_s must equal the controller's period (1/rate_hz).
name: sim_graph_fast
env:
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
use_sim_time: true
nodes:
  - name: recorder               # first, so it sees every message
    exe: hasel_recorder
    # rclpy reads the absolute /clock: remapped to the relative clock, as in the launch
    # files (one clock per rig: /clock here, <namespace>/clock under a namespace)
    args: &clock_remap ["--ros-args", "-r", "/clock:=clock"]
    params:
      output_dir: out/bags
      # /hasel/recorder/ready turns true once each of these has a matched publisher
      require_publishers: ["/hasel/measurement", "/hasel/sim/ground_truth",
                           "/hasel/output/status", "/hasel/voltage_command",
                           "/hasel/state_estimate", "/hasel/controller/status"]
    ready: "hasel_recorder READY"
    stop_last: true
  - name: sim
    exe: hasel_sim
    args: *clock_remap
    params_file: pkg://hasel_sim/config/sim.yaml
    params:
      real_time_factor: 0.0
      publish_clock: true
      # start sim time only once recorder, estimator and controller are matched
      startup_subscribers: ["/hasel/measurement=1", "/hasel/sim/ground_truth=2",
                            "/hasel/output/status=1", "/clock=3"]
      # ... and the recorder has matched every publisher it must record (its ready flag)
      startup_ready_topics: ["/hasel/recorder/ready"]
    clock_source: true
    ready: "hasel_sim READY"
    ends_graph: true             # exits by itself only with duration_s > 0 (or on an error)
  - name: estimator              # the truth stand-in (controller on the true state); the EKF is
                                 # exe hasel_estimator (tests/test_estimation_graph.py runs it)
    exe: truth_estimator
    args: *clock_remap
    ready: "truth_estimator READY"
  - name: controller
    exe: hasel_controller
    args: *clock_remap
    params_file: pkg://hasel_control/config/controller.yaml
    # lock-step: a status with every command (the full record; sim time waits for it)
    params: {status_decimation: 1}
    ready: "hasel_controller READY"
