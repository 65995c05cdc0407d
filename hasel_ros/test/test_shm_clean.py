"""Stale Fast DDS shared-memory files: found and removed only when nothing uses them."""
import mmap
import subprocess
import sys

from hasel_ros.shm_clean import clean, in_use, stale_files


def _make(shm, name, size=4096):
    p = shm / name
    p.write_bytes(b"\0" * size)
    return p


def test_a_file_a_live_process_maps_or_holds_is_kept_and_an_orphan_removed(tmp_path):
    shm = tmp_path / "shm"
    shm.mkdir()
    orphan = _make(shm, "fastrtps_port7411")
    orphan_sem = _make(shm, "sem.fastrtps_port7411_mutex")
    mapped = _make(shm, "fastrtps_port7413")
    held = _make(shm, "fastrtps_0123456789abcdef_el")
    # the mutex of a port in use: not open now (Fast DDS opens it only to lock) -> kept
    live_sem = _make(shm, "sem.fastrtps_port7413_mutex")
    other = _make(shm, "lttng-ust-wait-6")            # not Fast DDS: never touched
    # a live child maps one file and holds the other open
    child = subprocess.Popen([sys.executable, "-c", (
        "import mmap, sys, time\n"
        f"f = open({str(mapped)!r}, 'r+b'); m = mmap.mmap(f.fileno(), 4096)\n"
        f"g = open({str(held)!r}, 'rb')\n"
        "print('ready', flush=True); time.sleep(60)")], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        used = in_use(shm=shm)
        assert used is not None and str(mapped) in used and str(held) in used
        assert set(stale_files(shm)) == {orphan, orphan_sem}
        assert clean(shm) == 2
        assert mapped.exists() and held.exists() and other.exists() and live_sem.exists()
        assert not orphan.exists() and not orphan_sem.exists()
    finally:
        child.kill()
        child.wait()
    # the process is gone: its files are stale now
    assert set(stale_files(shm)) == {mapped, held, live_sem}


def test_this_process_own_mapping_counts_as_in_use(tmp_path):
    p = _make(tmp_path, "fastrtps_port9999")
    with open(p, "r+b") as f, mmap.mmap(f.fileno(), 4096):
        assert p not in stale_files(tmp_path)
    assert stale_files(tmp_path) == [p]


def test_an_uninspectable_process_makes_nothing_stale(tmp_path):
    _make(tmp_path, "fastrtps_port1234")
    proc = tmp_path / "proc"
    (proc / "4242" / "fd").mkdir(parents=True)         # a process of this user ...
    (proc / "4242" / "maps").mkdir()                   # ... whose maps cannot be read
    assert in_use(proc, tmp_path) is None
    assert stale_files(tmp_path, proc) == []
    assert clean(tmp_path, proc) == 0
