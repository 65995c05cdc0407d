"""An open-loop voltage player that answers the lock-step sim like a controller.

Used by the main job's open-loop experiment and by the graph system tests. Needs
rclpy (a node supplied by the caller); the profile is any function t_s -> V.
"""
from __future__ import annotations


def open_loop_player(node, profile, period_s: float = 0.01):
    """Answer the lock-step sim like a controller: on the first measurement of each
    control slot publish ``profile(t)`` (V) with that measurement's stamp. Returns the
    list of ``(t_s, voltage_v)`` sent."""
    import math

    from hasel_interfaces.msg import RigMeasurement, VoltageCommand
    from hasel_ros import names, qos

    pub = node.create_publisher(VoltageCommand, names.VOLTAGE_COMMAND, qos.VOLTAGE_COMMAND.pub)
    sent, last_slot = [], [None]

    def on_meas(m):
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        slot = math.floor(t / period_s + 1e-6)
        if slot == last_slot[0]:
            return
        last_slot[0] = slot
        c = VoltageCommand()
        c.header.stamp = m.header.stamp
        c.measurement_stamp = m.header.stamp
        c.voltage_v = float(profile(t))
        pub.publish(c)
        sent.append((t, c.voltage_v))

    node.create_subscription(RigMeasurement, names.MEASUREMENT, on_meas, qos.MEASUREMENT.sub)
    return sent
