"""When the sim node advances its rig: the time bases, the catch-up timer of the paced
modes and the lock-step scheduler. Imports no ROS.

The node (``hasel_sim.nodes.sim_node``) owns the ROS side (timers, the executor, the
publishers); every decision of when to tick, how many ticks to run, how long to wait
for the controller and when sim time may start is taken here and tested in
``hasel_sim/test/test_sim_schedule.py``.

The three modes (``docs/graph.md``):

* real time, ``real_time_factor = 1`` without sim time: a wall timer at the sensor
  rate; :class:`CatchUpTimer` says how many ticks each callback runs;
* paced, ``real_time_factor = r > 0`` with sim time: the same timer at r x real time;
* lock-step, ``real_time_factor = 0``: :class:`LockstepScheduler`.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["CatchUpTimer", "LockstepScheduler", "ScheduleError", "TimeBase", "drop_realtime_scheduling",
           "shared_clock_warning",
           "parse_startup_subscribers", "startup_missing", "validate_ready_topics",
           "lockstep_session", "startup_text", "wait_for_startup"]


class ScheduleError(ValueError):
    """A scheduling parameter of the sim is out of its allowed set."""


@dataclass(frozen=True)
class TimeBase:
    """Which clock the sim stamps with and whether it publishes ``/clock``.

    Sim time (stamps from the rig's own time, ``/clock`` published) is on when
    ``publish_clock`` is asked for, when the sim is not at 1 x real time, or when the
    node itself runs with ``use_sim_time``: with ``use_sim_time`` the node's ROS clock
    follows ``/clock``, and the only source of ``/clock`` is the sim, so it must
    publish it (it owns ``/clock``) and never wait for it (its pacing timer runs on the
    steady clock). Under a namespace the launch files remap ``/clock`` to the rig's own
    ``<namespace>/clock`` (:func:`shared_clock_warning`). Sim time at 1 x real time is
    not lock-step: the sim does not wait for the controller (only ``real_time_factor``
    0 does).
    """

    real_time_factor: float
    publish_clock_requested: bool = False
    use_sim_time: bool = False

    def __post_init__(self):
        rtf = self.real_time_factor
        if isinstance(rtf, bool) or not isinstance(rtf, (int, float)) or not math.isfinite(rtf) \
                or rtf < 0:
            raise ScheduleError(f"real_time_factor must be a finite number >= 0, got {rtf!r}")

    @property
    def lockstep(self) -> bool:
        """``real_time_factor == 0``: as fast as the controller answers."""
        return self.real_time_factor == 0.0

    @property
    def sim_stamps(self) -> bool:
        """Stamps (and the guard) on sim time, and ``/clock`` published."""
        return bool(self.publish_clock_requested or self.use_sim_time
                    or self.real_time_factor != 1.0)

    def describe(self) -> str:
        if self.lockstep:
            return "lock-step (as fast as possible) with /clock"
        return f"{self.real_time_factor:g} x real time" + (" with /clock" if self.sim_stamps
                                                            else "")


def shared_clock_warning(namespace: str, clock_topic: str) -> str | None:
    """The warning of a sim in a namespace whose clock still resolves to the shared
    ``/clock`` (started without ``-r /clock:=clock``), else None.

    A second rig under ``use_sim_time`` would then read this sim's time and publish its
    own on the same topic: the two clocks alternate and the rigs cross (issue 27).
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
    if ns == "/" or clock_topic != "/clock":
        return None
    return (f"in namespace {ns} the sim publishes the shared /clock: a second rig under "
            f"use_sim_time would cross with this one; start every node of the rig with "
            f"'--ros-args -r /clock:=clock' (the launch files do) so its clock is {ns}/clock")


class CatchUpTimer:
    """Ticks due on the wall schedule ``t0 + k * wall_period_s`` of the paced modes.

    A timer callback that comes late runs every tick due since the last one, at most
    ``max_catchup_ticks``; beyond that the schedule moves on and the lost ticks are
    counted in :attr:`overruns`. A callback may come a little early: 5 % of a period
    counts as on time. Every callback runs at least one tick. The schedule starts at
    the first callback (``t0`` one period before it).

    Parameters
    ----------
    wall_period_s : float
        Wall time per tick, s (sensor period / real-time factor); > 0.
    max_catchup_ticks : int
        Most ticks one callback runs; >= 1.
    """

    EARLY_FRACTION = 0.05

    def __init__(self, wall_period_s: float, max_catchup_ticks: int):
        if not (isinstance(wall_period_s, (int, float)) and math.isfinite(wall_period_s)
                and wall_period_s > 0):
            raise ScheduleError(f"wall_period_s must be > 0, got {wall_period_s!r}")
        self.wall_period_s = float(wall_period_s)
        self.max_catchup_ticks = max_catchup_ticks
        self.t0: float | None = None
        #: ticks run or skipped on the schedule so far
        self.ticks = 0
        #: ticks skipped because a callback was more than max_catchup_ticks late
        self.overruns = 0

    @property
    def max_catchup_ticks(self) -> int:
        return self._max

    @max_catchup_ticks.setter
    def max_catchup_ticks(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ScheduleError(f"max_catchup_ticks must be an integer >= 1, got {value!r}")
        self._max = value

    def due(self, now_s: float) -> tuple[int, int]:
        """The callback at wall time ``now_s``: ``(ticks to run now, ticks skipped)``.

        The ticks to run are counted as run at once; :attr:`overruns` grows by the
        skipped ones.
        """
        if self.t0 is None:
            self.t0 = now_s - self.wall_period_s
        due = int((now_s - self.t0) / self.wall_period_s + self.EARLY_FRACTION)
        behind = due - self.ticks
        skipped = 0
        if behind > self._max:
            skipped = behind - self._max
            self.overruns += skipped
            self.ticks += skipped
            behind = self._max
        run = max(1, behind)
        self.ticks += run
        return run, skipped

    def scheduled_s(self, run: int) -> list[float]:
        """Wall times the last ``run`` ticks of :meth:`due` were scheduled at, s: the
        sample clock of a DAQ. A tick run late in a catch-up is stamped when it was
        due, not when it ran, so the stamps keep the sensor period under load (the
        estimator follows the interval between stamps)."""
        if self.t0 is None:
            return []
        first = self.ticks - run + 1
        return [self.t0 + (first + i) * self.wall_period_s for i in range(run)]

    def skip_text(self, skipped: int, sim_time_s: float) -> str:
        """The log line of ``skipped`` ticks lost at ``sim_time_s``."""
        return (f"{skipped} tick(s) late by more than {self._max} periods skipped at t = "
                f"{sim_time_s:.3f} s sim (total {self.overruns}); sim time now lags wall time")


class LockstepScheduler:
    """The lock-step loop of ``real_time_factor = 0``: the sampled loop of the paper.

    The sim publishes the sample at t = 0, then repeatedly waits (at most
    ``timeout_s`` of wall time) for a voltage command that answers the newest sample
    (its measurement stamp is at least the current sim time, less half a period), and
    advances ``lockstep_period_s`` of sim time. After a wait that timed out (no
    controller) it runs on without waiting until any new command arrives, then waits
    again.

    Use::

        while not sched.finished(rig.time_s):
            for _ in range(sched.next_ticks()): tick()
            wait up to sched.wait_budget_s() while not sched.answered(last_stamp, t)
            event = sched.after_wait(sched.answered(last_stamp, t), command_count)

    Parameters
    ----------
    period_s : float
        Sensor period (one tick), s.
    lockstep_period_s : float
        Sim time advanced between waits, s (rounded to whole ticks, at least one).
    timeout_s : float
        Longest wall-time wait for an answer, s; >= 0.
    duration_s : float
        Stop after this much sim time, s; 0 = never.
    resend_s : float
        While waiting for the answer to the first sample (t = 0), re-send it
        (``resend()`` of :meth:`run`) every ``resend_s`` of wall time, s; 0 = never.
        A sample published before a subscriber's side of the discovery had matched
        is lost (the sim's side had: seen in CI, the answer to t = 0 never came, the
        wait timed out and the sim ran on); the repeat keeps the loop lock-step.
        Only the first sample is re-sent: later ones go over links both sides have
        matched, and a repeat there would put a duplicate into every record taken
        under load. The estimator does not use a repeated sample twice
        (``HaselEKF.step``).
    """

    def __init__(self, period_s: float, lockstep_period_s: float, timeout_s: float,
                 duration_s: float = 0.0, resend_s: float = 0.0):
        for name, v in (("period_s", period_s), ("lockstep_period_s", lockstep_period_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ScheduleError(f"{name} must be > 0, got {v!r}")
        for name, v in (("timeout_s", timeout_s), ("duration_s", duration_s),
                        ("resend_s", resend_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ScheduleError(f"{name} must be >= 0, got {v!r}")
        self.period_s = float(period_s)
        self.ticks_per_step = max(1, int(round(lockstep_period_s / period_s)))
        self.timeout_s = float(timeout_s)
        self.duration_s = float(duration_s)
        self.resend_s = float(resend_s)
        #: samples re-sent while waiting for an answer
        self.resends = 0
        #: waiting for answers (False after a timed-out wait, until commands come back)
        self.waiting = True
        self._first = True
        self._cmds_seen = 0

    def finished(self, time_s: float) -> bool:
        """``duration_s`` of sim time has run."""
        return bool(self.duration_s) and time_s >= self.duration_s - 1e-9

    def next_ticks(self) -> int:
        """Ticks to advance before the next wait: 0 the first time (publish the sample
        at t = 0, before any command), then ``ticks_per_step``."""
        if self._first:
            self._first = False
            return 0
        return self.ticks_per_step

    def wait_budget_s(self) -> float:
        """Wall time to wait for an answer now: ``timeout_s`` while waiting, else 0."""
        return self.timeout_s if self.waiting else 0.0

    def answered(self, last_command_stamp_s: float, time_s: float) -> bool:
        """A command reacting to the sample at sim time ``time_s`` has arrived."""
        return last_command_stamp_s >= time_s - 0.5 * self.period_s

    def after_wait(self, got: bool, command_count: int) -> str | None:
        """Update the waiting state after a wait; ``command_count`` counts every command
        received so far. Returns ``"timed_out"`` when a wait just went unanswered (the
        sim now runs on), ``"back"`` when commands came back after that, else None."""
        back = got or command_count > self._cmds_seen
        self._cmds_seen = command_count
        if self.waiting and not got:
            self.waiting = False
            return "timed_out"
        if not self.waiting and back:
            self.waiting = True
            return "back"
        return None

    def event_text(self, event: str, t: float) -> str:
        """The log line of an :meth:`after_wait` event at sim time ``t``."""
        if event == "timed_out":
            return (f"lock-step: no command for t = {t:.3f} s within {self.timeout_s * 1e3:g} "
                    "ms; running on without waiting until commands come back")
        return f"lock-step: commands back at t = {t:.3f} s; waiting for them again"

    def run(self, tick: Callable[[bool], None], spin_once: Callable[[float], None],
            last_stamp: Callable[[], float], command_count: Callable[[], int],
            sim_time: Callable[[], float], ok: Callable[[], bool] = lambda: True,
            on_event: Callable[[str, float], None] | None = None,
            clock: Callable[[], float] = time.monotonic,
            resend: Callable[[], None] | None = None) -> None:
        """Run the loop until ``duration_s`` of sim time or ``ok()`` turns false.

        ``tick(advance)`` advances one sensor period and publishes (``False``: only
        publishes the current sample); ``spin_once(timeout_s)`` runs the node's
        callbacks; ``last_stamp()`` is the newest measurement stamp a command answered,
        ``command_count()`` the number of commands received, ``sim_time()`` the rig's
        time; ``on_event(event, t)`` hears :meth:`after_wait`'s events; ``resend()``
        publishes the newest sample again, unchanged (every ``resend_s`` of a wait).
        """
        while ok() and not self.finished(sim_time()):
            n = self.next_ticks()
            if n == 0:
                tick(False)   # the sample at t = 0, before any command
            for _ in range(n):
                tick(True)
            t_end, limit = sim_time(), clock() + self.wait_budget_s()
            resend_at = (clock() + self.resend_s if n == 0 and self.resend_s > 0 and resend
                         else math.inf)
            while not self.answered(last_stamp(), t_end):
                now = clock()
                if now >= limit:
                    break
                if now >= resend_at and resend is not None:
                    resend()
                    self.resends += 1
                    resend_at = now + self.resend_s
                spin_once(min(limit, resend_at) - now)
            spin_once(0.0)   # services, disturbances
            event = self.after_wait(self.answered(last_stamp(), t_end), command_count())
            if event and on_event is not None:
                on_event(event, t_end)


def wait_for_startup(missing: Callable[[], list], spin_once: Callable[[float], None],
                     wait_s: float, settle_s: float,
                     clock: Callable[[], float] = time.monotonic) -> tuple[list, float]:
    """Spin until ``missing()`` is empty or ``wait_s`` have passed, then ``settle_s``
    more (for discovery to settle). Returns (what is still missing, seconds waited
    before the conditions held or the wait ended)."""
    t0 = clock()
    while missing() and clock() < t0 + wait_s:
        spin_once(0.05)
    left, waited = missing(), clock() - t0
    settle = clock() + settle_s
    while clock() < settle:
        spin_once(0.02)
    return left, waited


def startup_text(left: list, waited_s: float, wait_s: float) -> str:
    """The log line after :func:`wait_for_startup`."""
    if left:
        return f"after {wait_s:g} s still missing: {', '.join(left)}; starting anyway"
    return f"graph matched after {waited_s:.2f} s"


def parse_startup_subscribers(entries, topics, resolve=lambda name: name) -> dict[str, int]:
    """``{topic: count}`` from ``'topic=count'`` entries; ``topics`` are the sim's
    published topics (others are refused), ``resolve`` maps an entry's name to the form
    of ``topics`` (the node resolves relative names in its namespace).

    Raises
    ------
    ScheduleError
        For an entry not of the form ``topic=count`` with a known topic.
    """
    wanted = {}
    for entry in entries:
        topic, _, count = str(entry).partition("=")
        topic = resolve(topic.strip()) if topic.strip() else ""
        if topic not in topics or not count.strip().isdigit():
            raise ScheduleError(f"startup_subscribers entry {entry!r} must be 'topic=count' "
                                f"with topic in {sorted(topics)}")
        wanted[topic] = int(count)
    return wanted


def validate_ready_topics(entries) -> list[str]:
    """The ``startup_ready_topics`` entries, stripped; empty entries are dropped.

    Raises
    ------
    ScheduleError
        For an entry that is not a topic name (contains whitespace or '=').
    """
    out = []
    for entry in entries:
        topic = str(entry).strip()
        if not topic:
            continue
        if any(c.isspace() for c in topic) or "=" in topic:
            raise ScheduleError(f"startup_ready_topics entry {entry!r} must be a topic name")
        out.append(topic)
    return out


def startup_missing(command_publisher_matched: bool, subscriber_counts: dict[str, int],
                    wanted: dict[str, int], ready_flags: dict[str, bool | None]) -> list[str]:
    """What still keeps lock-step sim time from starting (empty: start).

    ``subscriber_counts[topic]`` is the subscription count of a published topic,
    ``ready_flags[topic]`` the latest flag received on a ready topic (None: none yet).
    """
    out = [] if command_publisher_matched else ["voltage command: no matched publisher"]
    out += [f"{t} subscribers {subscriber_counts.get(t, 0)}/{n}"
            for t, n in wanted.items() if subscriber_counts.get(t, 0) < n]
    out += [f"{t} = {'nothing received' if v is None else v}"
            for t, v in ready_flags.items() if v is not True]
    return out


def drop_realtime_scheduling() -> bool:
    """Put every thread of this process back on SCHED_OTHER if it runs under a real-time
    policy (the lock-step sim runs as fast as it can: under SCHED_FIFO it would starve
    its core); True if it did. Threads created later inherit the policy."""
    import os

    if not hasattr(os, "sched_getscheduler") or \
            os.sched_getscheduler(0) not in (os.SCHED_FIFO, os.SCHED_RR):
        return False
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass   # a thread that just ended
    return True


def lockstep_session(sched: LockstepScheduler, *, missing: Callable[[], list],
                     spin_once: Callable[[float], None], wait_s: float, settle_s: float,
                     tick: Callable[[bool], None], last_stamp: Callable[[], float],
                     command_count: Callable[[], int], sim_time: Callable[[], float],
                     ok: Callable[[], bool], info: Callable[[str], None],
                     warn: Callable[[str], None],
                     clock: Callable[[], float] = time.monotonic,
                     resend: Callable[[], None] | None = None) -> float:
    """A whole lock-step run: wait for the startup conditions (:func:`wait_for_startup`),
    then :meth:`LockstepScheduler.run`, logging through ``info``/``warn``. Returns the
    wall time of the run, s."""
    left, waited = wait_for_startup(missing, spin_once, wait_s, settle_s, clock)
    if left:
        warn(startup_text(left, waited, wait_s))
    else:
        info(startup_text(left, waited, wait_s))
    info(f"lock-step: {sched.ticks_per_step} tick(s) of {sched.period_s * 1e3:g} ms per "
         f"wait, wait <= {sched.timeout_s * 1e3:g} ms")

    def on_event(event, t):
        if event == "timed_out":
            warn(sched.event_text(event, t))
        else:
            info(sched.event_text(event, t))
    wall0 = clock()
    sched.run(tick, spin_once, last_stamp, command_count, sim_time, ok, on_event, clock, resend)
    wall = clock() - wall0
    if sched.resends:
        info(f"lock-step: re-sent the newest sample {sched.resends} time(s) (no answer within "
             f"{sched.resend_s * 1e3:g} ms)")
    info(f"lock-step done: {sim_time():.3f} s sim in {wall:.2f} s wall "
         f"({sim_time() / max(wall, 1e-9):.2f} x real time)")
    return wall
