"""A bag cut off by SIGKILL, a full disk or a random cut is read up to its last complete chunk.

* a writer process (``hasel_bringup.bag_writer.BagWriter``, as in the recorder) is SIGKILLed
  at random instants mid-stream: the bag it leaves has no footer and no metadata.yaml, holds
  every message from the first up to a point at most ``chunk_period_s`` (+ scheduling) before
  the kill, with no message missing before it (the recorder's bound, docs/graph.md);
* a complete bag cut at random bytes reads exactly the messages of the chunks that end before
  the cut, and says what was cut;
* a writer under a file-size limit (EFBIG, as a full disk) stops cleanly: the bag is cut back to
  its last complete chunk, is readable, and the failure names the errno.
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bag_cut_helpers import KILL_CHILD, MEAS, chunk_ends, write_recorder_bag

from hasel_identification import io
from hasel_identification.errors import CorruptDataError
from hasel_identification.io.bag import typestore
from hasel_identification.io.mcap_scan import scan_mcap

TESTS = str(Path(__file__).resolve().parent)
PERIOD_S = 0.2


def _dataset(n=1000, dt=2e-3):
    from hasel_identification import Dataset

    t = np.arange(n) * dt
    return Dataset(t_s=t, voltage_v=100.0 + 10.0 * np.arange(n), tip_m=1e-6 * np.arange(n), name="d")


def _stamps(mcap_file):
    """``(header stamps in ns, log times in ns)`` of the measurements a (cut) file holds."""
    scan = scan_mcap(mcap_file, topics=[MEAS])
    store = typestore()
    msgs = [m for cid, ms in scan.messages.items() for m in ms]
    stamps = []
    for _log, raw in msgs:
        st = store.deserialize_cdr(raw, "hasel_interfaces/msg/RigMeasurement").header.stamp
        stamps.append(st.sec * 1_000_000_000 + st.nanosec)
    return np.array(stamps), np.array([m[0] for m in msgs]), scan


def test_sigkill_mid_stream_loses_at_most_the_chunk_period(tmp_path):
    rng = random.Random(29)
    losses = []
    for trial in range(2):
        bag = tmp_path / f"killed{trial}"
        code = KILL_CHILD.format(tests=TESTS, path=str(bag), period=PERIOD_S)
        env = dict(os.environ)
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "WRITING"
            time.sleep(0.6 + rng.uniform(0.0, 0.5))            # a random instant mid-stream
            t_kill = time.time_ns()
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert not (bag / "metadata.yaml").exists()
        stamps, logs, scan = _stamps(next(bag.glob("*.mcap")))
        assert not scan.complete and scan.cut
        seq = stamps // 2_000_000
        assert seq.size > 0 and list(seq) == list(range(seq.size)), "a message missing before the cut"
        lost_s = (t_kill - int(logs[-1])) * 1e-9
        losses.append(lost_s)
        # the bound: one chunk period, plus the writer thread's and the kill's scheduling
        assert 0.0 <= lost_s <= PERIOD_S + 0.5, f"tail lost {lost_s:.3f} s with chunk_period_s {PERIOD_S}"
        ds = io.read_bag(bag)
        assert ds.n_samples == seq.size
        assert any("bag cut" in a and "no metadata.yaml" in a for a in ds.meta["assumed"])
        assert io.cut_text(ds)
    print(f"tail lost per SIGKILL (chunk_period_s {PERIOD_S}): "
          + ", ".join(f"{x * 1e3:.0f} ms" for x in losses))


def test_cut_at_random_bytes_reads_every_complete_chunk(tmp_path):
    ds = _dataset()
    bag = write_recorder_bag(tmp_path / "full", ds, chunk_samples=100)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    ends = chunk_ends(mcap)
    assert len(ends) == 10 and ends[-1][1] == ds.n_samples
    full = io.read_bag(bag)
    assert full.meta["cut"] == [] and full.n_samples == ds.n_samples
    rng = np.random.default_rng(7)
    first_chunk = ends[0][0] - 200
    cuts = sorted(set(rng.integers(first_chunk, len(data) - 1, size=12).tolist()) | {ends[3][0]})
    for at in cuts:
        cut = tmp_path / f"cut{at}"
        cut.mkdir()
        (cut / f"cut{at}.mcap").write_bytes(data[:at])
        expected = max([n for end, n in ends if end <= at], default=0)
        if expected < 2:
            with pytest.raises(CorruptDataError, match="cut off before a complete chunk"):
                io.read_bag(cut)
            continue
        got = io.read_bag(cut)
        assert got.n_samples == expected, (at, got.n_samples, expected)
        np.testing.assert_array_equal(got.voltage_v, ds.voltage_v[:expected])
        text = io.cut_text(got)
        assert "bag cut" in text and ("not read" in text or "summary" in text)
        if at > ends[-1][0]:
            assert expected == ds.n_samples        # a cut in the index/summary loses nothing
        shutil.rmtree(cut)


def test_a_file_size_limit_stops_the_writer_and_keeps_the_bag_readable(tmp_path):
    bag = tmp_path / "full_disk"
    code = f"""
import resource, sys, time
sys.path.insert(0, {TESTS!r})
resource.setrlimit(resource.RLIMIT_FSIZE, (30000, 30000))
from hasel_bringup.bag_writer import BagWriter
from bag_cut_helpers import MEAS, MEAS_TYPE, measurement_cdr
errors = []
w = BagWriter({str(bag)!r}, {{MEAS: MEAS_TYPE}}, chunk_period_s=0.0, fsync=False, on_error=errors.append)
for k in range(3000):
    w.put(MEAS, k, measurement_cdr(w.typestore, k * 2_000_000, 1e-6 * k, 100.0))
    if k % 50 == 49:
        w.flush()
counts = w.close()
print("ERRORS", errors)
print("WRITTEN", counts[MEAS], "DROPPED", w.dropped, "KEPT", w.bytes_kept)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr            # SIGXFSZ ignored: no crash
    assert "EFBIG" in out.stdout and "writing stopped" in out.stdout, out.stdout
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("WRITTEN")).split()
    written, dropped, kept = int(line[1]), int(line[3]), int(line[5])
    assert written > 0 and dropped > 0 and written + dropped == 3000
    assert written % 50 == 0                           # whole chunks only
    assert not (bag / "metadata.yaml").exists()
    mcap = next(bag.glob("*.mcap"))
    assert mcap.stat().st_size == kept <= 30000       # cut back to the last complete chunk
    ds = io.read_bag(bag)
    assert ds.n_samples == written
    np.testing.assert_allclose(ds.tip_m, 1e-6 * np.arange(written))


def test_a_flipped_byte_anywhere_gives_an_error_or_the_same_record(tmp_path):
    """Never a silently different record: any one damaged byte of a recorder bag is refused
    (a DataError naming the file) or changes nothing that is read (an index, the summary)."""
    from hasel_identification.errors import DataError

    ds = _dataset(n=600)
    bag = write_recorder_bag(tmp_path / "orig", ds, chunk_samples=100)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    ref = io.read_bag(bag)
    rng = np.random.default_rng(11)
    refused = same = 0
    for at in rng.integers(8, len(data), size=30).tolist():
        raw = bytearray(data)
        raw[at] ^= 0x5A
        mcap.write_bytes(bytes(raw))
        try:
            got = io.read_bag(bag)
        except DataError as exc:
            assert str(mcap) in str(exc) or str(bag) in str(exc), exc
            refused += 1
            continue
        np.testing.assert_array_equal(got.t_s, ref.t_s, err_msg=f"byte {at}")
        np.testing.assert_array_equal(got.voltage_v, ref.voltage_v, err_msg=f"byte {at}")
        np.testing.assert_array_equal(got.tip_m, ref.tip_m, err_msg=f"byte {at}")
        same += 1
    mcap.write_bytes(data)
    assert refused >= 15, (refused, same)        # most bytes are chunk data, all CRC-checked
