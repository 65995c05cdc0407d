"""The multi-machine path on one machine: a Dask scheduler and two workers started as separate
processes on loopback (127.0.0.1), the batch connected to them by address."""
import json
import os
import subprocess
import sys
import time

import psutil
import pytest
from test_batch_local import SETTINGS, check_table

from hasel_batch.batch import run_batch
from hasel_batch.executor import map_tasks

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def _spawn(args, log):
    # the scheduler and workers need the client's environment (dask's rule): here also this
    # folder, whose test functions the tasks run
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, PYTHONPATH=path, DASK_DISTRIBUTED__LOGGING__DISTRIBUTED="warning")
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT, env=env)


@pytest.fixture
def loopback_cluster(tmp_path):
    """tcp://127.0.0.1:<port> of a `dask scheduler` with two `dask worker` processes."""
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = [_spawn(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                     "--scheduler-file", str(sched_file)], log)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f"the scheduler did not start: {(tmp_path / 'cluster.log').read_text()}")
            time.sleep(0.2)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            procs.append(_spawn(["distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                                 "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                                 "--dashboard-address", "127.0.0.1:0",
                                 "--name", f"w{i}", "--local-directory", str(tmp_path / f"w{i}")], log))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=90)
        # every socket the cluster listens on is on loopback
        listening = []
        for p in procs:
            proc = psutil.Process(p.pid)
            for q in [proc, *proc.children(recursive=True)]:
                listening += [c.laddr.ip for c in q.net_connections(kind="inet")
                              if c.status == psutil.CONN_LISTEN]
        assert len(listening) >= 3 and set(listening) == {"127.0.0.1"}, listening
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def _pid(_x, inner_workers=1):
    time.sleep(0.3)
    return os.getpid(), inner_workers


def test_batch_through_a_scheduler_on_loopback(loopback_cluster, archive, tmp_path):
    outs = map_tasks(_pid, range(4), scheduler=loopback_cluster, progress=False, pass_inner_workers=True)
    assert all(o.ok for o in outs), outs[0].error
    pids = {o.value[0] for o in outs}
    assert len(pids) == 2 and os.getpid() not in pids          # two worker processes, not this one
    assert all(o.worker.startswith("tcp://127.0.0.1:") for o in outs)
    # `dask worker` processes are daemonic (nanny): the tasks get no inner processes
    assert {o.value[1] for o in outs} == {1}

    root, truths = archive
    out = tmp_path / "out"
    rows = run_batch(root, out, SETTINGS, scheduler=loopback_cluster, progress=False)
    check_table(rows, truths, out)
    again = run_batch(root, out, SETTINGS, scheduler=loopback_cluster, progress=False)
    assert all(r["reused"] for r in again if r["status"] != "duplicate")
