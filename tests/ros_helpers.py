"""Small helpers for ROS 2 system tests (real processes, loopback only).

Importable from any test (``pytest.ini`` puts ``tests/`` on ``sys.path``)::

    from ros_helpers import DomainLease, ros_env, launch_python, ros_context, spin_until

Typical system test (the fixtures in ``tests/conftest.py`` wrap these)::

    def test_something(ros_domain, launch):
        node = launch(module="hasel_sim.nodes.sim", args=["--ros-args", "-p", "rate_hz:=100.0"])
        node.wait_for_line("READY", timeout=20)      # or wait on a topic instead
        with ros_context(ros_domain) as ctx:
            ...                                       # in-test rclpy node, its own Context

Isolation: every test gets its own ``ROS_DOMAIN_ID`` (1..101, locked with a
file lock under the temp dir so parallel xdist workers and concurrent pytest
runs on the same machine never share one) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so all DDS traffic stays on
loopback.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence

DOMAIN_MIN, DOMAIN_MAX = 1, 101
_LOCK_DIR = os.path.join(tempfile.gettempdir(), "hasel-ros-domains")


class DomainLease:
    """Exclusive ``ROS_DOMAIN_ID`` for as long as the lease is held.

    Starts searching at an offset derived from the pid so that concurrent
    processes rarely contend, then takes the first id whose lock file it can
    ``flock``. The kernel drops the lock if the process dies.
    """

    def __init__(self) -> None:
        os.makedirs(_LOCK_DIR, exist_ok=True)
        span = DOMAIN_MAX - DOMAIN_MIN + 1
        start = (os.getpid() * 7 + int(time.monotonic() * 1000)) % span
        for i in range(span):
            dom = DOMAIN_MIN + (start + i) % span
            fd = os.open(os.path.join(_LOCK_DIR, f"{dom}.lock"), os.O_CREAT | os.O_RDWR, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.domain_id, self._fd = dom, fd
            return
        raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_MIN}..{DOMAIN_MAX}")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing releases the flock
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def ros_env(domain_id: int, extra: dict | None = None) -> dict:
    """A copy of ``os.environ`` for a ROS process of this test run."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("ROS_LOG_DIR", os.path.join(tempfile.gettempdir(), "hasel-ros-log"))
    env.setdefault("MPLBACKEND", "Agg")
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update({k: str(v) for k, v in extra.items()})
    return env


class RosProcess:
    """A child process in its own session; output goes to a log file.

    Use :meth:`wait_for_line` to synchronise on something it prints,
    :meth:`output` to read what it printed, :meth:`stop` to end it
    (SIGINT, then SIGTERM, then SIGKILL to its whole process group).
    """

    def __init__(self, argv: Sequence[str], env: dict, cwd: str | None = None,
                 name: str = "proc") -> None:
        self.name = name
        self.argv = list(argv)
        fd, self.log_path = tempfile.mkstemp(prefix=f"hasel-{name}-", suffix=".log")
        self._log = os.fdopen(fd, "wb")
        self.popen = subprocess.Popen(self.argv, env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                                      stdout=self._log, stderr=subprocess.STDOUT,
                                      start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        with open(self.log_path, "rb") as f:
            return f.read().decode("utf-8", "replace")

    def wait_for_line(self, pattern: str, timeout: float = 20.0) -> str:
        """Wait until a printed line matches regex ``pattern``; return it.

        Raises ``AssertionError`` with the process output if the process
        exits first or the timeout passes.
        """
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while True:
            for line in self.output().splitlines():
                if rx.search(line):
                    return line
            if self.poll() is not None:
                raise AssertionError(f"{self.name} exited with {self.poll()} before printing "
                                     f"{pattern!r}; output:\n{self.output()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"{self.name} did not print {pattern!r} within {timeout} s; "
                                     f"output:\n{self.output()}")
            time.sleep(0.05)

    def stop(self, timeout: float = 10.0) -> int | None:
        """End the process group: SIGINT, then SIGTERM, then SIGKILL. Returns the exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.popen.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.popen.wait(wait)
        # Children left in the group (if any) go too.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, signal.SIGKILL)
        self._log.close()
        return self.popen.returncode


def launch_python(env: dict, code: str | None = None, module: str | None = None,
                  args: Sequence[str] = (), name: str | None = None,
                  cwd: str | None = None) -> RosProcess:
    """Start ``python -c code`` or ``python -m module`` (this interpreter) with ``env``."""
    if (code is None) == (module is None):
        raise ValueError("give exactly one of code= or module=")
    argv = [sys.executable] + (["-c", code] if code is not None else ["-m", module]) + list(args)
    return RosProcess(argv, env, cwd=cwd, name=name or (module or "snippet").replace(".", "_"))


def launch_executable(env: dict, exe: str, args: Sequence[str] = (),
                      name: str | None = None, cwd: str | None = None) -> RosProcess:
    """Start a console script of the venv (``<venv>/bin/<exe>``) or any path."""
    path = exe if os.sep in exe else os.path.join(os.path.dirname(sys.executable), exe)
    return RosProcess([path, *args], env, cwd=cwd, name=name or os.path.basename(exe))


@contextlib.contextmanager
def ros_context(domain_id: int) -> Iterator[object]:
    """An initialised ``rclpy.Context`` on ``domain_id``; shut down on exit.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in this process too.
    Create nodes with ``rclpy.create_node(name, context=ctx)`` and spin
    them with an executor built with ``context=ctx``.
    """
    import rclpy
    from rclpy.context import Context

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def spin_until(executor, predicate: Callable[[], bool], timeout: float,
               what: str = "condition") -> None:
    """Spin ``executor`` until ``predicate()`` is true; AssertionError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        executor.spin_once(timeout_sec=0.05)
