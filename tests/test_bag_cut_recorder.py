"""The hasel_recorder node killed mid-stream, and under a file-size limit (a full disk).

A publisher in this process sends sequence-numbered UInt64 messages at ~500 Hz to a recorder
process (``chunk_period_s`` 0.25 s, batched takes). SIGKILL at a random instant: the bag has no
metadata.yaml, every message from the first recorded one up to its last is there (no gap),
and the last one was received at most chunk_period_s (+ scheduling slack) before the kill.
Under RLIMIT_FSIZE the recorder prints ``WRITE_FAILED EFBIG``, keeps running (it is stopped
with SIGINT and exits 0, saying ``bag CUT``), and the bag is readable up to its last chunk.
"""
from __future__ import annotations

import random
import signal
import time

import numpy as np
import pytest
from ros_helpers import ros_context

from hasel_identification.io.mcap_scan import scan_mcap

pytestmark = pytest.mark.graph   # starts ROS processes / an rclpy context (conftest.py, tiers)

TOPIC = "/test/seq"
PERIOD_S = 0.25


def _args(tmp_path, name, extra=()):
    return ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", f"bag_name:={name}",
            "-p", f'topics:=["{TOPIC}=std_msgs/msg/UInt64"]', "-p", "report_period_s:=0.0",
            "-p", f"chunk_period_s:={PERIOD_S}", "-p", "fsync:=false", *extra]


def _publish(ros_domain, rec, seconds: float, on_publish=None):
    """Publish k = 0, 1, ... every 2 ms for ``seconds``; returns the wall time (ns) at the end."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt64

    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("seq_pub", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        pub = node.create_publisher(UInt64, TOPIC, QoSProfile(depth=1000,
                                                             reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the recorder never matched"
            ex.spin_once(timeout_sec=0.05)
        t_end = time.monotonic() + seconds
        t_next = time.monotonic()
        k = 0
        while time.monotonic() < t_end:
            pub.publish(UInt64(data=k))
            k += 1
            t_next += 2e-3
            time.sleep(max(0.0, t_next - time.monotonic()))
        t_ns = time.time_ns()
        if on_publish is not None:
            on_publish()
        node.destroy_node()
    return t_ns, k


def _seqs(bag):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    scan = scan_mcap(next(bag.glob("*.mcap")))
    msgs = [m for ms in scan.messages.values() for m in ms]
    seq = np.array([store.deserialize_cdr(raw, "std_msgs/msg/UInt64").data for _, raw in msgs])
    return seq, np.array([m[0] for m in msgs]), scan


def test_a_sigkilled_recorder_loses_at_most_its_chunk_period(tmp_path, launch, ros_domain):
    rec = launch(exe="hasel_recorder", args=_args(tmp_path, "killed"), name="recorder")
    rec.wait_for_line("hasel_recorder READY", timeout=60)
    seconds = 1.5 + random.Random(29).uniform(0.0, 0.5)

    def kill():
        import os
        os.kill(rec.pid, signal.SIGKILL)

    t_kill, sent = _publish(ros_domain, rec, seconds, on_publish=kill)
    rec.popen.wait(10)
    assert rec.poll() == -signal.SIGKILL
    bag = tmp_path / "killed"
    assert not (bag / "metadata.yaml").exists()
    seq, logs, scan = _seqs(bag)
    assert scan.cut and seq.size > 0
    assert list(seq) == list(range(int(seq[0]), int(seq[0]) + seq.size)), "a gap before the cut"
    assert seq[0] < 50
    lost_s = (t_kill - int(logs[-1])) * 1e-9
    print(f"recorder SIGKILL: {sent - 1 - int(seq[-1])} of {sent} messages lost, tail {lost_s * 1e3:.0f} ms "
          f"(chunk_period_s {PERIOD_S})")
    assert lost_s <= PERIOD_S + 0.5, lost_s


def test_a_recorder_under_a_file_size_limit_stops_writing_and_says_so(tmp_path, launch, ros_domain):
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, (40000, 40000)); "
            "from hasel_bringup.nodes.recorder_node import main; sys.exit(main())")
    rec = launch(code=code, args=_args(tmp_path, "full"), name="recorder")
    rec.wait_for_line("hasel_recorder READY", timeout=60)
    _publish(ros_domain, rec, 2.0)
    rec.wait_for_line("recorder: WRITE_FAILED EFBIG", timeout=20)
    assert rec.poll() is None, "the recorder died on a full disk"
    assert rec.stop() == 0
    out = rec.output()
    assert "recorder: bag CUT" in out and "no metadata.yaml" in out, out
    dropped = int(next(ln for ln in out.splitlines() if ln.startswith("recorder: DROPPED")).split()[-1])
    assert dropped > 0
    bag = tmp_path / "full"
    assert not (bag / "metadata.yaml").exists()
    seq, _logs, scan = _seqs(bag)
    assert seq.size > 0 and list(seq) == list(range(int(seq[0]), int(seq[0]) + seq.size))
    assert next(bag.glob("*.mcap")).stat().st_size <= 40000
