"""truth_estimator: a STAND-IN for the state estimator (hasel_estimation).

Republishes the sim's ground truth ``hasel/sim/ground_truth`` as the state
estimate ``hasel/state_estimate``, unchanged except for ``status``
("truth_stand_in"). It lets the graph and its tests run before the real
estimator lands, and gives the "controller on true state" baseline that the
estimator is compared with. It only works with the simulated plant.

It relays the serialized message (``raw=True``) and rewrites only the
trailing ``status`` string in the CDR bytes (:func:`relabel`), so a hop
costs no deserialisation or message construction in Python; a message it
cannot rewrite that way (another status, another encoding) goes the slow way,
deserialised and published again. Its status (relayed count and rate) goes to
``diagnostics`` about once a second.

Run::

    truth_estimator [--ros-args -p use_sim_time:=true]
"""
from __future__ import annotations

import struct
import sys

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from hasel_interfaces.msg import StateEstimate
from hasel_ros import names, qos
from hasel_ros.diagnostics import OK, DiagnosticsPublisher, RateMeter, Report
from hasel_ros.spin import run

TRUTH_TOPIC, ESTIMATE_TOPIC = names.GROUND_TRUTH, names.STATE_ESTIMATE

#: ``status`` of the sim's ground truth (hasel_sim.nodes.sim_node) and of the relayed estimate
TRUTH_STATUS = "ground_truth"
STAND_IN_STATUS = "truth_stand_in"


def _cdr_string(text: str) -> bytes:
    """A CDR (little-endian) string: uint32 length including the NUL, bytes, NUL."""
    b = text.encode() + b"\0"
    return struct.pack("<I", len(b)) + b


_CDR_LE = b"\x00\x01\x00\x00"     # encapsulation: plain CDR, little endian, no options
_OLD = _cdr_string(TRUTH_STATUS)
_NEW = _cdr_string(STAND_IN_STATUS)


def relabel(raw: bytes):
    """The serialized StateEstimate ``raw`` with ``status`` ground_truth -> truth_stand_in.

    ``status`` is the message's last field, so its CDR string ends the bytes
    (followed, as taken from the wire, by 0-3 zero bytes that pad the payload
    to a multiple of 4); its length word stays where it was (same alignment)
    and only the tail changes. Returns None when ``raw`` is not a
    little-endian CDR message ending in that status (then the caller
    deserialises).
    """
    if raw[:4] != _CDR_LE:
        return None
    for pad in range(4):
        tail = _OLD + b"\0" * pad
        if raw.endswith(tail):
            return raw[:len(raw) - len(tail)] + _NEW
    return None


class TruthEstimator(Node):
    def __init__(self, **kwargs):
        super().__init__("truth_estimator", **kwargs)
        self.pub = self.create_publisher(StateEstimate, ESTIMATE_TOPIC, qos.STATE_ESTIMATE.pub)
        self.create_subscription(StateEstimate, TRUTH_TOPIC, self._on_truth,
                                 qos.GROUND_TRUTH.sub,
                                 raw=True)
        self.count = 0
        self.slow = 0
        self._rate = RateMeter()
        self.diagnostics = DiagnosticsPublisher(self, self._diagnostics)
        self.get_logger().info(f"STAND-IN estimator: {TRUTH_TOPIC} -> {ESTIMATE_TOPIC} "
                               "(sim only; replace with hasel_estimation)")

    def _on_truth(self, raw: bytes) -> None:
        out = relabel(raw)
        if out is None:          # not the sim's layout: the slow, general way
            msg = deserialize_message(raw, StateEstimate)
            msg.status = STAND_IN_STATUS
            out = msg
            self.slow += 1
        self.pub.publish(out)
        self.count += 1

    def _diagnostics(self) -> list[Report]:
        rate = self._rate.rate(self.count)
        return [Report("truth stand-in", OK, f"relaying the sim's ground truth as the state "
                       f"estimate: {rate:.4g}/s", {"relayed": self.count, "relayed_per_s": rate,
                                                   "deserialised": self.slow})]

    def on_exit(self) -> None:
        print(f"truth_estimator: republished {self.count} estimates ({self.slow} "
              "deserialised)", flush=True)


def main(args=None) -> int:
    return run(TruthEstimator, "truth_estimator", args)


if __name__ == "__main__":
    sys.exit(main())
