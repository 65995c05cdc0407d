"""The output stage's ROS interface: names and QoS shared by the real driver and the
simulated plant, so that swapping one for the other changes nothing in the graph."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

MEASUREMENT_TOPIC = "/hasel/measurement"
COMMAND_TOPIC = "/hasel/voltage_command"
STATUS_TOPIC = "/hasel/output/status"
ARM_SERVICE = "/hasel/output/arm"
ESTOP_SERVICE = "/hasel/output/estop"
RESET_SERVICE = "/hasel/output/reset"

#: Commands: best effort is compatible with reliable and best-effort publishers
#: alike; a lost command is what the watchdog is for.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST)
#: Measurements: reliable; keep-last 1000 (1 s at 1 kHz). A sample the reader's DDS
#: thread could not take in time (a CPU-starved recorder) is resent from the writer's
#: history on the reader's request; with 200 (0.2 s) the recorder measured 85 of
#: 30 000 lost in one run of benchmarks/graph_latency.py (docs/graph.md, "Latency").
MEASUREMENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: Status: reliable, transient local (a late subscriber gets the latest statuses).
#: Keep-last 10, not 1: with 1, a status published right after another (a mode change
#: after a periodic one) replaced it before the recorder had it (3-4 lost per run).
STATUS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
