"""The graph's QoS: one publisher/subscriber pair per topic.

A pair is what the two ends of a topic agree on; each node takes its end from
here (``qos.MEASUREMENT.pub`` in the sim and the driver, ``qos.MEASUREMENT.sub``
in the estimator), and the recorder takes :func:`recorder_qos`. The choices and
the measurements behind them are in docs/graph.md ("Latency").
"""
from __future__ import annotations

from typing import NamedTuple

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import names

__all__ = ["QosPair", "MEASUREMENT", "VOLTAGE_COMMAND", "STATE_ESTIMATE", "GROUND_TRUTH",
           "CONTROLLER_STATUS", "OUTPUT_STATUS", "DISTURBANCE", "DIAGNOSTICS", "CLOCK", "READY",
           "PAIRS",
           "recorder_qos"]


class QosPair(NamedTuple):
    """The publisher's and the subscriber's QoS of one topic."""

    pub: QoSProfile
    sub: QoSProfile


def _reliable(depth: int, durability=DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


#: Reliable keep-last 1000 (1 s at 1 kHz, 2 s at 500 Hz) for every publisher of a
#: high-rate topic: a sample the reader's DDS thread could not take in time (a
#: CPU-starved recorder) is resent from the writer's history on the reader's request;
#: with 200 (0.2 s) the recorder lost 85 of 30 000 in one run of
#: benchmarks/graph_latency.py (docs/graph.md, "Latency").
_DEEP = _reliable(1000)

#: Measurements. Reliable, keep-last 5 (5 ms at 1 kHz, 10 ms at 500 Hz): the estimator
#: uses every sample while it keeps up, and when it falls behind it works on the newest
#: ones and predicts over the dropped ones (docs/estimation.md), instead of working
#: through a backlog whose estimates are all late. Issue 19, a 2-core machine running
#: the graph as plain processes: with 200 the estimates came 50-200 ms late and the
#: controller was "stale" (> 50 ms) for 67-98 % of a sim hold; with 20, a saturated
#: estimator behind the 500 Hz driver ran a full queue behind (median age 48 ms). The
#: recorder has its own deep QoS (recorder_qos): it keeps every sample.
MEASUREMENT = QosPair(pub=_DEEP, sub=_reliable(5))
#: Commands. Subscriber best effort (compatible with reliable and best-effort
#: publishers alike; a lost command is what the output's watchdog is for), depth 10.
VOLTAGE_COMMAND = QosPair(
    pub=_DEEP,
    sub=QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                   history=HistoryPolicy.KEEP_LAST))
#: State estimates. The controller keeps the newest two: one that fell behind acts on
#: the latest state, not on a backlog of old ones (each would give a command reacting
#: to a stale sample); two, not one, so that when both estimates of a period arrive
#: while the law runs the period still gets its command (with one, the next period's
#: estimate overwrote them: a third of the missed periods in
#: benchmarks/graph_latency.py). Reliable, to match the estimator's publisher.
STATE_ESTIMATE = QosPair(pub=_DEEP, sub=_reliable(2))
#: The sim's ground truth. The truth stand-in relay keeps the newest two, for the same
#: reason as the controller (a pair a late sim tick sends back to back both pass).
GROUND_TRUTH = QosPair(pub=_DEEP, sub=_reliable(2))
#: Controller status: deep history, as every high-rate publisher.
CONTROLLER_STATUS = QosPair(pub=_DEEP, sub=_reliable(100))
#: Output status: reliable, transient local (a late subscriber gets the latest
#: statuses). Keep-last 10, not 1: with 1, a status published right after another (a
#: mode change after a periodic one) replaced it before the recorder had it (3-4 lost
#: per run).
OUTPUT_STATUS = QosPair(pub=_reliable(10, DurabilityPolicy.TRANSIENT_LOCAL),
                        sub=_reliable(10, DurabilityPolicy.TRANSIENT_LOCAL))
#: Disturbances: reliable, depth 10.
DISTURBANCE = QosPair(pub=_reliable(10), sub=_reliable(10))
#: Diagnostics (about 1 Hz per node): reliable, volatile, depth 10 on both ends, as
#: ROS's diagnostic_updater publishes them; a reliable publisher also serves the
#: best-effort subscribers of monitors (rqt_robot_monitor, Foxglove).
DIAGNOSTICS = QosPair(pub=_reliable(10), sub=_reliable(10))
#: /clock: reliable, depth 10.
CLOCK = QosPair(pub=_reliable(10), sub=_reliable(10))
#: Ready flags: reliable, transient local, keep-last 1 (a late subscriber gets the
#: latest flag at once).
READY = QosPair(pub=_reliable(1, DurabilityPolicy.TRANSIENT_LOCAL),
                sub=_reliable(1, DurabilityPolicy.TRANSIENT_LOCAL))

#: graph topic (relative name, as in :data:`hasel_ros.names.TOPIC_TYPES`) -> its pair
PAIRS = {
    names.MEASUREMENT: MEASUREMENT,
    names.VOLTAGE_COMMAND: VOLTAGE_COMMAND,
    names.STATE_ESTIMATE: STATE_ESTIMATE,
    names.GROUND_TRUTH: GROUND_TRUTH,
    names.CONTROLLER_STATUS: CONTROLLER_STATUS,
    names.OUTPUT_STATUS: OUTPUT_STATUS,
    names.DISTURBANCE: DISTURBANCE,
    names.DIAGNOSTICS: DIAGNOSTICS,
    names.CLOCK: CLOCK,
    names.RECORDER_READY: READY,
}


def _relative(topic: str, namespace: str) -> str:
    """The graph name of ``topic`` (as given, or resolved in ``namespace``), or ''."""
    if topic in PAIRS:
        return topic
    prefix = namespace.rstrip("/") + "/"
    if topic.startswith(prefix) and topic[len(prefix):] in PAIRS:
        return topic[len(prefix):]
    return ""


def recorder_qos(topic: str, depth: int, namespace: str = "/") -> QoSProfile:
    """The recorder's subscription QoS for ``topic``: reliable keep-last ``depth``,
    with the durability of the topic's publisher (transient local for the output
    status, so the recorder also gets the statuses published before it matched);
    volatile for a topic that is not a graph topic."""
    pair = PAIRS.get(_relative(topic, namespace))
    durability = pair.pub.durability if pair is not None else DurabilityPolicy.VOLATILE
    return _reliable(int(depth), durability)
