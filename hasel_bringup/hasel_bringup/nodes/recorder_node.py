"""hasel_recorder: record graph topics into a rosbag2 bag with MCAP storage.

Subscribes with ``raw=True`` (reliable, deep queue) and hands the CDR bytes
unchanged to :class:`hasel_bringup.bag_writer.BagWriter`, whose writer
thread writes them through rosbags. The bag's timestamps are the recorder's
ROS clock at reception (sim time under ``use_sim_time``). On SIGINT or
SIGTERM it drains the queue, closes the bag (metadata.yaml) and prints::

    recorder: BAG <path>
    recorder: COUNTS {"<topic>": <messages>, ...}

Parameters: ``topics`` (string list; ``/name`` for a known graph topic or
``/name=pkg/msg/Type``; default: every topic of docs/architecture.md),
``output_dir`` (default ``out/bags``), ``bag_name`` (default
``hasel_<date>_<time>``), ``queue_depth`` (DDS history per subscription),
``require_publishers`` and ``ready_topic`` (below), ``take_period_s`` (below).

Taking in batches: in real time (no ``use_sim_time``) the subscriptions live
on a companion node that no executor spins, and a wall timer takes every
waiting message of every subscription each ``take_period_s`` (default 10 ms),
handing them to the writer as one batch. The bag time of each message is its
reception time in the DDS layer (``received_timestamp``, the ROS clock's
base without sim time), so batching does not blur the stamps. Compared with a
callback per message (~4.5 kHz of messages in the benchmark graph) the
recorder wakes up 100 times a second instead of thousands, and its CPU
leaves the latency chain alone (docs/graph.md, "Latency"). The DDS history
(``queue_depth``, 1000) holds one second of a 1 kHz topic, so a take period
of up to about 0.5 s loses nothing. On stop, one last take drains the
readers before the bag closes. ``take_period_s: 0``, and any run under
``use_sim_time`` (the bag time must then be sim time at reception), use a
callback per message.

Losses: in batched mode the recorder also counts, per topic, the gaps in the
publisher's sequence numbers after the first message it took (messages the
DDS layer lost between that publisher and the recorder, for example a
publisher's history overwritten while the recorder was starved), and prints
``recorder: LOST {...}`` at the end (a topic with several publishers is
reported as unknown: their numbers interleave).

Ready gate: with ``require_publishers`` (recorded topics), the recorder
publishes ``std_msgs/Bool`` on ``ready_topic`` (default
``/hasel/recorder/ready``; reliable, transient local, depth 1, so a late
subscriber still gets it): ``false`` at start, ``true`` once each of those
subscriptions has matched at least one publisher (checked on every "matched"
event and every ``match_check_period_s`` of wall time), and prints
``recorder: MATCHED ...``. The lock-step sim waits for it
(``startup_ready_topics``) before sim time starts, so nothing the graph
publishes from t = 0 on is missed. Without ``require_publishers`` it
publishes ``true`` at once.

Run::

    hasel_recorder --ros-args -p output_dir:=out/bags -p bag_name:=run1
"""
from __future__ import annotations

import json
import os
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Bool

from hasel_ros import names, qos
from hasel_ros.params import declare_table
from hasel_ros.spin import executor_name, spin, start_node

from ..bag_writer import BagWriter

PARAMETERS = {
    "topics": (list, "topics to record: '/name' (known graph topic) or '/name=pkg/msg/Type'; "
               "empty = every graph topic", None, True),
    "output_dir": ("out/bags", "folder in which the bag folder is created", None, True),
    "bag_name": ("", "bag folder name; empty = hasel_<YYYYmmdd_HHMMSS>", None, True),
    "queue_depth": (1000, "DDS history depth per subscription (keep-last)", (1, 100000), True),
    "report_period_s": (5.0, "log the message counts this often (wall), s; 0 = never",
                        (0.0, 3600.0), True),
    "require_publishers": (list, "recorded topics that must each have >= 1 matched publisher "
                           "before ready_topic says true (the lock-step sim waits for it); "
                           "empty = ready at once", None, True),
    "ready_topic": (names.RECORDER_READY, "std_msgs/Bool, transient local: false until every "
                    "require_publishers subscription is matched, then true", None, True),
    "take_period_s": (0.01, "real time: take every waiting message each this often (wall), s; "
                      "0 = a callback per message (always so under use_sim_time)",
                      (0.0, 0.5), True),
    "match_check_period_s": (0.05, "how often (wall) the matched publishers are counted until "
                             "ready, s", (0.001, 10.0), True),
}


def _import_type(msgtype: str):
    pkg, kind, name = msgtype.split("/")
    mod = __import__(f"{pkg}.{kind}", fromlist=[name])
    return getattr(mod, name)


class RecorderNode(Node):
    """Raw-CDR recorder (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("hasel_recorder", **kwargs)
        self.p = declare_table(self, PARAMETERS)
        # the bag holds the resolved (absolute) names: /hasel/... in the default namespace
        topics = {self.resolve_topic_name(t): kind for t, kind in
                  names.resolve_topics(self.p["topics"] or names.DEFAULT_RECORDED).items()}
        name = self.p["bag_name"] or time.strftime("hasel_%Y%m%d_%H%M%S")
        self.bag_path = os.path.abspath(os.path.join(self.p["output_dir"], name))
        self.writer = BagWriter(self.bag_path, topics)
        required = [self.resolve_topic_name(str(t).strip())
                    for t in self.p["require_publishers"] if str(t).strip()]
        unknown = sorted(set(required) - set(topics))
        if unknown:
            raise ValueError(f"require_publishers {unknown} are not recorded topics "
                             f"({sorted(topics)})")
        depth = int(self.p["queue_depth"])
        sim_time = self.get_parameter("use_sim_time").value
        self.batched = self.p["take_period_s"] > 0 and not sim_time
        # batched: the subscriptions sit on a node no executor spins (no callback per
        # message); the take timer below empties them
        self._reader = (Node("hasel_recorder_reader", context=self.context)
                        if self.batched else None)
        owner = self._reader or self
        self.subs = {}
        for topic, msgtype in topics.items():
            profile = qos.recorder_qos(topic, depth, self.get_namespace())
            events = (SubscriptionEventCallbacks(matched=lambda _info: self._check_ready())
                      if topic in required and not self.batched else None)
            self.subs[topic] = owner.create_subscription(
                _import_type(msgtype), topic, self._callback(topic), profile, raw=True,
                event_callbacks=events)
        self.required = required
        self.ready = False
        self._t0 = time.monotonic()
        self.pub_ready = self.create_publisher(Bool, self.p["ready_topic"], qos.READY.pub)
        self.get_logger().info(f"recording {len(topics)} topics to {self.bag_path}")
        print(f"recorder: BAG {self.bag_path}", flush=True)
        # wall-clock timers: under use_sim_time, sim time does not run before the sim starts
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._match_timer = None
        if not self._check_ready():
            self.pub_ready.publish(Bool(data=False))
            self._match_timer = self.create_timer(self.p["match_check_period_s"],
                                                  self._check_ready, clock=wall)
        if self.p["report_period_s"] > 0:
            self.create_timer(self.p["report_period_s"], self._report, clock=wall)
        #: batched mode: messages lost between a publisher and this recorder, per topic:
        #: gaps in the publisher's sequence numbers after the first message taken
        #: (topics with more than one publisher are not counted: gaps_unknown)
        self.gaps = {t: 0 for t in topics}
        self.gaps_unknown = set()
        self._last_seq = {}
        if self.batched:
            self.create_timer(self.p["take_period_s"], self.take_waiting, clock=wall)
        self.get_logger().info(
            f"taking in batches every {self.p['take_period_s'] * 1e3:g} ms" if self.batched
            else "taking with a callback per message")

    def unmatched(self) -> list:
        """Required topics without a matched publisher."""
        return [t for t in self.required if self.subs[t].get_publisher_count() < 1]

    def _check_ready(self) -> bool:
        if self.ready:
            return True
        if self.unmatched():
            return False
        self.ready = True
        self.pub_ready.publish(Bool(data=True))
        if getattr(self, "_match_timer", None) is not None:
            self._match_timer.cancel()
        if self.required:
            print(f"recorder: MATCHED {len(self.required)} required topic(s) after "
                  f"{time.monotonic() - self._t0:.2f} s: {', '.join(self.required)}", flush=True)
        return True

    def _callback(self, topic: str):
        clock = self.get_clock()
        put = self.writer.put

        def cb(data: bytes) -> None:
            put(topic, clock.now().nanoseconds, data)
        return cb

    def take_waiting(self) -> int:
        """Batched mode: take every waiting message of every subscription; return the
        number taken."""
        batch = []
        clock = self.get_clock()
        last_seq, gaps = self._last_seq, self.gaps
        for topic, sub in self.subs.items():
            handle, msg_type = sub.handle, sub.msg_type
            while True:
                with handle:
                    got = handle.take_message(msg_type, True)
                if got is None:
                    break
                data, info = got
                t_ns = info.get("received_timestamp", 0) or clock.now().nanoseconds
                batch.append((topic, t_ns, data))
                seq = info.get("publication_sequence_number")
                prev = last_seq.get(topic)
                if seq is not None and topic not in self.gaps_unknown:
                    if prev is not None and seq <= prev:
                        self.gaps_unknown.add(topic)   # a second publisher interleaves
                    else:
                        if prev is not None:
                            gaps[topic] += seq - prev - 1
                        last_seq[topic] = seq
        if batch:
            self.writer.put_many(batch)
        return len(batch)

    def _report(self) -> None:
        total = sum(self.writer.stats.received.values())
        waiting = "" if self.ready else f"; waiting for publishers on {self.unmatched()}"
        self.get_logger().info(f"{total} messages received, writer queue max "
                               f"{self.writer.stats.max_queue}{waiting}")

    def finish(self) -> dict:
        if self.batched:
            try:
                self.take_waiting()       # what arrived since the last take
            except Exception as exc:
                print(f"recorder: last take failed: {exc}", flush=True)
        counts = self.writer.close()
        print(f"recorder: COUNTS {json.dumps(counts)}", flush=True)
        if self.batched:
            lost = {t: ("unknown: several publishers" if t in self.gaps_unknown else g)
                    for t, g in self.gaps.items()}
            print(f"recorder: LOST {json.dumps(lost)}", flush=True)
        print(f"recorder: DROPPED {self.writer.dropped}", flush=True)
        print(f"recorder: closed bag {self.bag_path}", flush=True)
        return counts


def main(args=None) -> int:
    rclpy.init(args=args)
    node, executor = start_node(RecorderNode, "hasel_recorder")   # bad parameters, existing bag
    if node is None:
        return 1
    node.get_logger().info(f"executor: {executor_name(executor)}")
    print("hasel_recorder READY", flush=True)
    try:
        spin(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.finish()
        executor.shutdown(timeout_sec=0.1)
        if node._reader is not None:
            node._reader.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
