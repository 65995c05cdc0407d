# Controller status on hasel/controller/status (relative: /hasel/controller/status in the
# default namespace). Published every status_decimation-th command and on every mode change.
std_msgs/Header header
string mode                  # (hasel_control.supervisor, in the order checked)
                             # "output_down" (the output reports disarmed/faulted/e-stop -> 0 V,
                             #   no integration, until the output is armed again by a call),
                             # "invalid_state" (rejected or non-finite estimate -> 0 V),
                             # "stale" (state estimate too old -> 0 V), "idle" (no setpoint),
                             # "running"
string reason                # human-readable reason for the mode, empty when running normally
float64 setpoint_m           # desired tip position h*, m (NaN when idle)
float64 tip_m                # tip position of the latest state estimate, m
float64 error_m              # setpoint_m - tip_m, m
float64[] integral_state     # integral-action state x_c, C (one per subsystem; empty when IA is off)
float64 voltage_v            # last commanded voltage after saturation, V
float64 voltage_unsaturated_v  # the law's voltage before saturation, V
bool saturated               # true when the command was clipped to the voltage limit
float64 estimate_age_s       # age of the state estimate used, s (-1: none yet)
string output_state          # the output stage as last reported on hasel/output/status:
                             # "unknown" (no status yet), "armed", "disarmed", "faulted", "estop"
float64 stale_timeout_s      # the stale timeout in force, s (max of stale_timeout_s and
                             # stale_periods x the measured interval between estimates)
