# Parameters of the hasel_driver node (ROS params-file format):
#   hasel_driver --ros-args --params-file hasel_driver/config/driver.yaml
# The node declares the same defaults; tests check that the two agree.
# Safety limits can be changed at run time only while the output is disarmed.
/**:   # every node name and namespace: the file still applies under __node:= / __ns:= remapping
  ros__parameters:
    backend: modbus                 # hasel_driver.backends: modbus (networked DAQ) | mock (in-process, no hardware) | package.module:factory
    rate_hz: 500.0                  # I/O loop: DAC write + sample + /hasel/measurement
    status_rate_hz: 20.0            # /hasel/output/status (also on every state change)
    voltage_limit_v: 10000.0        # |U| limit, V; never above amplifier_range_v
    amplifier_range_v: 10000.0      # Trek 610E: +-10 kV
    slew_limit_v_per_s: 100000.0    # configured slew limit, V/s
    current_limit_a: 0.002          # Trek 610E: +-2 mA
    load_capacitance_f: 1.0e-08     # actuator capacitance upper bound, F -> slew <= I/C
    watchdog_timeout_s: 0.5             # after the first command: no valid command for 0.5 s -> ramp to 0 V, fault (docs/driver.md)
    discharge_ramp_v_per_s: 0.0     # 0 = use the effective slew rate
    single_publisher_only: false    # true: refuse commands while >1 publisher is seen
    drop_commands_stamped_before_arm: true  # a command queued before arming is never applied
    publisher_check_period_s: 0.5
    daq_config_file: ""             # "" = packaged config/labjack_t7.yaml
    daq_host: ""                    # "" = host in the DAQ YAML; set your DAQ's address
    daq_port: 0                     # 0 = port in the DAQ YAML (502)
    daq_timeout_s: 0.0              # 0 = timeout_s in the DAQ YAML (0.1 s)
    link_ride_through_s: 0.15       # a late DAQ answer: resent on a fresh connection within this (< the DAQ's 0.2 s device watchdog)
    reconnect_period_s: 0.5
    exit_hold_s: 0.2                # keep writing 0 V this long before exiting
    frame_id: hasel_rig
