"""The driver's link without ROS: acknowledged writes, retries, and an exit that writes
and holds 0 V or honestly says it is not confirmed."""
import pytest

from hasel_driver.backend import Backend, BackendError, Sample
from hasel_driver.link import DacLink, drive_zero_and_close


class Dac(Backend):
    """A DAC whose link can be up, down for good, or down from a given write on."""

    def __init__(self, up=True, fail=False):
        self.up, self.fail, self.writes, self.closed = up, fail, [], 0
        self.t = 0.0

    def connect(self):
        if self.fail:
            raise BackendError("connection refused")
        self.up = True

    def read(self):
        return Sample(0.0, True, 0.0, 0.0, True)

    def write_voltage(self, v):
        if self.fail or not self.up:
            raise BackendError("link down")
        self.writes.append((self.t, v))
        return v

    def close(self):
        self.closed += 1
        self.up = False


def run(dac, **kw):
    def sleep(dt):
        dac.t += dt
    return drive_zero_and_close(dac, clock=lambda: dac.t, sleep=sleep, **kw)


def test_zero_written_and_held_then_closed():
    dac = Dac()
    out = run(dac, link_up=True, last_written_v=3000.0, hold_s=0.2, period_s=0.01)
    assert out.written and out.zero_confirmed and "output at 0 V" in out.message("SIGINT")
    assert all(v == 0.0 for _, v in dac.writes)
    assert dac.writes[-1][0] - dac.writes[0][0] >= 0.2 - 1e-9
    assert dac.closed == 1


def test_link_down_reconnects_to_write_zero():
    dac = Dac(up=False)
    out = run(dac, link_up=False, last_written_v=None, hold_s=0.05, period_s=0.01)
    assert out.written and dac.writes[0][1] == 0.0


@pytest.mark.parametrize("last, confirmed", [(0.0, True), (3000.0, False), (None, False)])
def test_link_gone_at_exit_is_reported_honestly(last, confirmed):
    dac = Dac(fail=True)
    out = run(dac, link_up=True, last_written_v=last, hold_s=0.2, period_s=0.01)
    assert not out.written and out.zero_confirmed is confirmed
    assert out.first_error == "link down"
    msg = out.message("SIGINT")
    assert ("NOT confirmed" in msg) is (not confirmed)
    if confirmed:
        assert "last value it acknowledged was 0 V" in msg
    elif last is None:     # no DAQ ever answered: say so, never "acknowledged: None V"
        assert "None" not in msg and "never acknowledged" in msg
    else:
        assert f"{last} V" in msg
    assert dac.closed == 1


def test_a_failed_nonzero_write_after_the_last_zero_is_not_confirmed():
    # the last acknowledged value was 0 V, but a 2 kV write failed afterwards: it may
    # have reached the DAC before the link broke, so 0 V cannot be claimed
    out = run(Dac(fail=True), link_up=True, last_written_v=0.0, unacknowledged_v=2000.0,
              hold_s=0.05, period_s=0.01)
    assert not out.zero_confirmed
    assert "2000 V was sent unacknowledged" in out.message("SIGTERM")


def test_link_tracks_acknowledged_and_failed_writes_and_retries():
    dac = Dac(up=False)
    link = DacLink(dac, reconnect_period_s=0.5)
    dac.fail = True
    assert link.connect(1.0) == "connection refused" and not link.up
    assert not link.reconnect_due(1.4) and link.reconnect_due(1.5)
    dac.fail = False
    assert link.connect(1.5) is None and link.up
    assert link.write(1500.0) == 1500.0 and link.last_written_v == 1500.0
    link.write(0.0)
    dac.up = False                      # the link breaks under a 900 V write
    with pytest.raises(BackendError):
        link.write(900.0)
    assert link.last_written_v == 0.0 and link.unacknowledged_v == 900.0
    link.drop(2.0)
    assert not link.up and dac.closed == 1 and link.reconnect_due(2.5)
    dac.fail = True
    out = link.stop(hold_s=0.05, period_s=0.01)
    assert not out.zero_confirmed and "900 V was sent unacknowledged" in out.message("SIGINT")
    dac.fail, dac.up = False, True
    link.last_written_v = 700.0
    assert link.stop(hold_s=0.0, period_s=0.01).written and link.last_written_v == 0.0
