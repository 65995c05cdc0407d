"""The sim drops a real-time scheduling policy in lock-step (it runs as fast as it can,
and a busy SCHED_FIFO process would starve its core), and keeps it in real time."""
from __future__ import annotations

import os
import shutil
import sys

import pytest

from hasel_bringup.runner import rt_allowed

pytestmark = pytest.mark.skipif(not shutil.which("chrt") or not rt_allowed(5),
                                reason="needs chrt and the privilege for SCHED_FIFO")

SIM = os.path.join(os.path.dirname(sys.executable), "hasel_sim")


def _policies(pid):
    return {os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}


@pytest.mark.parametrize("rtf, expect", [(0.0, os.SCHED_OTHER), (1.0, os.SCHED_FIFO)])
def test_sim_scheduling_policy(launch, rtf, expect):
    proc = launch(exe=shutil.which("chrt"), name="sim", args=[
        "-f", "5", SIM, "--ros-args", "-p", f"real_time_factor:={rtf}",
        "-p", "startup_wait_s:=60.0"])
    proc.wait_for_line("hasel_sim READY", timeout=60)
    assert _policies(proc.pid) == {expect}
    dropped = "SCHED_FIFO/RR dropped" in proc.output()
    assert dropped == (expect == os.SCHED_OTHER), proc.output()
