# The simulated graph: sim + estimator + controller + recorder, as separate
# processes.  hasel_run hasel_bringup/config/sim_graph.yaml
# Real time. Faster than real time (lock-step, /clock, sim time): use
#   hasel_run hasel_bringup/config/sim_graph_fast.yaml
# (not --set sim.real_time_factor=0.0 here: lock-step runs as fast as it can, and
# the sim would drop its SCHED_FIFO priority below).
# The latency chain (sim -> estimator -> controller) runs under SCHED_FIFO
# (rt_priority, hasel_bringup.runner), as a real-time control loop should: on the
# shared 2-core machine it took the controller from 496-498 to 499.1-499.8 Hz and
# the sense -> command p99 from 1.4-1.7 to 0.9-1.0 ms (docs/graph.md, "Latency").
# Without the privilege the runner says so and runs the nodes normally. `nice`
# and `cpus` are available too; none is set.
name: sim_graph
env:
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
use_sim_time: false
nodes:
  - name: recorder               # first, so it sees every message
    exe: hasel_recorder
    # rclpy reads the absolute /clock: remapped to the relative clock, as in the launch
    # files (one clock per rig: /clock here, <namespace>/clock under a namespace)
    args: &clock_remap ["--ros-args", "-r", "/clock:=clock"]
    params: {output_dir: out/bags}
    ready: "hasel_recorder READY"
    stop_last: true
  - name: sim
    exe: hasel_sim
    args: *clock_remap
    params_file: pkg://hasel_sim/config/sim.yaml
    clock_source: true
    ready: "hasel_sim READY"
    rt_priority: 20
    ends_graph: true             # exits by itself only with duration_s > 0 (or on an error)
  - name: estimator              # the truth stand-in (controller on the true state); the EKF is
                                 # exe hasel_estimator (graph_latency.py --estimator hasel)
    exe: truth_estimator
    args: *clock_remap
    ready: "truth_estimator READY"
    rt_priority: 20
  - name: controller
    exe: hasel_controller
    args: *clock_remap
    params_file: pkg://hasel_control/config/controller.yaml
    # status at 50 Hz (and on every mode change) instead of with each of the 500
    # commands a second: in real time on 2 cores the 450 extra messages a second
    # (controller + recorder) cost latency (docs/graph.md, "Latency")
    params: {status_decimation: 10}
    ready: "hasel_controller READY"
    rt_priority: 20
