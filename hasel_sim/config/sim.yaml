# Parameters of the hasel_sim node (ROS params-file format):
#   hasel_sim --ros-args --params-file hasel_sim/config/sim.yaml
# The node declares the same defaults (tests check that the two agree); the
# sensor defaults and their reasons are in docs/graph.md.
# extensions, startup_subscribers and startup_ready_topics (string lists) are not listed: an empty
# YAML list has no type; the node declares them with the value [] (so `ros2 param dump` lists them).
#   e.g. -p 'extensions:=[name]' -p 'extension_params:={name: {k: 1.0}}'
/**:   # every node name and namespace: the file still applies under __node:= / __ns:= remapping
  ros__parameters:
    sensor_rate_hz: 1000.0              # sensor (DAQ) rate: one plant advance + one measurement per period, Hz
    integration_step_s: 0.0             # largest internal integrator step, s; 0 = one step per sensor period
    real_time_factor: 1.0               # sim time per wall time; 0 = lock-step, as fast as possible
    publish_clock: false                # publish /clock (sim time) and stamp with sim time; forced on when real_time_factor != 1
    lockstep_period_s: 0.002            # lock-step mode: sim time advanced between waits for the controller (= its period), s
    lockstep_timeout_s: 0.2             # lock-step mode: longest wall-time wait for a command, s
    lockstep_resend_s: 0.05             # lock-step mode: re-send the sample at t = 0 this often until a command answers it (lost in discovery), s; 0 = never
    startup_wait_s: 10.0                # lock-step mode: longest wall-time wait for the startup conditions (command publisher, startup_subscribers, startup_ready_topics), then start anyway (logged), s
    startup_settle_s: 1.0               # lock-step mode: settle time after the startup conditions hold, s (0.3 lost the first commands in the bag once on a loaded CI run)
    duration_s: 0.0                     # stop and exit after this much sim time, s; 0 = run until stopped
    max_catchup_ticks: 20               # paced modes: a late timer callback runs at most this many due ticks at once (more: skipped, counted, logged)
    status_rate_hz: 20.0                # OutputStatus rate (sim time), Hz; also on every change
    integrator: fast                    # plant integrator: fast (compiled) | dg (discrete gradient); extensions force dg
    refit_rtol: 1.0e-06                 # 'dg' plants: refit tolerance (FittedDiscreteGradient fit_rtol)
    n_subsystems: 4                     # number of subsystems n of the model
    parameters_file: ""                 # model parameters YAML (HaselParameters.save_yaml); empty = HaselParameters.default(n)
    reading: ""                         # table reading for HaselParameters.from_table (e.g. gamma1_percent, table_literal); empty = default
    extension_params: ""                # YAML mapping {extension: {param: value}}
    seed: 0                             # seed of the sensor noise
    frame_id: hasel_rig                 # frame_id of published headers
    start_armed: true                   # start with the output armed (the real driver never does)
    voltage_limit_v: 10000.0            # absolute output voltage limit, V (<= amplifier_range_v)
    amplifier_range_v: 10000.0          # amplifier output range, V (Trek 610E: 10 kV)
    slew_limit_v_per_s: 100000.0        # configured slew-rate limit, V/s
    current_limit_a: 0.002              # amplifier current limit, A; with load_capacitance_f it bounds the slew rate
    load_capacitance_f: 1.0e-08          # actuator capacitance (upper bound), F
    watchdog_timeout_s: 0.5             # after the first command: no valid command for 0.5 s -> ramp to 0 V, fault (docs/driver.md)
    discharge_ramp_v_per_s: 0.0         # ramp rate to 0 V on disarm/fault, V/s; 0 = the effective slew rate
    single_publisher_only: false        # reject commands while more than one publisher is seen on /hasel/voltage_command
    sensor:
      tip_scale_si_per_v: 0.0025        # tip: SI units per DAQ volt
      tip_offset_si: 0.018              # tip: SI value that reads 0 V at the DAQ
      tip_noise_v_rms: 0.001            # tip: white noise at the DAQ input, V RMS
      tip_sensor_noise_si_rms: 5.0e-07   # tip: sensor noise before the analog chain, SI RMS
      tip_adc_bits: 16                  # tip: ADC bits over the input range (0 = no quantisation)
      tip_input_range_v: 10.0           # tip: DAQ input range, +-V
      tip_valid_range_v: 9.2            # tip: beyond +-this the reading is flagged invalid, V
      tip_latency_s: 0.001              # tip: delay from the physical quantity to the DAQ sample, s
      voltage_scale_si_per_v: 1000.0    # voltage: SI units per DAQ volt
      voltage_offset_si: 0.0            # voltage: SI value that reads 0 V at the DAQ
      voltage_noise_v_rms: 0.001        # voltage: white noise at the DAQ input, V RMS
      voltage_sensor_noise_si_rms: 0.0  # voltage: sensor noise before the analog chain, SI RMS
      voltage_adc_bits: 16              # voltage: ADC bits over the input range (0 = no quantisation)
      voltage_input_range_v: 10.0       # voltage: DAQ input range, +-V
      voltage_valid_range_v: 10.5       # voltage: beyond +-this the reading is flagged invalid, V
      voltage_latency_s: 0.0            # voltage: delay from the physical quantity to the DAQ sample, s
      current_scale_si_per_v: 0.0002    # current: SI units per DAQ volt
      current_offset_si: 0.0            # current: SI value that reads 0 V at the DAQ
      current_noise_v_rms: 0.001        # current: white noise at the DAQ input, V RMS
      current_sensor_noise_si_rms: 0.0  # current: sensor noise before the analog chain, SI RMS
      current_adc_bits: 16              # current: ADC bits over the input range (0 = no quantisation)
      current_input_range_v: 10.0       # current: DAQ input range, +-V
      current_valid_range_v: 10.5       # current: beyond +-this the reading is flagged invalid, V
      current_latency_s: 0.0            # current: delay from the physical quantity to the DAQ sample, s
      current_wired: true               # simulate the current monitor channel (false: current_valid is false)
