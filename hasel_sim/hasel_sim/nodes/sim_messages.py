"""The sim's per-tick messages: one RigMeasurement and one ground-truth StateEstimate,
refilled in place every tick (publish serialises at once; building two messages and
their headers 1000 times a second costs more than the plant step). Imports no rclpy."""
from __future__ import annotations

from hasel_interfaces.msg import RigMeasurement, StateEstimate

__all__ = ["TickMessages"]


class TickMessages:
    """The measurement and ground truth of one tick, filled from a ``TickResult``.

    ``slices`` is the model's state layout (``model.layout.slices``).
    """

    def __init__(self, n: int, slices: dict, frame_id: str):
        self.sl = slices
        self.measurement = m = RigMeasurement()
        m.header.frame_id = frame_id
        self.truth = g = StateEstimate(n=n, std_dev=[0.0] * (5 * n), tip_std_m=0.0,
                                       diverged=False, status="ground_truth")
        g.header.frame_id = frame_id

    def fill(self, r, set_stamp) -> None:
        """Fill both from ``r`` (a TickResult); ``set_stamp(stamp, t_s)`` stamps in place."""
        m, g, x, sl = self.measurement, self.truth, r.state, self.sl
        set_stamp(m.header.stamp, r.time_s)
        m.tip_m, m.tip_valid = float(r.reading.tip_m), bool(r.reading.tip_valid)
        m.voltage_v, m.current_a = float(r.reading.voltage_v), float(r.reading.current_a)
        m.current_valid = bool(r.reading.current_valid)
        g.header.stamp.sec = g.measurement_stamp.sec = m.header.stamp.sec
        g.header.stamp.nanosec = g.measurement_stamp.nanosec = m.header.stamp.nanosec
        g.theta_rad, g.l_p_m = x[sl["theta"]].tolist(), x[sl["l_p"]].tolist()
        g.p_nms, g.phi_wb, g.q_c = (x[sl[k]].tolist() for k in ("p", "phi", "Q"))
        g.tip_m, g.voltage_v = float(r.tip_m), float(r.applied_voltage_v)
