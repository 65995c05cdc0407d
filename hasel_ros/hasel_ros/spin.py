"""How every node of the graph starts and spins: one executor choice, one clean way out,
one ``main()`` shape (:func:`run`).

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

:func:`spin` first moves every object alive after start-up (modules, the
model, the node) out of the garbage collector's generations (``gc.freeze``),
so the periodic full collections -- measured 30-45 ms in the sim, a stall of
tens of sensor ticks -- scan only what was created since.

It then runs ``spin_once`` until a stop is requested or the context is shut
down (measured here: ``EventsExecutor.spin()`` does not return on SIGINT or
SIGTERM).

Shutdown: :func:`make_executor` installs one SIGINT/SIGTERM handler for
both executors (the EventsExecutor replaces rclpy's own handlers with its
own). The handler does **not** shut the context down: it sets
:data:`stop_requested`, and :func:`spin` returns within :data:`IDLE_CHECK_S`,
between two callbacks. The context stays valid until the node's ``main``
(:func:`run`) has finished: a node can still publish on the way out (the
controller's last 0 V command) and no callback ever runs on an invalidated
context. The old handler shut the context down at once, while a timer
callback of the EventsExecutor could be about to publish: the
``[FATAL] ... publisher's context is invalid`` tracebacks of issue 19 on
Ctrl-C (tests/test_graph_controller_node.py now checks a SIGINT ends the
controller, 500 commands a second, without any traceback).

A loop that does not use :func:`spin` and only watches ``rclpy.ok()`` still
stops: the handler also arms a fallback that shuts the context down after
:data:`FORCED_SHUTDOWN_S`; :func:`run` cancels it once spinning has stopped.

Repeated signals (issue 27). ``ros2 launch`` sends each process a SIGINT of
its own after the terminal's (launch/actions/execute_local.py, jazzy: SIGINT,
then SIGTERM after ``sigterm_timeout`` = 5 s, then SIGKILL after a further
``sigkill_timeout`` = 5 s). The old handler shut the context down on that
second signal, while the node was on its way out: the controller's final 0 V
command then failed with ``[FATAL] ... publisher's context is invalid`` and
exit code 1 in 9 of 20 launches. Now a repeated **SIGINT** while stopping is
ignored (:data:`signals_received` counts it), so the node's ``on_exit`` always
runs on a valid context. The way out stays bounded: a **SIGTERM** while
stopping (launch's escalation, 5 s after its SIGINT, or a user's ``kill``) or a
SIGINT beyond :data:`TOLERATED_SIGINTS` (a user pressing Ctrl-C again and
again) shuts the context down at once, as before; SIGKILL needs nothing from
the process. A node's exit takes well under a second (the controller's 0 V and
its acknowledgement, at most 0.5 s; the driver's ``exit_hold_s``, 0.2 s), far
inside launch's 5 s.
"""
from __future__ import annotations

import gc
import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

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
    when this rclpy has no ``rclpy.experimental.EventsExecutor``. Called from
    the main thread, it also installs the shutdown handler (module docstring).
    """
    executor = None
    if executor_kind(kind) == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError as exc:
            print(f"{EXECUTOR_ENV}=events: no EventsExecutor in this rclpy ({exc}); "
                  "using the SingleThreadedExecutor", file=sys.stderr, flush=True)
        else:
            executor = EventsExecutor(context=context)
    if executor is None:
        executor = SingleThreadedExecutor(context=context)
    install_shutdown_handler(context)
    return executor


#: the signal that asked this process to stop (None: none yet)
stop_signal = None
#: set by the SIGINT/SIGTERM handler: :func:`spin` returns
stop_requested = threading.Event()
#: after a signal, the context is shut down this long later unless :func:`run` (or
#: :func:`cancel_forced_shutdown`) says the node has stopped spinning, s
FORCED_SHUTDOWN_S = 2.0
_forced = None   # the pending fallback shutdown (threading.Timer)
#: SIGINTs a stopping process takes without shutting its context down at once: the
#: terminal's and ``ros2 launch``'s own (module docstring)
TOLERATED_SIGINTS = 2
#: signals received so far, by number
signals_received: dict[int, int] = {}


def cancel_forced_shutdown() -> None:
    """The node has left its spin loop and shuts down by itself: drop the fallback."""
    global _forced
    if _forced is not None:
        _forced.cancel()
        _forced = None


def install_shutdown_handler(context) -> bool:
    """On SIGINT/SIGTERM ask :func:`spin` to return (module docstring); only from
    the main thread; returns whether it was installed."""
    if threading.current_thread() is not threading.main_thread():
        return False

    def handler(signum, _frame):
        global stop_signal, _forced
        signals_received[signum] = signals_received.get(signum, 0) + 1
        if stop_requested.is_set():
            if must_force(signum):           # launch's SIGTERM, or Ctrl-C again and again
                context.try_shutdown()
            return                           # ros2 launch's own SIGINT: already stopping
        stop_signal = signum
        stop_requested.set()
        _forced = threading.Timer(FORCED_SHUTDOWN_S, context.try_shutdown)
        _forced.daemon = True
        _forced.start()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
    return True


def must_force(signum: int) -> bool:
    """Whether a signal received while stopping shuts the context down at once: a
    SIGTERM, or a SIGINT beyond :data:`TOLERATED_SIGINTS` (module docstring)."""
    if signum != signal.SIGINT:
        return True
    return signals_received.get(signal.SIGINT, 0) > TOLERATED_SIGINTS


def start_node(factory, tag: str):
    """Build the node (``factory()``) and an executor for it; the start-up of a
    node's ``main`` after ``rclpy.init``.

    Returns ``(node, executor)`` with the node added (or, if it has them, the
    nodes of its ``executor_nodes`` instead: a node whose fast callbacks live on
    a companion, :mod:`hasel_ros.companion`), or ``(None, None)`` after
    printing ``<tag>: cannot start: ...`` on stderr and shutting rclpy down
    (bad parameters, or a bad ``HASEL_EXECUTOR``).
    """
    try:
        node = factory()
    except Exception as exc:
        print(f"{tag}: cannot start: {type(exc).__name__}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return None, None
    try:
        executor = make_executor(node.context)
    except ValueError as exc:   # a bad HASEL_EXECUTOR
        print(f"{tag}: cannot start: {exc}", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return None, None
    for spun in getattr(node, "executor_nodes", (node,)):
        executor.add_node(spun)
    return node, executor


def executor_name(executor) -> str:
    """``events`` or ``single`` (or the class name) for log lines."""
    name = type(executor).__name__
    return {"EventsExecutor": "events", "SingleThreadedExecutor": "single"}.get(name, name)


def freeze_startup_objects() -> None:
    """Collect once, then exclude every surviving object from later collections."""
    gc.collect()
    gc.freeze()


def spin(executor, context, stop=None) -> None:
    """Run ``executor`` until a stop is requested (:data:`stop_requested`, set on
    SIGINT/SIGTERM), ``stop`` (a ``threading.Event``) is set, or ``context`` is
    shut down.

    Returns also when a shut-down context made the executor or a callback fail
    (a half-converted message); raises ``KeyboardInterrupt`` /
    ``ExternalShutdownException`` where rclpy's own handlers still act, and
    whatever a callback raises while the context is valid.
    """
    freeze_startup_objects()
    while (context.ok() and not stop_requested.is_set()
           and not (stop is not None and stop.is_set())):
        try:
            executor.spin_once(timeout_sec=IDLE_CHECK_S)
        except Exception:
            if context.ok():
                raise
            return   # the requested stop raced a callback: a clean exit


def run(factory, tag: str, args=None, *, spin_with=None) -> int:
    """The whole ``main()`` of a node: init, build (:func:`start_node`), print
    ``<tag> READY``, spin until stopped, finish, shut down; returns the exit code.

    Hooks, each optional: the node's ``on_start()`` runs before ``READY`` (a
    background thread to start); ``spin_with(node, executor)`` replaces :func:`spin`
    (the lock-step sim drives its own loop); the node's ``on_exit()`` runs after
    spinning and before the node is destroyed (final counts, a last command, a
    bag to close) and may return a non-zero exit code. Exit codes: 0 after a
    requested stop, 1 when the node cannot start or a callback fails while the
    context is valid, ``SystemExit``'s code, or ``on_exit``'s.
    """
    rclpy.init(args=args)
    node, executor = start_node(factory, tag)
    if node is None:
        return 1
    node.get_logger().info(f"executor: {executor_name(executor)}")
    rc = 0
    try:
        on_start = getattr(node, "on_start", None)
        if on_start is not None:
            on_start()
        print(f"{tag} READY", flush=True)
        if spin_with is not None:
            spin_with(node, executor)
        else:
            spin(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        rc = int(exc.code or 0)
    except Exception as exc:
        if node.context.ok():
            print(f"{tag}: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            rc = 1
        # else: the executor raced the requested shutdown: a clean exit
    finally:
        cancel_forced_shutdown()
        on_exit = getattr(node, "on_exit", None)
        if on_exit is not None:
            try:
                rc = on_exit() or rc
            except Exception as exc:
                print(f"{tag}: on exit: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                rc = rc or 1
        try:
            executor.shutdown(timeout_sec=0.1)
            node.destroy_node()
        except Exception:
            pass   # the context is gone already: nothing left to release
        rclpy.try_shutdown()
        install_exit_handler()
    return rc


def install_exit_handler() -> bool:
    """After the node is gone, until the process has exited: SIGINT ignored, SIGTERM
    the system default (the process ends at once). rclpy's shutdown puts the handlers
    of before ``rclpy.init`` back (Python's KeyboardInterrupt), and the interpreter's
    finalisation resets every Python-level handler to the default, so launch's second
    SIGINT arriving then (measured: in 10 of 20 double-SIGINT stops, the process
    killed by it, exit -2, after a clean on_exit) ended a clean exit. An ignored
    disposition survives the finalisation; SIGTERM and SIGKILL remain the bounded
    way out. Only from the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return True


def spin_in_thread(node, stop: threading.Event, name: str = "background"):
    """Spin ``node`` with its own SingleThreadedExecutor in a daemon thread until
    ``stop`` is set or a stop is requested; returns ``(thread, executor)``.

    A callback that raises is logged on the node (error, with the exception) and
    the thread spins on: a service that meets a bug answers the next call instead
    of leaving the process without its background callbacks.
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)

    def loop():
        while node.context.ok() and not stop.is_set() and not stop_requested.is_set():
            try:
                spin(executor, node.context, stop)
            except Exception as exc:
                node.get_logger().error(f"{name} thread: callback failed: "
                                        f"{type(exc).__name__}: {exc}")
    thread = threading.Thread(target=loop, name=name, daemon=True)
    thread.start()
    return thread, executor
