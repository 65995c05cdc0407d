"""Run independent tasks on Dask: a LocalCluster by default, an existing cluster by address.

>>> from hasel_batch.executor import map_tasks
>>> outcomes = map_tasks(pow, [(2, 3), (3, 2)], n_workers=2, star=True)
>>> [o.value for o in outcomes]
[8, 9]

Every task runs as one Dask future; a task that raises does not stop the
others: its :class:`TaskOutcome` holds the error (type, message, traceback).
:func:`iter_tasks` yields outcomes as they finish, :func:`map_tasks` returns
them in the order of the items.

Inner parallelism (docs/batch.md): a task may itself use worker processes
(the fits of hasel_identification and hasel_diagnosis use up to 2). Each task
receives ``inner_workers``, decided per Dask worker as

    inner = max(1, min(cap, (cores of its host // Dask workers on that host) // threads of the worker))

so that the tasks running at once on a host never ask for more processes than
it has cores, and 1 where the worker process is daemonic (it cannot start
children).
"""
from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, cast

INNER_CAP = 2   # the fits' own default (2 processes)


class ExecutorError(Exception):
    """The executor cannot run as asked (bad address, no workers, bad arguments)."""


@dataclasses.dataclass
class TaskOutcome:
    """What one task gave.

    Attributes
    ----------
    index : int
        Position of the item in the input.
    ok : bool
        False when the task raised (or its worker died).
    value : object
        The task's return value (None when it failed).
    error : str
        ``"ExceptionType: message"`` when it failed, else "".
    error_type : str
        The exception's class name ("" when ok).
    traceback : str
        Formatted traceback of the failure ("" when ok).
    wall_s : float
        Wall time of the task on its worker, s (NaN when the worker died).
    worker : str
        Address of the Dask worker that ran it.
    inner_workers : int
        Inner worker processes the task was allowed.
    """

    index: int
    ok: bool
    value: Any = None
    error: str = ""
    error_type: str = ""
    traceback: str = ""
    wall_s: float = float("nan")
    worker: str = ""
    inner_workers: int = 1


def inner_workers_for(cores: int, workers_on_host: int, threads_per_worker: int,
                      cap: int = INNER_CAP) -> int:
    """The inner parallelism rule: cores per Dask worker, shared by its threads, at most ``cap``."""
    if cores < 1 or workers_on_host < 1 or threads_per_worker < 1 or cap < 1:
        raise ExecutorError(f"inner_workers_for needs positive counts, got cores={cores}, "
                            f"workers_on_host={workers_on_host}, threads={threads_per_worker}, cap={cap}")
    return max(1, min(cap, (cores // workers_on_host) // threads_per_worker))


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _worker_facts() -> dict:
    """Run on every worker (client.run): its host's cores and whether it may fork children."""
    return {"cores": _cores(), "daemon": bool(multiprocessing.current_process().daemon)}


def plan_inner_workers(client, cap: int = INNER_CAP) -> dict:
    """Inner workers allowed on each Dask worker of ``client``'s cluster, by worker address."""
    info = client.scheduler_info(n_workers=-1) if _takes_n_workers(client) else client.scheduler_info()
    workers = info.get("workers", {})
    if not workers:
        return {}
    facts = client.run(_worker_facts)
    per_host: dict[str, int] = {}
    for addr, w in workers.items():
        per_host[w.get("host", addr)] = per_host.get(w.get("host", addr), 0) + 1
    plan = {}
    for addr, w in workers.items():
        f = facts.get(addr, {"cores": 1, "daemon": True})
        n = inner_workers_for(f["cores"], per_host[w.get("host", addr)], int(w.get("nthreads", 1)), cap)
        plan[addr] = 1 if f["daemon"] else n
    return plan


def _takes_n_workers(client) -> bool:
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False


def _run_one(fn, item, index, star, plan, pass_inner, default_inner):
    """The task as it runs on a worker: times it and captures any exception."""
    try:
        from distributed import get_worker

        addr = get_worker().address
    except (ImportError, ValueError):
        addr = ""
    inner = plan.get(addr, default_inner)
    if multiprocessing.current_process().daemon:
        inner = 1
    t0 = time.perf_counter()
    try:
        kwargs = {"inner_workers": inner} if pass_inner else {}
        value = fn(*item, **kwargs) if star else fn(item, **kwargs)
        return TaskOutcome(index, True, value, wall_s=time.perf_counter() - t0, worker=addr,
                           inner_workers=inner)
    except Exception as exc:  # a failing task is a result, not the end of the batch
        return TaskOutcome(index, False, None, f"{type(exc).__name__}: {exc}", type(exc).__name__,
                           traceback.format_exc(), time.perf_counter() - t0, addr, inner)


@contextlib.contextmanager
def open_client(scheduler: str | None = None, n_workers: int | None = None,
                threads_per_worker: int = 1, quiet: bool = True):
    """A ``distributed.Client``: on ``scheduler`` (tcp://HOST:PORT) or on a new LocalCluster.

    The LocalCluster has ``n_workers`` processes (default: the cores of this
    machine) of ``threads_per_worker`` threads, non-daemonic so that tasks may
    start their own worker processes; it and its HTTP status server (a random
    port) listen on 127.0.0.1 only.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if n_workers is not None:
            raise ExecutorError("n_workers is for the LocalCluster; an existing cluster (scheduler="
                                f"{scheduler!r}) has the workers it has")
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}; give "
                                "tcp://HOST:PORT of a running `dask scheduler`") from exc
        try:
            yield client
        finally:
            client.close()
        return
    n = _cores() if n_workers is None else int(n_workers)
    if n < 1 or threads_per_worker < 1:
        raise ExecutorError(f"n_workers and threads_per_worker must be >= 1, got {n}, {threads_per_worker}")
    with dask.config.set({"distributed.worker.daemon": False,
                          "distributed.logging.distributed": "error" if quiet else "info"}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=threads_per_worker, processes=True,
                               dashboard_address="127.0.0.1:0", host="127.0.0.1",
                               silence_logs=40 if quiet else 20)
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


def iter_tasks(fn: Callable, items: Sequence, scheduler: str | None = None, n_workers: int | None = None,
               progress: bool | Callable[[TaskOutcome, int, int], None] = True, star: bool = False,
               pass_inner_workers: bool = False, client=None, threads_per_worker: int = 1,
               inner_cap: int = INNER_CAP, labels: Sequence[str] | None = None,
               inner_workers: int | None = None) -> Iterator[TaskOutcome]:
    """Run ``fn(item)`` for every item on Dask and yield each :class:`TaskOutcome` as it finishes.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function.
    items : sequence
        One task per item (``fn(*item)`` with ``star=True``).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of an existing Dask scheduler; default a LocalCluster.
    n_workers : int, optional
        Worker processes of the LocalCluster (default: the machine's cores).
    progress : bool or callable
        True: a tqdm bar on stderr; a callable gets ``(outcome, done, total)``; False: silent.
    pass_inner_workers : bool
        Call ``fn(..., inner_workers=k)`` with the inner parallelism rule's k.
    client : distributed.Client, optional
        Use this client (``scheduler``/``n_workers`` then must be None).
    labels : sequence of str, optional
        Dask keys' prefixes (e.g. record names), for the dashboard.
    inner_workers : int, optional
        Pin the inner workers of every task (default: the rule, per Dask worker).
    """
    items = list(items)
    if not items:
        return
    if client is not None and (scheduler is not None or n_workers is not None):
        raise ExecutorError("give either client or scheduler/n_workers, not both")
    ctx = contextlib.nullcontext(client) if client is not None else open_client(
        scheduler, n_workers, threads_per_worker)
    with ctx as c:
        plan = plan_inner_workers(c, inner_cap)
        if inner_workers is not None:
            if inner_workers < 1:
                raise ExecutorError(f"inner_workers must be >= 1, got {inner_workers}")
            plan = {addr: int(inner_workers) for addr in plan}
        default_inner = min(plan.values()) if plan else (inner_workers or 1)
        bar = None
        if progress is True:
            from tqdm import tqdm

            bar = tqdm(total=len(items), unit="task", file=sys.stderr, dynamic_ncols=True)
        from distributed import as_completed

        futures, where = [], {}
        for i, item in enumerate(items):
            key = f"{(labels[i] if labels else getattr(fn, '__name__', 'task'))}-{i}"
            f = c.submit(_run_one, fn, item, i, star, plan, pass_inner_workers, default_inner,
                         key=key, pure=False)
            futures.append(f)
            where[f.key] = i
        done = 0
        try:
            for fut in as_completed(futures):
                i = where[fut.key]
                try:
                    out = fut.result()
                except Exception as exc:  # the worker died (KilledWorker) or the result did not arrive
                    out = TaskOutcome(i, False, None, f"{type(exc).__name__}: {exc}", type(exc).__name__,
                                      traceback.format_exc())
                fut.release()
                done += 1
                if bar is not None:
                    bar.update(1)
                    if not out.ok:
                        bar.write(f"task {i} failed: {out.error}")
                elif callable(progress):
                    progress(out, done, len(items))
                yield out
        finally:
            if bar is not None:
                bar.close()
            for f in futures:
                f.cancel()


def map_tasks(fn: Callable, items: Iterable, scheduler: str | None = None, n_workers: int | None = None,
              progress: bool | Callable = True, **kwargs) -> list[TaskOutcome]:
    """:func:`iter_tasks`, collected in the order of ``items``."""
    items = list(items)
    out: list[TaskOutcome | None] = [None] * len(items)
    for o in iter_tasks(fn, items, scheduler=scheduler, n_workers=n_workers, progress=progress, **kwargs):
        out[o.index] = o
    return cast(list[TaskOutcome], out)     # iter_tasks yields one outcome per item
