# Parameters of the hasel_controller node (ROS params-file format):
#   hasel_controller --ros-args --params-file hasel_control/config/controller.yaml
# The node declares the same defaults (tests check that the two agree).
# Gains can be changed at run time (validated by hasel_control.Gains).
/**:   # every node name and namespace: the file still applies under __node:= / __ns:= remapping
  ros__parameters:
    rate_hz: 500.0                  # command rate, Hz
    trigger: estimate               # estimate: run on each estimate (decimated to rate_hz); timer
    stale_timeout_s: 0.05           # estimate older than this (or than stale_periods input periods): the law stops (hold, ramp_down, stale)
    stale_periods: 5.0              # the stale timeout is at least this many measured intervals between estimates
    # a stale estimate: hold the law's last voltage (integral frozen) for up to stale_hold_s
    # after the estimate it came from, then ramp to 0 V at stale_ramp_v_per_s, then 0 V.
    # Keep stale_hold_s <= the output stage's watchdog_timeout_s (docs/control.md, "Safety contract")
    stale_hold_s: 0.5               # s
    stale_ramp_v_per_s: 2000.0      # V/s
    voltage_limit_v: 10000.0        # setpoints needing more than this are refused, V
    min_voltage_v: -10000.0         # lower command limit, V
    n_subsystems: 4
    parameters_file: ""             # model YAML (its n must equal n_subsystems); "" = HaselParameters.default(n)
    reading: ""                     # "" = default table reading
    # hasel/controller/status every k-th command and on every mode change: 10 = 50 Hz at
    # 500 Hz (with 1, 499 Hz of status cost latency on 2 cores; docs/graph.md, "Latency")
    status_decimation: 10
    frame_id: hasel_rig
    # Gains.node_rate() (docs/control.md). The paper's sec. 5 gains (fig. 7) are
    # K_b_tilde 10, K_Q_tilde 1000, r55 0.1, K_int [0.5, 11, 1.2, 0.5]; they do not
    # converge within seconds at the node's rate on this model.
    K_b_tilde: 10000.0              # C/(s*rad)
    K_tilde: 1.0                    # C/(s*m) (unused by the law beta)
    K_phi_tilde: 1.0                # C/(s*Wb) (unused by the law beta)
    K_Q_tilde: 1.19e+10             # 1/s per unit r55 (charge pole at 0 for C* at 2 cm)
    r55: 0.1
    K_int: [150.0]                  # integral-action gain(s), 1/s per unit r55 (1 or n values)
    integral_action: true
