# Controller status on hasel/controller/status (relative: /hasel/controller/status in the
# default namespace). Published every status_decimation-th command and on every mode change.
std_msgs/Header header
string mode                  # (hasel_control.supervisor, in the order checked)
                             # "output_down" (the output reports disarmed/faulted/e-stop -> 0 V,
                             #   no integration, until the output is armed again by a call),
                             # "invalid_state" (rejected or non-finite estimate -> 0 V),
                             # a stale estimate, in turn: "hold" (the law's last voltage again,
                             #   integral frozen, up to stale_hold_s after the estimate it came
                             #   from), "ramp_down" (towards 0 V at stale_ramp_v_per_s, integral
                             #   frozen), "stale" (0 V, integral reset);
                             # "idle" (no setpoint), "running", "stopped" (exiting: 0 V)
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
# Entries into each reaction since the node started (a mode change counts one episode of the
# new mode; published with every status, so a recorder can tell episodes apart from samples):
uint32 hold_episodes         # entries into "hold" (a stall shorter than the hold ends here)
uint32 ramp_down_episodes    # entries into "ramp_down" (a stall longer than the hold)
uint32 stale_episodes        # entries into "stale" (0 V: after a full ramp, or nothing to hold)
uint32 invalid_state_episodes  # entries into "invalid_state"
uint32 output_down_episodes  # entries into "output_down"
