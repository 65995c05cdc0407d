# The simulated graph: sim + estimator + controller + recorder, as separate
# processes.  hasel_run hasel_bringup/config/sim_graph.yaml
# Real time by default. Faster than real time (lock-step, /clock, sim time):
#   hasel_run hasel_bringup/config/sim_graph.yaml --set sim.real_time_factor=0.0
# (use_sim_time is then needed everywhere: see sim_graph_fast.yaml).
# nice: the real-time latency chain (sim -> estimator -> controller) is scheduled
# before the recorder (which buffers), and all of them before other work on the
# machine; negative values need CAP_SYS_NICE, without it the nodes run at 0
# (docs/graph.md, "Latency").
name: sim_graph
env:
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
use_sim_time: false
nodes:
  - name: recorder               # first, so it sees every message
    exe: hasel_recorder
    params: {output_dir: out/bags}
    ready: "hasel_recorder READY"
    stop_last: true
    nice: -5
  - name: sim
    exe: hasel_sim
    params_file: pkg://hasel_sim/config/sim.yaml
    clock_source: true
    ready: "hasel_sim READY"
    ends_graph: true             # exits by itself only with duration_s > 0 (or on an error)
    nice: -10
  - name: estimator              # STAND-IN until hasel_estimation has its node
    exe: truth_estimator
    ready: "truth_estimator READY"
    nice: -10
  - name: controller
    exe: hasel_controller
    params_file: pkg://hasel_control/config/controller.yaml
    # status at 50 Hz (and on every mode change) instead of with each of the 500
    # commands a second: in real time on 2 cores the 450 extra messages a second
    # (controller + recorder) cost latency (docs/graph.md, "Latency")
    params: {status_decimation: 10}
    ready: "hasel_controller READY"
    nice: -10
