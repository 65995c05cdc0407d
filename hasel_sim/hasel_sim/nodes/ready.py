"""Latched readiness flags between nodes (the lock-step startup gate).

A node that must be ready before sim time starts (the recorder: every required
subscription matched to a publisher) publishes ``std_msgs/Bool`` on its ready
topic with :data:`READY_QOS`: reliable and transient local with depth 1, so a
node that subscribes later (the sim) still gets the latest value at once.
The sim's ``startup_ready_topics`` lists the topics whose latest value must be
``true`` before it starts sim time.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: The recorder's ready topic (hasel_bringup's recorder node, parameter ``ready_topic``).
RECORDER_READY_TOPIC = "/hasel/recorder/ready"

#: Reliable, transient local, keep-last 1: a late subscriber gets the latest flag.
READY_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
