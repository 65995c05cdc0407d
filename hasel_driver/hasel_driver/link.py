"""The driver's link to its hardware: connection state, acknowledged writes, and the way
out (drive and hold 0 V, then close). No ROS.

:class:`DacLink` wraps the :class:`~hasel_driver.backend.Backend`: whether the link is
up, when to retry, the last value the DAC acknowledged and any value whose write
failed (it may still have reached the DAC).

:func:`drive_zero_and_close` is what the driver node runs on every exit (a signal, a
shutdown, an exception in a callback), after latching the guard's e-stop. It reports
honestly whether 0 V is known to be on the DAC:

* **written**: 0 V was written (and re-written for ``hold_s``) and acknowledged;
* **last acknowledged**: the link went away at the same moment (Ctrl-C of a launch
  that also stops the DAQ side, a cable pulled), no write succeeded, but the last
  value the DAC acknowledged before was 0 V and no write of another value was
  attempted after it (a write that failed may still have reached the DAC), so 0 V
  is what the DAC holds;
* **not confirmed**: neither; the DAC may hold the last non-zero value until the
  DAQ's own watchdog zeroes it (``docs/driver.md``). Exit code 2.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from .backend import Backend, BackendError

__all__ = ["DacLink", "ExitOutcome", "drive_zero_and_close"]


@dataclass(frozen=True)
class ExitOutcome:
    """How the exit left the output."""

    written: bool                       # 0 V written during the exit
    last_acknowledged_v: float | None   # the DAC's last acknowledged value, V
    unacknowledged_v: float = 0.0       # largest |value| of a failed write after it, V
    first_error: str = ""

    @property
    def zero_confirmed(self) -> bool:
        """0 V is known to be on the DAC: written now, or acknowledged last with no other
        value attempted since."""
        return self.written or (self.last_acknowledged_v == 0.0
                                and self.unacknowledged_v == 0.0)

    def message(self, reason: str) -> str:
        if self.written:
            return f"exit ({reason}): output at 0 V"
        if self.zero_confirmed:
            return (f"exit ({reason}): output at 0 V (the DAQ link went away; the last value it "
                    "acknowledged was 0 V)")
        tried = (f", then {self.unacknowledged_v:g} V was sent unacknowledged"
                 if self.unacknowledged_v else "")
        if self.last_acknowledged_v is None:
            # no write ever succeeded (no DAQ listening since the start): the DAC holds
            # whatever it held before this driver started (its power-on value, or what a
            # previous process left on it)
            acked = ("the DAQ never acknowledged a write of this driver (no link since the "
                     "start), so the DAC holds what it held before")
        else:
            acked = f"last value the DAQ acknowledged: {self.last_acknowledged_v} V"
        return (f"exit ({reason}): 0 V NOT confirmed -- {acked}{tried}; only its own watchdog "
                "can zero it now -- check the amplifier")


def drive_zero_and_close(backend: Backend, link_up: bool, last_written_v: float | None,
                         hold_s: float, period_s: float, unacknowledged_v: float = 0.0,
                         min_attempts: int = 3, clock=time.monotonic,
                         sleep=time.sleep) -> ExitOutcome:
    """Write 0 V (reconnecting if the link is down) until ``hold_s`` has passed and it
    was written at least once, or ``min_attempts`` writes failed; then close the link.

    ``last_written_v`` is the value the DAC acknowledged last before the exit,
    ``unacknowledged_v`` the largest |value| of a write that failed after it (0: none).
    """
    written, attempts, error = False, 0, ""
    deadline = clock() + max(float(hold_s), 0.0)
    while True:
        try:
            if not link_up:
                backend.connect()
                link_up = True
            last_written_v = backend.write_voltage(0.0)
            written = True
        except BackendError as exc:
            link_up = False
            attempts += 1
            error = error or str(exc)
        if clock() >= deadline and (written or attempts >= min_attempts):
            break
        sleep(period_s)
    try:
        backend.close()
    except Exception:
        pass
    return ExitOutcome(written, last_written_v, 0.0 if written else abs(unacknowledged_v), error)


class DacLink:
    """The backend plus what the driver must know about the link to it.

    Parameters
    ----------
    backend : Backend
    reconnect_period_s : float
        Retry period after the link is lost or a connect fails, s.
    """

    def __init__(self, backend: Backend, reconnect_period_s: float):
        self.backend = backend
        self.reconnect_period_s = float(reconnect_period_s)
        self.up = False
        #: the last value the DAC acknowledged (None: none yet), V
        self.last_written_v: float | None = None
        #: largest |value| of a failed write since the last acknowledged one, V
        self.unacknowledged_v = 0.0
        self.next_reconnect_s = 0.0

    def connect(self, now_s: float) -> str | None:
        """Open the link; None when up, else the error (and the next retry is scheduled)."""
        try:
            self.backend.connect()
        except BackendError as exc:
            self.up = False
            self.next_reconnect_s = now_s + self.reconnect_period_s
            return str(exc)
        self.up = True
        return None

    def reconnect_due(self, now_s: float) -> bool:
        return not self.up and now_s >= self.next_reconnect_s

    def write(self, volts: float) -> float:
        """Program ``volts``; raises BackendError (the value counts as unacknowledged)."""
        try:
            self.last_written_v = self.backend.write_voltage(volts)
        except BackendError:
            self.unacknowledged_v = max(self.unacknowledged_v, abs(float(volts)))
            raise
        self.unacknowledged_v = 0.0
        return self.last_written_v

    def read(self):
        return self.backend.read()

    def drop(self, now_s: float) -> None:
        """The link is lost: close it (quietly) and schedule the retry."""
        self.up = False
        try:
            self.backend.close()
        except Exception:
            pass
        self.next_reconnect_s = now_s + self.reconnect_period_s

    def stop(self, hold_s: float, period_s: float) -> ExitOutcome:
        """The way out (:func:`drive_zero_and_close`); the link is closed afterwards."""
        out = drive_zero_and_close(self.backend, self.up, self.last_written_v, hold_s, period_s,
                                   unacknowledged_v=self.unacknowledged_v)
        self.up = False
        self.last_written_v, self.unacknowledged_v = out.last_acknowledged_v, out.unacknowledged_v
        return out
