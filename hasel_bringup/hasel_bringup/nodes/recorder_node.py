"""hasel_recorder: record graph topics into a rosbag2 bag with MCAP storage.

Subscribes with ``raw=True`` (reliable, deep queue, the publisher's durability:
:func:`hasel_ros.qos.recorder_qos`) and hands the CDR bytes unchanged to
:class:`hasel_bringup.bag_writer.BagWriter`. The bag holds the resolved topic
names (``/hasel/...`` in the default namespace, ``/rig2/hasel/...`` in ``/rig2``).
Batched taking in real time (``take_period_s``), the loss count
(:class:`hasel_bringup.sequence_gaps.SequenceGaps`), the ready flag for the
lock-step sim (``require_publishers``, ``ready_topic``) and the output lines::

    recorder: BAG <path>
    recorder: COUNTS {"<topic>": <messages>, ...}
    recorder: WRITE_FAILED <ENOSPC|EFBIG|...>: ...   (once, when the disk stops the bag)

are described in docs/graph.md ("hasel_recorder"); its status goes to ``diagnostics``
(:mod:`.recorder_diagnostics`). What a kill or a full disk loses
(at most the last ``chunk_period_s`` of messages): docs/identification.md ("Cut and
damaged records").

Run::

    hasel_recorder --ros-args -p output_dir:=out/bags -p bag_name:=run1
"""
from __future__ import annotations

import json
import os
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Bool

from hasel_ros import names, qos
from hasel_ros.companion import make_companion
from hasel_ros.diagnostics import DiagnosticsPublisher, RateMeter
from hasel_ros.params import declare_table
from hasel_ros.spin import run

from ..bag_writer import BagWriter
from ..sequence_gaps import SequenceGaps
from .recorder_diagnostics import recorder_report
from .recorder_params import PARAMETERS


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
        self.writer = BagWriter(self.bag_path, topics, chunk_period_s=self.p["chunk_period_s"],
                                fsync=self.p["fsync"], on_error=self._write_failed)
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
        self._reader = make_companion(self, "reader", []) if self.batched else None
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
        self.gaps = SequenceGaps(topics)       # batched mode: losses per topic
        rate = RateMeter()
        self.diagnostics = DiagnosticsPublisher(self, lambda: [recorder_report(
            self.writer, self.gaps, self.unmatched(), rate, self.batched)])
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
        for topic, sub in self.subs.items():
            handle, msg_type = sub.handle, sub.msg_type
            while True:
                with handle:
                    got = handle.take_message(msg_type, True)
                if got is None:
                    break
                data, info = got
                batch.append((topic, info.get("received_timestamp", 0)
                              or clock.now().nanoseconds, data))
                self.gaps.see(topic, info.get("publication_sequence_number"))
        if batch:
            self.writer.put_many(batch)
        return len(batch)

    def _write_failed(self, failure: str) -> None:
        """The writer thread stopped on the disk: say it once; the node goes on (and drops)."""
        self.get_logger().error(f"bag {self.bag_path}: {failure}")
        print(f"recorder: WRITE_FAILED {failure}", flush=True)

    def _report(self) -> None:
        total = sum(self.writer.stats.received.values())
        waiting = "" if self.ready else f"; waiting for publishers on {self.unmatched()}"
        failed = f"; NOT WRITING ({self.writer.failure})" if self.writer.failure else ""
        self.get_logger().info(f"{total} messages received, writer queue max "
                               f"{self.writer.stats.max_queue}{waiting}{failed}")

    def destroy_node(self):
        if self._reader is not None:
            self._reader.destroy_node()
        return super().destroy_node()

    def on_exit(self) -> None:
        """Take what is left, close the bag, print the counts."""
        if self.batched:
            try:
                self.take_waiting()       # what arrived since the last take
            except Exception as exc:
                print(f"recorder: last take failed: {exc}", flush=True)
        counts = self.writer.close()
        print(f"recorder: COUNTS {json.dumps(counts)}", flush=True)
        if self.batched:
            print(f"recorder: LOST {json.dumps(self.gaps.report())}", flush=True)
        print(f"recorder: DROPPED {self.writer.dropped}", flush=True)
        if self.writer.failure:
            print(f"recorder: bag CUT {self.bag_path} ({self.writer.failure}; no metadata.yaml: "
                  "readers take it up to its last complete chunk)", flush=True)
        else:
            print(f"recorder: closed bag {self.bag_path}", flush=True)


def main(args=None) -> int:
    return run(RecorderNode, "hasel_recorder", args)   # bad parameters, existing bag: rc 1


if __name__ == "__main__":
    sys.exit(main())
