# Parameters of the hasel_estimator node (ROS params-file format):
#   hasel_estimator --ros-args --params-file hasel_estimation/config/estimator.yaml
# Meaning, units and ranges: hasel_estimation/config.py (PARAMETERS) and docs/estimation.md.
# The node declares the same defaults; a test checks that the two agree.
/**:   # every node name and namespace: the file still applies under __node:= / __ns:= remapping
  ros__parameters:
    n_subsystems: 4                 # read-only: model size
    parameters_file: ""             # read-only: model YAML (its n must equal n_subsystems); "" = HaselParameters.default(n_subsystems)
    model_file: ""                  # read-only, deprecated: the old name of parameters_file
    follow_measurement_rate: true   # read-only: dt_s follows the measured interval between measurements
    publish_covariance: false       # read-only: also send the 5n x 5n covariance
    measurement_depth: 5            # read-only: measurements queued while the filter works; older ones are dropped and predicted over
    monitor_window: 1000            # read-only: model monitor's window, accepted tip samples (docs/estimation.md, "The model monitor")
    monitor_warn_z: 5.0             # read-only: its tests' two-sided threshold, standard deviations
    monitor_error_nis_ratio: 10.0   # read-only: ERROR when the window's NIS mean reaches this
    dt_s: 0.001                             # s
    tip_std_m: 1.0e-05                       # m
    voltage_std_v: 5.0                      # V
    current_std_a: 10.0                     # A
    use_current: false
    torque_noise_nm_rt_s: 2.0e-05            # N*m*sqrt(s)
    estimate_disturbance: true
    disturbance_rate_nm_per_rt_s: 0.02      # N*m/sqrt(s)
    flux_noise_wb_per_rt_s: 1.0             # Wb/sqrt(s)
    initial_theta_std_rad: 0.05             # rad
    initial_link_correlation: 0.99          # 1
    initial_phi_std_wb: 20000.0             # Wb
    initial_disturbance_std_nm: 0.01        # N*m
    gate_probability: 0.999                 # 1
    nis_window: 200                         # samples
    nis_probability: 0.99999                # 1
    max_consecutive_rejections: 10          # samples
    reacquire_after_rejections: 3           # samples
    max_gap_steps: 200                      # steps
    linearization_reuse_steps: 10           # steps
    prediction: "fast"
