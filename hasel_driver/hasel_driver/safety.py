"""Output safety core for the high-voltage stage. Imports no ROS.

:class:`OutputGuard` sits between whatever produces voltage commands (the
controller, a user) and whatever applies a voltage (the DAQ backend in the real
driver, the integrator in the simulated plant). Every voltage that reaches the
amplifier, or the simulated plant, is the return value of
:meth:`OutputGuard.update`.

Rules enforced (each has a test in ``hasel_driver/test/test_safety.py``):

* Starts disarmed (unless constructed with ``start_armed=True``, which only the
  simulated plant does): the output is 0 V until :meth:`OutputGuard.arm`.
* Arming is refused while the emergency stop is latched or a fault is active.
* Commands that are not finite real numbers (NaN, inf, bool, str, sequences,
  ...) are rejected and counted; they do not feed the watchdog.
* The target is clamped to ``+-voltage_limit_v``; ``voltage_limit_v`` may never
  exceed ``amplifier_range_v``.
* The output moves towards the target at no more than the effective slew
  rate ``min(slew_limit_v_per_s, current_limit_a / load_capacitance_f)``.
* Watchdog: arming starts it, and it runs from the first valid command after
  arming: from then on, when no valid command has arrived for longer than
  ``watchdog_timeout_s``, a fault is raised and the output ramps to 0 V.
  Before that first command the armed output holds its 0 V target, so a
  command source that starts late (a controller that needs a second to load)
  finds the output armed rather than faulted; nothing can move the output
  until a valid command arrives, which is exactly when the watchdog starts.
* Emergency stop: the output is set to 0 V at once (not ramped) and held until
  :meth:`OutputGuard.reset`.
* Disarm and faults ramp the output to 0 V at the discharge rate.

All times are passed in by the caller (seconds, any monotonic time base, sim
time included); the guard never reads a clock.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace

__all__ = [
    "CommandResult",
    "GuardConfig",
    "GuardStatus",
    "OutputGuard",
    "STATUS_OK",
    "STATUS_WARN",
    "STATUS_ERROR",
]

#: Status levels, equal to ``hasel_interfaces/OutputStatus`` constants.
STATUS_OK = 0
STATUS_WARN = 1
STATUS_ERROR = 2


def _is_real_number(value) -> bool:
    """True for int/float (and numpy scalars), never for bool."""
    if isinstance(value, bool):
        return False
    try:
        import numpy as _np

        if isinstance(value, _np.bool_):
            return False
    except ImportError:  # pragma: no cover
        pass
    return isinstance(value, numbers.Real)


@dataclass(frozen=True)
class GuardConfig:
    """Validated limits of the output stage.

    Parameters
    ----------
    voltage_limit_v : float
        Absolute voltage limit, V. Commands are clamped to ``+-voltage_limit_v``.
        Must be ``> 0`` and ``<= amplifier_range_v``.
    amplifier_range_v : float
        Output range of the amplifier, V (Trek 610E: 10 kV).
    slew_limit_v_per_s : float
        Configured slew-rate limit, V/s.
    current_limit_a : float
        Amplifier output current limit, A (Trek 610E: 2 mA).
    load_capacitance_f : float
        Capacitance of the actuator load, F. Together with ``current_limit_a``
        it bounds the slew rate: ``dV/dt <= I_max / C``.
    watchdog_timeout_s : float
        Longest allowed gap between valid commands while armed, s, counted from
        the first valid command after arming (see ``docs/driver.md`` for the
        measurement behind the default).
    discharge_ramp_v_per_s : float or None
        Rate at which the output ramps to 0 V on disarm, fault or watchdog, V/s.
        ``None`` means the effective slew rate. Always bounded by
        ``current_limit_a / load_capacitance_f``.
    single_publisher_only : bool
        When true, commands are rejected while more than one publisher is seen
        on the command topic (see :meth:`OutputGuard.set_command_publishers`).

    Raises
    ------
    ValueError
        On any non-finite, non-positive or inconsistent value.
    """

    voltage_limit_v: float = 10_000.0
    amplifier_range_v: float = 10_000.0
    slew_limit_v_per_s: float = 100_000.0
    current_limit_a: float = 2e-3
    load_capacitance_f: float = 10e-9
    watchdog_timeout_s: float = 0.5
    discharge_ramp_v_per_s: float | None = None
    single_publisher_only: bool = False

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "single_publisher_only":
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name} must be a bool, got {value!r}")
                continue
            if f.name == "discharge_ramp_v_per_s" and value is None:
                continue
            if not _is_real_number(value) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if value <= 0:
                raise ValueError(f"{f.name} must be > 0, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        if self.voltage_limit_v > self.amplifier_range_v:
            raise ValueError(
                f"voltage_limit_v ({self.voltage_limit_v:g} V) exceeds the amplifier "
                f"range ({self.amplifier_range_v:g} V)"
            )

    @property
    def current_slew_limit_v_per_s(self) -> float:
        """Slew rate the amplifier can drive into the load, ``I_max / C``, V/s."""
        return self.current_limit_a / self.load_capacitance_f

    @property
    def effective_slew_v_per_s(self) -> float:
        """``min(slew_limit_v_per_s, current_limit_a / load_capacitance_f)``, V/s."""
        return min(self.slew_limit_v_per_s, self.current_slew_limit_v_per_s)

    @property
    def effective_discharge_v_per_s(self) -> float:
        """Ramp rate towards 0 V on disarm/fault/watchdog, V/s."""
        if self.discharge_ramp_v_per_s is None:
            return self.effective_slew_v_per_s
        return min(self.discharge_ramp_v_per_s, self.current_slew_limit_v_per_s)

    def with_changes(self, **changes) -> GuardConfig:
        """Return a validated copy with some fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class CommandResult:
    """Outcome of :meth:`OutputGuard.command`.

    Attributes
    ----------
    accepted : bool
        False when the command was rejected (and counted in
        ``rejected_commands``).
    reason : str
        Why it was rejected, or a note when accepted (``"clamped"``,
        ``"not armed"``...); empty for a plain accepted command.
    applied_target_v : float
        The target the guard now moves towards, V (0 when not armed).
    """

    accepted: bool
    reason: str
    applied_target_v: float


@dataclass(frozen=True)
class GuardStatus:
    """Snapshot whose fields match ``hasel_interfaces/OutputStatus`` (less the header)."""

    level: int
    armed: bool
    estop_latched: bool
    fault: bool
    fault_reason: str
    requested_voltage_v: float
    output_voltage_v: float
    voltage_limit_v: float
    slew_limit_v_per_s: float
    command_publishers: int
    rejected_commands: int


class OutputGuard:
    """Safety state machine and slew/limit filter of the high-voltage output.

    Parameters
    ----------
    config : GuardConfig, optional
        Limits; defaults to ``GuardConfig()``.
    start_armed : bool, optional
        Start armed (simulated plant only). The real driver always starts
        disarmed.
    now_s : float, optional
        Time of construction, s (the time of the arming when ``start_armed``;
        the watchdog then runs from the first valid command).

    Notes
    -----
    The stable API is: :meth:`arm`, :meth:`disarm`, :meth:`estop`,
    :meth:`reset`, :meth:`fault`, :meth:`command`, :meth:`update`,
    :meth:`status`, :meth:`set_command_publishers`, :meth:`reconfigure`,
    and the properties :attr:`config`, :attr:`output_v`, :attr:`armed`,
    :attr:`estop_latched`, :attr:`faulted`.
    """

    def __init__(self, config: GuardConfig | None = None, *, start_armed: bool = False,
                 now_s: float = 0.0):
        self._config = config if config is not None else GuardConfig()
        if not isinstance(self._config, GuardConfig):
            raise TypeError("config must be a GuardConfig")
        self._armed = False
        self._estop = False
        self._fault = False
        self._fault_reason = ""
        self._requested_v = 0.0
        self._target_v = 0.0
        self._output_v = 0.0
        self._last_update_s: float | None = None
        self._last_valid_cmd_s: float | None = None
        self._rejected = 0
        self._publishers = 0
        self._last_note_warn = False
        if start_armed:
            self._armed = True
            self._last_update_s = float(now_s)

    # ------------------------------------------------------------------ state
    @property
    def config(self) -> GuardConfig:
        """Active :class:`GuardConfig`."""
        return self._config

    @property
    def output_v(self) -> float:
        """Voltage returned by the last :meth:`update` (or 0 / the e-stop value), V."""
        return self._output_v

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def watchdog_running(self) -> bool:
        """Armed and a valid command has arrived since arming: the watchdog is timing."""
        return self._armed and self._last_valid_cmd_s is not None

    @property
    def estop_latched(self) -> bool:
        return self._estop

    @property
    def faulted(self) -> bool:
        return self._fault

    # -------------------------------------------------------------- transitions
    def arm(self, now_s: float) -> tuple[bool, str]:
        """Enable the output.

        Refused while the e-stop is latched or a fault is active. The target
        starts at 0 V: only a command received after arming moves the output.
        Arming starts the watchdog: it runs from the first valid command
        received after ``now_s`` (:attr:`watchdog_running`).

        Returns
        -------
        (bool, str)
            Success and a human-readable message.
        """
        if self._estop:
            return False, "refused: emergency stop latched (call reset first)"
        if self._fault:
            return False, f"refused: fault active ({self._fault_reason}); call reset first"
        if not (_is_real_number(now_s) and math.isfinite(now_s)):
            return False, "refused: invalid time"
        if self._armed:
            return True, "already armed"
        self._armed = True
        self._requested_v = 0.0
        self._target_v = 0.0
        self._last_valid_cmd_s = None   # the watchdog waits for the first valid command
        return True, "armed"

    def disarm(self) -> tuple[bool, str]:
        """Disable the output: the target becomes 0 V, ramped at the discharge rate."""
        was = self._armed
        self._armed = False
        self._target_v = 0.0
        return True, "disarmed" if was else "already disarmed"

    def estop(self) -> tuple[bool, str]:
        """Latch the emergency stop: disarm and set the output to 0 V at once."""
        self._estop = True
        self._armed = False
        self._target_v = 0.0
        self._output_v = 0.0
        return True, "emergency stop latched; output 0 V"

    def reset(self) -> tuple[bool, str]:
        """Clear the e-stop latch and any fault. The guard stays disarmed."""
        had = self._estop or self._fault
        self._estop = False
        self._fault = False
        self._armed = False
        self._target_v = 0.0
        return True, "reset; disarmed" if had else "nothing to reset; disarmed"

    def fault(self, reason: str) -> None:
        """Raise a fault: disarm, ramp to 0 V, refuse arming until :meth:`reset`."""
        self._fault = True
        self._fault_reason = str(reason) or "fault"
        self._armed = False
        self._target_v = 0.0

    def set_command_publishers(self, count: int) -> None:
        """Record how many publishers are seen on the command topic."""
        self._publishers = max(0, int(count))

    def reconfigure(self, config: GuardConfig) -> tuple[bool, str]:
        """Replace the limits; only allowed while disarmed."""
        if not isinstance(config, GuardConfig):
            return False, "config must be a GuardConfig"
        if self._armed:
            return False, "refused: disarm before changing output limits"
        self._config = config
        return True, "limits updated"

    # ----------------------------------------------------------------- inputs
    def _check_watchdog(self, now_s: float) -> None:
        if self._armed and self._last_valid_cmd_s is not None:
            age = now_s - self._last_valid_cmd_s
            if age > self._config.watchdog_timeout_s:
                self.fault(
                    f"watchdog: no valid command for {age * 1e3:.1f} ms "
                    f"(timeout {self._config.watchdog_timeout_s * 1e3:.1f} ms)"
                )

    def command(self, voltage_v, now_s: float) -> CommandResult:
        """Submit a voltage command.

        Parameters
        ----------
        voltage_v : float
            Requested amplifier output, V. Must be a finite real number (not a
            bool, string or sequence).
        now_s : float
            Time of reception, s.

        Returns
        -------
        CommandResult
            Rejected commands leave the target unchanged and do not feed the
            watchdog. Accepted commands outside the limit are clamped.
        """
        if not (_is_real_number(now_s) and math.isfinite(now_s)):
            return self._reject("invalid reception time")
        self._check_watchdog(now_s)
        if not _is_real_number(voltage_v):
            return self._reject(f"wrong type {type(voltage_v).__name__}")
        voltage_v = float(voltage_v)
        if not math.isfinite(voltage_v):
            return self._reject(f"non-finite voltage {voltage_v!r}")
        if self._config.single_publisher_only and self._publishers > 1:
            return self._reject(
                f"{self._publishers} publishers on the command topic "
                "(single_publisher_only)"
            )
        limit = self._config.voltage_limit_v
        clamped = min(max(voltage_v, -limit), limit)
        self._requested_v = clamped
        self._last_note_warn = clamped != voltage_v
        if not self._armed:
            note = ("e-stop latched" if self._estop else
                    "fault active" if self._fault else "not armed")
            return CommandResult(True, f"{note}: output held at 0 V", 0.0)
        self._last_valid_cmd_s = now_s
        self._target_v = clamped
        reason = f"clamped to +-{limit:g} V" if self._last_note_warn else ""
        return CommandResult(True, reason, clamped)

    def _reject(self, reason: str) -> CommandResult:
        self._rejected += 1
        self._last_note_warn = True
        return CommandResult(False, reason, self._target_v)

    def update(self, now_s: float) -> float:
        """Advance the output to ``now_s`` and return the voltage to apply, V.

        The output moves towards the target (the last accepted command when
        armed, else 0 V) by at most ``rate * dt``, where the rate is the
        effective slew rate (or the discharge rate towards 0 V when not armed).
        A time that goes backwards gives ``dt = 0``; a non-finite time faults
        and returns 0 V.
        """
        if not (_is_real_number(now_s) and math.isfinite(now_s)):
            self.fault("invalid time passed to update()")
            self._output_v = 0.0
            return 0.0
        now_s = float(now_s)
        self._check_watchdog(now_s)
        if not self._armed:
            self._target_v = 0.0
        if self._estop:
            self._output_v = 0.0
        dt = 0.0 if self._last_update_s is None else max(0.0, now_s - self._last_update_s)
        if self._last_update_s is None or now_s > self._last_update_s:
            self._last_update_s = now_s
        rate = (self._config.effective_slew_v_per_s if self._armed
                else self._config.effective_discharge_v_per_s)
        step = rate * dt
        delta = self._target_v - self._output_v
        if abs(delta) <= step:
            self._output_v = self._target_v
        else:
            self._output_v += math.copysign(step, delta)
        # Belt and braces: never outside the limit, whatever happened before.
        limit = self._config.voltage_limit_v
        self._output_v = min(max(self._output_v, -limit), limit)
        return self._output_v

    # ----------------------------------------------------------------- output
    def status(self) -> GuardStatus:
        """Snapshot of the state, fields as in ``OutputStatus.msg``.

        ``level`` is ERROR while the e-stop is latched or a fault is active,
        WARN when the last command was rejected or clamped, else OK.
        """
        if self._estop or self._fault:
            level = STATUS_ERROR
        elif self._last_note_warn:
            level = STATUS_WARN
        else:
            level = STATUS_OK
        return GuardStatus(
            level=level,
            armed=self._armed,
            estop_latched=self._estop,
            fault=self._fault,
            fault_reason=self._fault_reason,
            requested_voltage_v=self._requested_v,
            output_voltage_v=self._output_v,
            voltage_limit_v=self._config.voltage_limit_v,
            slew_limit_v_per_s=self._config.effective_slew_v_per_s,
            command_publishers=self._publishers,
            rejected_commands=self._rejected,
        )
