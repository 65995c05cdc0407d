# The real rig: the same graph with the driver in place of the sim (same
# topics, same units, same output safety core). The driver starts DISARMED:
# call /hasel/output/arm once the rig is ready. Set daq_host for your DAQ:
#   hasel_run hasel_bringup/config/rig_graph.yaml --set driver.daq_host=192.0.2.10
# The estimator entry must be the real estimator (hasel_estimation): the
# truth stand-in only works with the sim's ground truth. The latency chain
# (driver -> estimator -> controller) runs under SCHED_FIFO 20 where permitted,
# as in sim_graph.yaml.
name: rig_graph
env:
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
use_sim_time: false
nodes:
  - name: recorder
    exe: hasel_recorder
    # rclpy reads the absolute /clock: remapped to the relative clock, as in the launch
    # files (one clock per rig: /clock here, <namespace>/clock under a namespace)
    args: &clock_remap ["--ros-args", "-r", "/clock:=clock"]
    params: {output_dir: out/bags}
    ready: "hasel_recorder READY"
    stop_last: true
  - name: driver
    exe: hasel_driver
    args: *clock_remap
    params_file: pkg://hasel_driver/config/driver.yaml
    rt_priority: 20
  - name: estimator
    exe: hasel_estimator
    args: *clock_remap
    rt_priority: 20
  - name: controller
    exe: hasel_controller
    args: *clock_remap
    params_file: pkg://hasel_control/config/controller.yaml
    ready: "hasel_controller READY"
    rt_priority: 20
