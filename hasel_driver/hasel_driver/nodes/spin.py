"""How every node of the graph spins: one executor choice, one clean way out.

The executor is chosen by the environment variable ``HASEL_EXECUTOR``
(a graph YAML sets it in its ``env:`` section; ``hasel_run --env`` or the
shell for a node started alone):

* ``events`` (default): ``rclpy.experimental.EventsExecutor``, a C++ event
  queue; a callback costs several times less than under the wait-set
  executors, which is what lets four Python processes keep the graph's rates
  on two cores (docs/graph.md, "Latency").
* ``single``: ``rclpy.executors.SingleThreadedExecutor`` (the fallback, also
  taken when this rclpy has no EventsExecutor).

Both run timers (ROS, steady and sim time under ``use_sim_time``), services,
parameter services and on-set callbacks, raw subscriptions and subscription
event callbacks. The EventsExecutor does **not** accept coroutine
(``async``) callbacks, so no node uses them.

:func:`spin` runs ``spin_once`` until the context is shut down. Measured
here: ``EventsExecutor.spin()`` does not return on SIGINT or SIGTERM (it keeps
running), while ``spin_once`` raises ``KeyboardInterrupt`` on SIGINT and
``ExternalShutdownException`` on SIGTERM, exactly as ``rclpy.spin`` does with
the wait-set executors; each node's ``main`` handles those two as before.
"""
from __future__ import annotations

import os
import sys

from rclpy.executors import SingleThreadedExecutor

#: environment variable selecting the executor
EXECUTOR_ENV = "HASEL_EXECUTOR"
#: accepted values, the default first
EXECUTOR_KINDS = ("events", "single")

#: spin_once timeout of :func:`spin`, s (how often the context is checked when idle)
IDLE_CHECK_S = 0.1


def executor_kind(kind: str | None = None) -> str:
    """The executor kind: ``kind``, else ``$HASEL_EXECUTOR``, else ``events``.

    Raises
    ------
    ValueError
        For a value not in :data:`EXECUTOR_KINDS`.
    """
    value = (kind or os.environ.get(EXECUTOR_ENV, "") or EXECUTOR_KINDS[0]).strip().lower()
    if value not in EXECUTOR_KINDS:
        raise ValueError(f"{EXECUTOR_ENV} must be one of {', '.join(EXECUTOR_KINDS)}, "
                         f"got {value!r}")
    return value


def make_executor(context, kind: str | None = None):
    """An executor of the chosen kind (:func:`executor_kind`) on ``context``.

    ``events`` falls back to the SingleThreadedExecutor (with a note on stderr)
    when this rclpy has no ``rclpy.experimental.EventsExecutor``.
    """
    if executor_kind(kind) == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError as exc:
            print(f"{EXECUTOR_ENV}=events: no EventsExecutor in this rclpy ({exc}); "
                  "using the SingleThreadedExecutor", file=sys.stderr, flush=True)
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def executor_name(executor) -> str:
    """``events`` or ``single`` (or the class name) for log lines."""
    name = type(executor).__name__
    return {"EventsExecutor": "events", "SingleThreadedExecutor": "single"}.get(name, name)


def spin(executor, context, stop=None) -> None:
    """Run ``executor`` until ``context`` is shut down (or ``stop``, a
    ``threading.Event``, is set).

    Raises ``KeyboardInterrupt`` (SIGINT) or
    ``rclpy.executors.ExternalShutdownException`` (SIGTERM, context shut down
    elsewhere) like ``rclpy.spin``, and whatever a callback raises.
    """
    while context.ok() and not (stop is not None and stop.is_set()):
        executor.spin_once(timeout_sec=IDLE_CHECK_S)
