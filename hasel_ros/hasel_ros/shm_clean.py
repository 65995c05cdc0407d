"""Stale Fast DDS shared-memory files, and their removal. Imports no rclpy.

Fast DDS 2.14 (the RMW of this workspace) keeps its shared-memory transport in
``/dev/shm``: a segment per participant (``fastrtps_<16 hex>``), a port segment per
receiving port (``fastrtps_port<N>``), their named mutexes (``sem.fastrtps_port<N>_mutex``)
and lock files (``..._el``). A process that is SIGKILLed leaves them behind. Measured here
(issue 27): after a day of tests and fault injection (every kill leaves a few; 475 files),
a new ``hasel_estimator`` hung for minutes inside ``rclpy`` node creation, in Fast DDS'
``SharedMemGlobal::open_port_internal`` (boost interprocess ``spin_wait``: opening a port
segment a killed process had left half made); its output stayed empty and the
controller waited in ``stale``. eProsima's own tool for this is ``fastdds shm clean``
(in ``fastddstools``, not installed here).

:func:`stale_files` lists the files no live process has open or mapped (every
``/proc/<pid>/maps`` and ``/proc/<pid>/fd`` of this user is read; if one of them cannot
be read, nothing is called stale, so a file in use is never listed; a port's mutex
``sem.fastrtps_port<N>_mutex``, which Fast DDS opens only while it locks, and a lock file
``..._el`` are stale only with their segment); :func:`clean`
removes them. Run it when no ROS process is starting (before a benchmark or a test
module): a participant between creating a file and mapping it would lose it.

    python -m hasel_ros.shm_clean          # list and remove
    python -m hasel_ros.shm_clean --dry-run
"""
from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

__all__ = ["clean", "in_use", "stale_files"]

SHM = Path("/dev/shm")
_NAME = re.compile(r"^(sem\.)?fastrtps_")


def in_use(proc: Path = Path("/proc"), shm: Path = SHM) -> set[str] | None:
    """Every path under ``shm`` a live process of this user maps or holds open; None when
    a process of this user could not be inspected (then nothing may be called stale)."""
    uid, used, prefix = os.getuid(), set(), f"{shm}/"
    for pid in proc.iterdir():
        if not pid.name.isdigit() or pid.name == "1":   # init (unreadable even to root
            continue                                   # in containers): no ROS there
        try:
            if pid.stat().st_uid != uid:
                continue
            maps = (pid / "maps").read_text()
            fds = []
            for fd in (pid / "fd").iterdir():
                try:
                    fds.append(os.readlink(fd))
                except FileNotFoundError:  # closed meanwhile (the listing's own fd, too)
                    pass
        except FileNotFoundError:      # the process ended meanwhile
            continue
        except OSError:                # PermissionError among them
            return None
        used.update(line.split(None, 5)[5].removesuffix(" (deleted)")
                    for line in maps.splitlines() if prefix in line
                    and len(line.split(None, 5)) == 6)
        used.update(f for f in fds if f.startswith(prefix))
    return used


def stale_files(shm: Path = SHM, proc: Path = Path("/proc")) -> list[Path]:
    """Fast DDS files in ``shm`` of this user that no live process uses."""
    if not shm.is_dir():
        return []
    used = in_use(proc, shm)
    if used is None:
        return []
    uid = os.getuid()
    out = []
    for f in sorted(shm.iterdir()):
        try:
            if (_NAME.match(f.name) and f.stat().st_uid == uid and str(f) not in used
                    and str(shm / _base(f.name)) not in used):
                out.append(f)
        except FileNotFoundError:
            continue
    return out


def _base(name: str) -> str:
    """The segment a companion file belongs to: ``sem.<segment>_mutex`` (a port's
    mutex, which Fast DDS does not keep open: only its segment's use tells) and
    ``<segment>_el`` (its lock file)."""
    if name.startswith("sem.") and name.endswith("_mutex"):
        return name[4:-6]
    return name[:-3] if name.endswith("_el") else name


def clean(shm: Path = SHM, proc: Path = Path("/proc")) -> int:
    """Remove the stale files; returns how many were removed."""
    n = 0
    for f in stale_files(shm, proc):
        try:
            f.unlink()
            n += 1
        except FileNotFoundError:
            pass
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dry-run", action="store_true", help="list, do not remove")
    args = ap.parse_args(argv)
    files = stale_files()
    if args.dry_run:
        print("\n".join(str(f) for f in files))
        print(f"{len(files)} stale Fast DDS file(s) in {SHM}")
        return 0
    print(f"removed {clean()} stale Fast DDS file(s) from {SHM}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
