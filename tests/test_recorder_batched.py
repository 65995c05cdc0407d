"""System test of the recorder's batched mode (real time): a take every take_period_s.

A publisher in this process sends sequence-numbered messages at about 1 kHz to a
recorder process. The bag must hold every message from the first one recorded on
(nothing lost, the last ones taken on SIGINT), with monotonic reception stamps,
and ``recorder: LOST`` must say 0. Starving the recorder on purpose (a history of
5 messages and a take every 0.4 s) must lose messages, and LOST must count exactly
the ones missing from the bag: the loss counter can fail.
"""
from __future__ import annotations

import json
import time

import pytest
from graph_helpers import read_bag
from ros_helpers import ros_context

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

TOPIC = "/test/seq"


def _record(tmp_path, launch, ros_domain, n_msgs, params):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt64

    args = ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "bag_name:=b",
            "-p", f'topics:=["{TOPIC}=std_msgs/msg/UInt64"]', "-p", "report_period_s:=0.0"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    rec = launch(exe="hasel_recorder", args=args, name="recorder")
    rec.wait_for_line("hasel_recorder READY", timeout=60)
    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("seq_pub", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        pub = node.create_publisher(UInt64, TOPIC, QoSProfile(
            depth=params.get("queue_depth", 1000), reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the recorder never matched"
            ex.spin_once(timeout_sec=0.05)
        t_next = time.monotonic()
        for k in range(n_msgs):
            pub.publish(UInt64(data=k))
            t_next += 1e-3
            time.sleep(max(0.0, t_next - time.monotonic()))
        time.sleep(0.003)          # less than a take period: the last take is on SIGINT
        rc = rec.stop()
        node.destroy_node()
    out = rec.output()
    assert rc == 0, out
    lost = json.loads(next(line for line in out.splitlines()
                           if line.startswith("recorder: LOST")).split("LOST", 1)[1])
    bag = read_bag(tmp_path / "b")
    return bag[TOPIC], lost[TOPIC], out


def test_batched_takes_lose_nothing_and_keep_reception_order(tmp_path, launch, ros_domain):
    n = 2000
    msgs, lost, out = _record(tmp_path, launch, ros_domain, n, {})
    assert "taking in batches every 10 ms" in out
    seq = [m.data for _, m in msgs]
    assert seq == list(range(seq[0], n)), "a gap or reordering after the first message"
    assert seq[0] < 50, f"first recorded message {seq[0]}: matched late"
    assert lost == 0
    stamps = [t for t, _ in msgs]        # read_bag gives log-time order: seq must agree
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)), "bag time not monotonic"
    # the bag time is the reception time, not the take time: ~1 ms apart, not in clumps
    spacing_ms = (stamps[-1] - stamps[0]) / (len(stamps) - 1) * 1e-6
    assert 0.8 < spacing_ms < 3.0, spacing_ms
    assert sum(1 for a, b in zip(stamps, stamps[1:], strict=False) if b == a) < len(stamps) // 10


def test_a_starved_recorder_counts_what_it_lost(tmp_path, launch, ros_domain):
    n = 1500
    msgs, lost, _ = _record(tmp_path, launch, ros_domain, n,
                            {"queue_depth": 5, "take_period_s": 0.4})
    seq = [m.data for _, m in msgs]
    missing = (seq[-1] - seq[0] + 1) - len(seq)
    assert missing > 100, f"the test did not starve the recorder (missing {missing})"
    assert lost == missing
