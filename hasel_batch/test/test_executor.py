"""The executor: results in order, failures as outcomes, the inner-parallelism rule."""
import time

import pytest

from hasel_batch.executor import (
    ExecutorError,
    _cores,
    inner_workers_for,
    iter_tasks,
    map_tasks,
    open_client,
    plan_inner_workers,
)


@pytest.mark.parametrize("cores, workers, threads, cap, expected", [
    (2, 2, 1, 2, 1),     # this machine's LocalCluster default: one core per worker
    (2, 1, 1, 2, 2),     # one worker owns both cores
    (8, 2, 1, 2, 2),     # many cores per worker: the fits' own cap
    (8, 2, 4, 2, 1),     # 4 threads share 4 cores: one process each
    (16, 2, 2, 8, 4),
    (1, 4, 1, 2, 1),     # more workers than cores: never below 1
])
def test_inner_workers_rule(cores, workers, threads, cap, expected):
    assert inner_workers_for(cores, workers, threads, cap) == expected


def test_inner_workers_rule_rejects_nonsense():
    with pytest.raises(ExecutorError):
        inner_workers_for(2, 0, 1)


def _slow_square(x, inner_workers=1):
    time.sleep(0.3)
    if x == 3:
        raise ValueError("three is not allowed")
    return x * x, inner_workers


def test_map_tasks_orders_results_and_keeps_failures():
    seen = []
    out = map_tasks(_slow_square, range(6), n_workers=2, pass_inner_workers=True,
                    progress=lambda o, done, total: seen.append((o.index, done, total)))
    assert [o.index for o in out] == list(range(6))
    assert [o.ok for o in out] == [True, True, True, False, True, True]
    assert [o.value[0] for o in out if o.ok] == [0, 1, 4, 16, 25]
    assert out[3].error == "ValueError: three is not allowed" and "Traceback" in out[3].traceback
    assert sorted(i for i, _d, _t in seen) == list(range(6)) and seen[-1][1:] == (6, 6)
    # both Dask workers took tasks; 2 workers on this host share its cores
    assert len({o.worker for o in out}) == 2
    assert {o.inner_workers for o in out} == {inner_workers_for(_cores(), 2, 1)}
    assert all(o.value[1] == o.inner_workers for o in out if o.ok)
    assert all(o.wall_s >= 0.29 for o in out)


def test_plan_of_a_single_worker_and_pinned_inner_workers():
    with open_client(n_workers=1) as client:
        plan = plan_inner_workers(client)
        assert list(plan.values()) == [inner_workers_for(_cores(), 1, 1)]
        outs = list(iter_tasks(_slow_square, [1, 2], client=client, progress=False,
                               pass_inner_workers=True, inner_workers=1))
    assert sorted(o.value[0] for o in outs) == [1, 4]
    assert all(o.value[1] == 1 for o in outs)


def test_executor_argument_errors():
    with pytest.raises(ExecutorError):
        with open_client(scheduler="tcp://127.0.0.1:1", n_workers=2):
            pass
    with pytest.raises(ExecutorError):
        with open_client(n_workers=0):
            pass


def test_hasel_batch_imports_no_rclpy():
    """Pure Python: no module of hasel_batch pulls in rclpy or the ROS message packages."""
    import subprocess
    import sys

    code = ("import sys, importlib, pkgutil, hasel_batch\n"
            "for m in pkgutil.walk_packages(hasel_batch.__path__, 'hasel_batch.'):\n"
            "    importlib.import_module(m.name)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'hasel_interfaces', 'std_msgs'))\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
