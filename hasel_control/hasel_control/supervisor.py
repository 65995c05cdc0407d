"""The controller's supervisor: when the law may run, with which dt, and what to report.

Pure Python (no rclpy): the controller node feeds it estimates, rejections,
output statuses and clock ticks, does what the :class:`Decision` says, and
reports each published command back (:meth:`Supervisor.commanded`).

Modes (``ControllerStatus.mode``), in the order they are checked:

* ``output_down`` -- the output stage reports itself disarmed, faulted or
  e-stopped: 0 V, no integration (the integral state is reset). The controller
  never arms the output; it runs again once the output reports armed and
  healthy, which takes an explicit arm (and, after a fault, reset) call by the
  user. Before the first output status the output state is ``unknown`` and
  does not stop the law (an output stage that publishes no status still has its
  own guard).
* ``invalid_state`` -- the latest estimate was rejected (wrong ``n`` or array
  lengths, non-finite entries) or the law refused the state: 0 V.
* the estimate is stale (none yet, or the newest is older than the stale
  timeout), three reactions in turn, timed from the stamp of the estimate the
  law last ran on (``since_law``):

  * ``hold`` -- the law was running (or holding) and ``since_law <=
    stale_hold_s``: the last law voltage is commanded again, the integral state
    is frozen (kept, not advanced), so a short stall of the estimate stream
    leaves the actuator where it was;
  * ``ramp_down`` -- beyond ``stale_hold_s``: the command moves from the held
    voltage towards 0 V at ``stale_ramp_v_per_s`` (a deterministic function of
    ``since_law``; the integral stays frozen), so a longer stall lowers the
    actuator gently instead of dropping it;
  * ``stale`` -- the ramp has reached 0 V, or there was nothing to hold (no
    estimate yet, the law was not running): 0 V, integral reset.

  A fresh estimate (age within the stale timeout) in ``hold`` or ``ramp_down``
  returns to ``running`` with the integral as it was; from ``stale`` the
  integral restarts. Once ``since_law`` has passed ``stale_hold_s`` a late
  estimate does not bring the hold back (``since_law`` only grows until the law
  runs again), so the hold never lasts longer than ``stale_hold_s`` after the
  state it was computed from, whatever the estimates do.
* ``idle`` -- no setpoint: 0 V.
* ``running`` -- the law's voltage.
* ``stopped`` -- the node is exiting: its last command, 0 V (:meth:`Supervisor.stop`).

Leaving ``running``/``hold``/``ramp_down`` for any other mode resets the
integral state, so the integral restarts from the next valid state. Every
entry into a mode is counted (:attr:`Supervisor.episodes`; the status carries
the counts of the reactions). Every mode change is logged except into ``hold``
and from ``hold`` back to ``running``: on a busy machine a ride-through happens
several times a second (issue 27: 1950 stale episodes in 600 s), and its
count is in the status.

Staleness is judged against the measured input rate: the stale timeout is
``max(stale_timeout_s, stale_periods * T_in)``, with ``T_in`` the median of the
last :data:`RATE_WINDOW` intervals between estimate stamps. An estimator that
follows a slower measurement stream (a DAQ at 100 Hz, a sim at 50 Hz) then does
not make the controller flap between stale and running, while a stream that
stops is still caught after ``stale_timeout_s`` at the graph's usual rates.

Ages are never negative: under ``use_sim_time`` the node's clock follows
``/clock``, which can trail the stamp of an estimate just received by one clock
period; such an estimate is 0 s old, not -1 ms.

dt: the law integrates over the interval between the stamps of the estimates
it uses, clamped to [0.5, 2] control periods (a late or early estimate does not
make the integral jump, also after a hold); the first step uses one period.

Decimation: with ``trigger = "estimate"`` the law runs on the first estimate
whose stamp falls in a new period slot ``floor(stamp * rate_hz)``; the status
is published every ``status_decimation``-th command and on every mode change.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from statistics import median

import numpy as np

from .errors import ControlError

__all__ = ["KEEPS_INTEGRAL", "MODES", "OUTPUT_STATES", "RATE_WINDOW", "STALE_REACTIONS",
           "Decision", "EstimateError", "Supervisor", "SupervisorConfig", "SupervisorConfigError",
           "output_state", "state_from_estimate"]

MODES = ("output_down", "invalid_state", "hold", "ramp_down", "stale", "idle", "running",
         "stopped")
#: the modes in which the integral state is kept (advanced only while running)
KEEPS_INTEGRAL = ("running", "hold", "ramp_down")
#: the stale reactions, in the order they follow each other
STALE_REACTIONS = ("hold", "ramp_down", "stale")
OUTPUT_STATES = ("unknown", "armed", "disarmed", "faulted", "estop")
#: estimate intervals in the median of the input period
RATE_WINDOW = 32
TRIGGERS = ("estimate", "timer")


class SupervisorConfigError(ControlError, ValueError):
    """A supervisor setting is out of range."""


@dataclass(frozen=True)
class SupervisorConfig:
    """Settings of :class:`Supervisor` (the node's parameters of the same names)."""

    rate_hz: float = 500.0
    stale_timeout_s: float = 0.05
    #: the stale timeout is at least this many measured input periods
    stale_periods: float = 5.0
    status_decimation: int = 10
    trigger: str = "estimate"
    #: a stale estimate holds the last law voltage this long after the stamp of the
    #: estimate it was computed from, s (0: no hold); keep it <= the output stage's
    #: watchdog_timeout_s (docs/control.md, "Safety contract")
    stale_hold_s: float = 0.5
    #: beyond the hold the command ramps to 0 V at this rate, V/s
    stale_ramp_v_per_s: float = 2000.0

    def __post_init__(self):
        for name in ("rate_hz", "stale_timeout_s", "stale_periods", "stale_ramp_v_per_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise SupervisorConfigError(f"{name} must be a finite number > 0, got {v!r}")
        v = self.stale_hold_s
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise SupervisorConfigError(f"stale_hold_s must be a finite number >= 0, got {v!r}")
        if isinstance(self.status_decimation, bool) or not isinstance(
                self.status_decimation, int) or self.status_decimation < 1:
            raise SupervisorConfigError(
                f"status_decimation must be an integer >= 1, got {self.status_decimation!r}")
        if self.trigger not in TRIGGERS:
            raise SupervisorConfigError(f"trigger must be one of {TRIGGERS}, got {self.trigger!r}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


def output_state(armed: bool, fault: bool, estop_latched: bool) -> str:
    """One of :data:`OUTPUT_STATES` from an OutputStatus' flags."""
    if estop_latched:
        return "estop"
    if fault:
        return "faulted"
    return "armed" if armed else "disarmed"


@dataclass(frozen=True)
class Decision:
    """What the node does for one command."""

    mode: str
    reason: str          # empty when running
    run_law: bool        # compute the law (else command voltage_v)
    dt_s: float          # the law's step when run_law
    age_s: float         # age of the newest estimate, s (>= 0; inf: none yet)
    reset: bool          # the integral's stretch ends: reset the integral state
    log: str             # the mode change to log ('' if none)
    voltage_v: float = 0.0   # the command when not run_law (held / ramped / 0 V)


class Supervisor:
    """The mode machine (module docstring). Times in seconds on the node's clock."""

    def __init__(self, config: SupervisorConfig | None = None):
        self.config = config or SupervisorConfig()
        self.output = "unknown"
        self.output_reason = ""
        self._stamp: float | None = None  # newest valid estimate stamp
        self._intervals: deque[float] = deque(maxlen=RATE_WINDOW)
        self._invalid = ""               # why the newest estimate was rejected
        self._law_error = ""
        self._last_used = -math.inf
        self._slot: int | None = None
        self._decided: str | None = None  # mode of the last decision
        self._reported: str | None = None  # mode of the last published command
        self._commands = 0
        self._law_stamp: float | None = None   # newest stamp when the law last ran
        self._law_voltage = 0.0                # the law's last published voltage
        #: entries into each mode (a mode change counts one episode of the new mode)
        self.episodes: dict[str, int] = dict.fromkeys(MODES, 0)

    # ------------------------------------------------------------ inputs
    def estimate(self, stamp_s: float) -> bool:
        """A valid estimate stamped ``stamp_s`` arrived; returns whether the law is
        due now (``trigger = "estimate"``: the first estimate of a new period slot)."""
        if self._stamp is not None and stamp_s > self._stamp:
            self._intervals.append(stamp_s - self._stamp)
        if self._stamp is None or stamp_s > self._stamp:
            self._stamp = stamp_s
        self._invalid = ""
        self._law_error = ""
        if self.config.trigger != "estimate":
            return False
        slot = math.floor(stamp_s / self.config.period_s + 1e-6)
        if slot == self._slot:
            return False
        self._slot = slot
        return True

    def reject(self, reason: str) -> None:
        """The newest estimate was rejected (``reason``: why)."""
        self._invalid = reason

    def output_status(self, armed: bool, fault: bool, estop_latched: bool,
                      reason: str = "") -> None:
        """The output stage's latest status."""
        self.output = output_state(armed, fault, estop_latched)
        self.output_reason = reason

    # ------------------------------------------------------------ derived
    @property
    def input_period_s(self) -> float | None:
        """Median interval of the recent estimate stamps (None: fewer than two)."""
        return median(self._intervals) if self._intervals else None

    @property
    def stale_timeout_s(self) -> float:
        period = self.input_period_s
        base = self.config.stale_timeout_s
        return base if period is None else max(base, self.config.stale_periods * period)

    def age_s(self, now_s: float) -> float:
        """Age of the newest estimate, s: >= 0 (an estimate stamped after ``now_s``,
        under sim time a /clock period ahead, is 0 s old); inf before the first."""
        return math.inf if self._stamp is None else max(0.0, now_s - self._stamp)

    def timer_due(self, now_s: float) -> bool:
        """Whether the node's timer must run a command now: always with
        ``trigger = "timer"``; else only to report a missing, stale or rejected
        estimate (estimates trigger the rest, also while the output is down)."""
        if self.config.trigger == "timer":
            return True
        return bool(self._invalid or self._law_error
                    or self.age_s(now_s) > self.stale_timeout_s)

    @property
    def output_down(self) -> bool:
        return self.output not in ("unknown", "armed")

    # ------------------------------------------------------------ the decision
    def decide(self, now_s: float, has_setpoint: bool) -> Decision:
        """The mode, and whether and with which dt to run the law, for a command now."""
        age = self.age_s(now_s)
        timeout = self.stale_timeout_s
        voltage = 0.0                    # the command unless the law runs or a hold/ramp
        if self.output_down:
            mode = "output_down"
            reason = f"output {self.output}" + (f" ({self.output_reason})"
                                                if self.output_reason else "")
            reason += "; commanding 0 V until the output is armed again"
        elif self._invalid or self._law_error:
            mode, reason = "invalid_state", (self._invalid or self._law_error) + "; commanding 0 V"
        elif self._stamp is None or age > timeout:
            mode, reason, voltage = self._stale_reaction(now_s, age, timeout)
        elif not has_setpoint:
            mode, reason = "idle", "no setpoint; commanding 0 V"
        else:
            mode, reason = "running", ""
        dt = self.config.period_s
        if mode == "running" and math.isfinite(self._last_used):
            assert self._stamp is not None   # "running" needs an estimate
            dt = min(max(self._stamp - self._last_used, 0.5 * dt), 2.0 * dt)
        if mode == "running":
            self._law_stamp = self._stamp
        if self._stamp is not None and mode != "hold" and mode != "ramp_down":
            self._last_used = self._stamp
        return self._transition(mode, reason, dt, age, voltage)

    def _stale_reaction(self, now_s: float, age: float, timeout: float):
        """``(mode, reason, voltage)`` for a stale estimate: hold, ramp_down or stale."""
        what = ("no state estimate yet" if self._stamp is None else
                f"state estimate is {age * 1e3:.1f} ms old (timeout {timeout * 1e3:g} ms)")
        if self._decided not in KEEPS_INTEGRAL or self._law_stamp is None:
            return "stale", what + "; commanding 0 V", 0.0
        cfg = self.config
        since_law = max(0.0, now_s - self._law_stamp)
        held = self._law_voltage
        if since_law <= cfg.stale_hold_s:
            return "hold", (f"{what}; holding the last command {held:.1f} V, integral frozen, "
                            f"for up to {cfg.stale_hold_s * 1e3:g} ms"), held
        left = abs(held) - cfg.stale_ramp_v_per_s * (since_law - cfg.stale_hold_s)
        if left > 0.0:
            return "ramp_down", (f"{what}; past the {cfg.stale_hold_s * 1e3:g} ms hold: "
                                 f"ramping from {held:.1f} V to 0 V at "
                                 f"{cfg.stale_ramp_v_per_s:g} V/s"), math.copysign(left, held)
        return "stale", what + "; ramped to 0 V; commanding 0 V", 0.0

    def law_failed(self, decision: Decision, reason: str) -> Decision:
        """The law refused the state of a running ``decision``: the decision that
        replaces it (``invalid_state``, 0 V) until the next valid estimate."""
        self._law_error = reason
        return self._transition("invalid_state", reason + "; commanding 0 V", decision.dt_s,
                                decision.age_s, 0.0)

    def stop(self, now_s: float) -> Decision:
        """The last decision, when the node exits: 0 V."""
        return self._transition("stopped", "controller exiting; commanding 0 V",
                                self.config.period_s, self.age_s(now_s), 0.0)

    def _transition(self, mode, reason, dt, age, voltage) -> Decision:
        log = ""
        if mode == "hold" or (mode == "running" and self._decided == "hold"):
            pass   # a ride-through, not an event: counted (episodes), not logged
        elif mode == "running" and self._decided != "running":
            log = "running: valid estimates, a setpoint and the output up"
        elif mode != "running" and mode != self._decided:
            log = f"{mode}: {reason}"
        if mode != self._decided:
            self.episodes[mode] += 1
        reset = self._decided in KEEPS_INTEGRAL and mode not in KEEPS_INTEGRAL
        self._decided = mode
        return Decision(mode, reason, mode == "running", dt, age, reset, log, float(voltage))

    def commanded(self, mode: str, voltage_v: float = 0.0) -> bool:
        """Count one published command ``voltage_v`` in ``mode`` (a running command's
        voltage is the one a hold repeats); returns whether its status is due (every
        ``status_decimation``-th command, and on every mode change)."""
        if mode == "running":
            self._law_voltage = float(voltage_v)
        self._commands += 1
        due = self._commands % self.config.status_decimation == 0 or mode != self._reported
        self._reported = mode
        return due

    @property
    def commands(self) -> int:
        return self._commands


class EstimateError(ControlError, ValueError):
    """A state estimate that cannot be used as a controller state."""


def state_from_estimate(msg, n: int) -> np.ndarray:
    """The 5n state vector [theta, l_p, p, phi, Q] of a StateEstimate message (or of
    the :class:`hasel_ros.wire.StateEstimateFields` read from its bytes).

    Raises
    ------
    EstimateError
        When ``msg.n`` differs from ``n``, an array does not have n entries, or
        an entry is not finite.
    """
    if int(msg.n) != n:
        raise EstimateError(f"estimate has n = {msg.n}, the controller's model has n = {n}")
    blocks = (("theta_rad", msg.theta_rad), ("l_p_m", msg.l_p_m), ("p_nms", msg.p_nms),
              ("phi_wb", msg.phi_wb), ("q_c", msg.q_c))
    for name, arr in blocks:
        if len(arr) != n:
            raise EstimateError(f"estimate field {name} has {len(arr)} entries, expected n = {n}")
    x = np.concatenate([a for _, a in blocks]).astype(float, copy=False)
    if not np.isfinite(x).all():
        bad = [name for name, a in blocks if not np.isfinite(np.asarray(a, float)).all()]
        raise EstimateError(f"estimate has non-finite entries in {bad}")
    return x
