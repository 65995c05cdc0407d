"""The bag tail a SIGKILL loses: the recorder's writer with chunk flushes against rosbags' own (issue 29).

A writer process (``hasel_bringup.bag_writer.BagWriter``, the recorder's) records a 500 Hz
RigMeasurement stream (header stamp k * 2 ms, log time = its wall clock) and is SIGKILLed at
a random instant 1-3 s after it started writing. The bag it leaves (no footer, no
metadata.yaml) is read back by ``hasel_identification``'s reader. Per trial: the tail lost
(kill time - log time of the last message in the bag) and the messages missing before that
last one (must be 0). Two writers, in the same run:

* ``chunked``: ``chunk_period_s`` (default 0.5 s, the recorder's default), fsync on;
* ``baseline``: ``chunk_period_s`` 0, i.e. rosbags' behaviour (a chunk reaches the file
  only at 1 MiB; a kill before that loses everything written).

Prints one line per trial, then per writer the max and median tail lost, and ends with

    max_bag_tail_lost_s: X   (chunked writer)
    messages_lost_before_tail: N

    .venv/bin/python benchmarks/bag_kill_tail.py [--trials 10] [--period 0.5] [--seed 29]
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r'''
import time
from hasel_bringup.bag_writer import BagWriter
T = "hasel_interfaces/msg/RigMeasurement"
w = BagWriter({path!r}, {{"/hasel/measurement": T}}, chunk_period_s={period!r}, fsync={fsync!r})
S = w.typestore.types
k = 0
t_next = time.monotonic()
print("WRITING", flush=True)
while True:
    ns = k * 2_000_000
    st = S["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    msg = S[T](header=S["std_msgs/msg/Header"](stamp=st, frame_id=""), tip_m=1e-3, tip_valid=True,
               voltage_v=100.0, current_a=0.0, current_valid=False)
    w.put("/hasel/measurement", time.time_ns(), bytes(w.typestore.serialize_cdr(msg, T)))
    k += 1
    t_next += 0.002
    time.sleep(max(0.0, t_next - time.monotonic()))
'''


def trial(folder: Path, name: str, period: float, fsync: bool, delay_s: float) -> tuple:
    """``(tail lost s, messages missing before the last one, messages in the bag)``."""
    from hasel_identification.errors import CorruptDataError
    from hasel_identification.io.bag import typestore
    from hasel_identification.io.mcap_scan import scan_mcap

    bag = folder / name
    code = CHILD.format(path=str(bag), period=period, fsync=fsync)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "WRITING":
        raise RuntimeError("the writer did not start")
    t_start = time.time_ns()
    time.sleep(delay_s)
    t_kill = time.time_ns()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    try:
        scan = scan_mcap(next(bag.glob("*.mcap")))
    except (StopIteration, CorruptDataError):
        return (t_kill - t_start) * 1e-9, 0, 0
    store = typestore()
    msgs = [m for ms in scan.messages.values() for m in ms]
    if not msgs:
        return (t_kill - t_start) * 1e-9, 0, 0
    seq = []
    for _, raw in msgs:
        st = store.deserialize_cdr(raw, "hasel_interfaces/msg/RigMeasurement").header.stamp
        seq.append((st.sec * 1_000_000_000 + st.nanosec) // 2_000_000)
    missing = (seq[-1] + 1) - len(set(seq))          # of 0 .. last: none may be missing
    return (t_kill - msgs[-1][0]) * 1e-9, missing, len(msgs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--period", type=float, default=0.5, help="chunk_period_s of the chunked writer")
    ap.add_argument("--seed", type=int, default=29)
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "bag_kill_tail.txt"))
    a = ap.parse_args()
    rng = random.Random(a.seed)
    lines = [f"bag tail lost per SIGKILL: {a.trials} trials each, 500 Hz RigMeasurement, kill 1-3 s in"]
    res: dict = {"chunked": [], "baseline": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.trials):
            delay = rng.uniform(1.0, 3.0)
            for kind, period, fsync in (("chunked", a.period, True), ("baseline", 0.0, False)):
                lost, missing, n = trial(Path(tmp), f"{kind}{i}", period, fsync, delay)
                res[kind].append((lost, missing))
                lines.append(f"trial {i:2d} {kind:8s} kill at {delay:.2f} s: {n:5d} messages kept, "
                             f"tail lost {lost * 1e3:7.1f} ms, missing before it {missing}")
                print(lines[-1], flush=True)
    for kind, r in res.items():
        tails = [x for x, _ in r]
        lines.append(f"{kind:8s}: max tail lost {max(tails):.3f} s, median {statistics.median(tails):.3f} s, "
                     f"messages missing before the tail {sum(m for _, m in r)}")
    ratio = max(x for x, _ in res["baseline"]) / max(max(x for x, _ in res["chunked"]), 1e-9)
    lines.append(f"baseline / chunked max tail lost: {ratio:.1f}x (chunk_period_s {a.period})")
    lines.append(f"max_bag_tail_lost_s: {max(x for x, _ in res['chunked']):.3f}")
    lines.append(f"messages_lost_before_tail: {sum(m for _, m in res['chunked'])}")
    print("\n".join(lines[-5:]))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
