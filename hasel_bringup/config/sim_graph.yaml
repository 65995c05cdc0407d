# The simulated graph: sim + estimator + controller + recorder, as separate
# processes.  hasel_run hasel_bringup/config/sim_graph.yaml
# Real time by default. Faster than real time (lock-step, /clock, sim time):
#   hasel_run hasel_bringup/config/sim_graph.yaml --set sim.real_time_factor=0.0
# (use_sim_time is then needed everywhere: see sim_graph_fast.yaml).
# Per-node `nice` and `cpus` (scheduling priority, CPU affinity) are available
# (hasel_bringup.runner); none is set: on the shared 2-core machine they gave no
# measurable gain in p99 latency (docs/graph.md, "Latency").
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
  - name: sim
    exe: hasel_sim
    params_file: pkg://hasel_sim/config/sim.yaml
    clock_source: true
    ready: "hasel_sim READY"
    ends_graph: true             # exits by itself only with duration_s > 0 (or on an error)
  - name: estimator              # STAND-IN until hasel_estimation has its node
    exe: truth_estimator
    ready: "truth_estimator READY"
  - name: controller
    exe: hasel_controller
    params_file: pkg://hasel_control/config/controller.yaml
    # status at 50 Hz (and on every mode change) instead of with each of the 500
    # commands a second: in real time on 2 cores the 450 extra messages a second
    # (controller + recorder) cost latency (docs/graph.md, "Latency")
    params: {status_decimation: 10}
    ready: "hasel_controller READY"
