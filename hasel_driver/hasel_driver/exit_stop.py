"""The driver's way out: drive and hold 0 V on the DAC, then close the link. No ROS.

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

__all__ = ["ExitOutcome", "drive_zero_and_close"]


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
        return (f"exit ({reason}): 0 V NOT confirmed -- last value the DAQ acknowledged: "
                f"{self.last_acknowledged_v} V{tried}; only its own watchdog can zero it now -- "
                "check the amplifier")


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
