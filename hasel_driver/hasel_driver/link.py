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

:meth:`DacLink.exchange` is the loop's write + read. A request the DAQ does not answer
in time (the backend closes that connection: a late answer must never be read as the
next one's) is **ridden through**: sent again at once on a fresh connection, as long as
the last acknowledged exchange was *sent* less than ``ride_through_s`` ago. The DAQ
received that exchange no earlier than it was sent, so a retry sent within
``ride_through_s`` reaches a DAQ whose device watchdog (0.2 s on the shipped T7 set-up)
has not yet zeroed the DAC, provided ``ride_through_s`` stays below that watchdog by more
than the network's transit time: the output never steps back up from a zeroed DAC. A
refused connection, or a miss beyond ``ride_through_s``, is a lost link (the driver
faults, as before). ``ride_through_s = 0`` makes every miss a lost link.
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
    ride_through_s : float
        A failed exchange is retried on a fresh connection while the last acknowledged
        one was sent less than this long ago, s (module docstring); 0: never.
    clock : callable
        Monotonic time, s (tests pass their own).
    """

    def __init__(self, backend: Backend, reconnect_period_s: float,
                 ride_through_s: float = 0.0, clock=time.monotonic):
        if not 0.0 <= float(ride_through_s) < 1.0:
            raise ValueError(f"ride_through_s must be in [0, 1) s (below the DAQ's device "
                             f"watchdog), got {ride_through_s!r}")
        self.backend = backend
        self.reconnect_period_s = float(reconnect_period_s)
        self.ride_through_s = float(ride_through_s)
        self.clock = clock
        #: when the last acknowledged exchange was sent (None: none since the link came up)
        self.last_ack_sent_s: float | None = None
        #: requests the DAQ did not answer in time that were ridden through, and the last one's error
        self.ridden_through = 0
        self.last_miss = ""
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
        self.last_ack_sent_s = None     # a ride-through needs an exchange on this link first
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

    def exchange(self, volts: float):
        """Write ``volts`` and read a sample, riding through a late answer (module
        docstring); raises BackendError when the link is lost."""
        miss: BackendError | None = None
        while True:
            sent = self.clock()
            if miss is not None and not self._may_retry(sent):
                raise miss               # the retry would be sent too late: a lost link
            try:
                self.write(volts)
                sample = self.backend.read()
            except BackendError as exc:
                if not self._may_retry(self.clock()):
                    raise
                miss = exc
                self.ridden_through += 1
                self.last_miss = str(exc)
                self.backend.connect()      # refused: a lost link (BackendError out)
                continue
            self.last_ack_sent_s = sent
            return sample

    def _may_retry(self, now_s: float) -> bool:
        return (self.last_ack_sent_s is not None
                and now_s - self.last_ack_sent_s < self.ride_through_s)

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
