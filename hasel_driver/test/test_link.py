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


# ---------------------------------------------------------------- riding through a late answer
class TimedDaq(Backend):
    """A DAQ on a simulated clock: each request takes ``latency_s``; the requests whose
    index is in ``late`` are not answered within ``timeout_s`` (the backend closes the
    connection, as ModbusDaqBackend does); ``lost`` of those never reached the DAQ. It
    keeps the device watchdog's view: when the DAQ last received a request, and whether
    a silence above ``watchdog_s`` zeroed the DAC before a later write."""

    def __init__(self, late=(), lost=(), latency_s=0.001, timeout_s=0.1, watchdog_s=0.2,
                 refuse=False):
        self.t, self.n, self.connects = 0.0, 0, 0
        self.late, self.lost, self.refuse = set(late), set(lost), refuse
        self.latency_s, self.timeout_s, self.watchdog_s = latency_s, timeout_s, watchdog_s
        self.last_rx, self.zeroed_then_written, self.dac = 0.0, 0, 0.0

    def connect(self):
        if self.refuse:
            raise BackendError("connection refused")
        self.connects += 1
        self.t += self.latency_s

    def _request(self, value=None):
        i, self.n = self.n, self.n + 1
        if i not in self.lost:
            if self.t - self.last_rx > self.watchdog_s:      # the device watchdog fired
                self.dac = 0.0
                if value:
                    self.zeroed_then_written += 1            # a step up from a zeroed DAC
            self.last_rx = self.t
            if value is not None:
                self.dac = value
        if i in self.late:
            self.t += self.timeout_s
            raise BackendError("read failed: Modbus Error: No response received")
        self.t += self.latency_s

    def write_voltage(self, v):
        self._request(v)
        return v

    def read(self):
        self._request()
        return Sample(0.01, True, self.dac, 0.0, True)

    def close(self):
        pass


def up_link(daq, ride_s=0.15):
    link = DacLink(daq, reconnect_period_s=0.5, ride_through_s=ride_s, clock=lambda: daq.t)
    assert link.connect(daq.t) is None
    return link


def test_one_late_answer_is_ridden_through_on_a_fresh_connection():
    daq = TimedDaq(late={4})                   # the write of the third exchange
    link = up_link(daq)
    for _ in range(5):
        assert link.exchange(2000.0).voltage_v == 2000.0
    assert link.ridden_through == 1 and "No response" in link.last_miss
    assert daq.connects == 2                   # the first, and one fresh connection
    assert link.up and link.unacknowledged_v == 0.0 and link.last_written_v == 2000.0


def test_a_second_miss_beyond_the_ride_through_is_a_lost_link():
    daq = TimedDaq(late={2, 3})                # the retry is late too: 0.2 s without an answer
    link = up_link(daq)
    link.exchange(2000.0)
    with pytest.raises(BackendError, match="No response"):
        link.exchange(2000.0)
    assert link.ridden_through == 1 and link.unacknowledged_v == 2000.0


def test_a_refused_reconnect_is_a_lost_link():
    daq = TimedDaq(late={2})
    link = up_link(daq)
    link.exchange(1000.0)
    daq.refuse = True
    with pytest.raises(BackendError, match="refused"):
        link.exchange(1000.0)


@pytest.mark.parametrize("ride_s, first_miss", [(0.0, 4), (0.15, 0), (0.15, 1)])
def test_no_ride_through_when_off_or_before_a_first_answer(ride_s, first_miss):
    # off; or the very first exchange on a link (nothing answered yet to measure from)
    daq = TimedDaq(late={first_miss})
    link = up_link(daq, ride_s)
    with pytest.raises(BackendError):
        for _ in range(3):
            link.exchange(500.0)
    assert link.ridden_through == 0


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_ride_through_outside_its_range_is_refused(bad):
    with pytest.raises(ValueError, match="ride_through_s"):
        DacLink(TimedDaq(), 0.5, ride_through_s=bad)


@pytest.mark.parametrize("seed", range(6))
def test_a_ride_through_never_writes_into_a_dac_its_watchdog_zeroed(seed):
    # random late and lost requests, random latencies up to 20 ms, timeouts 50-150 ms:
    # whatever the pattern, every exchange that returns was sent while the device
    # watchdog (0.2 s after the DAQ's last received request) had not fired, so the DAC
    # never steps back up from a zeroed state; and a miss is ridden through at least once
    import numpy as np
    rng = np.random.default_rng(seed)
    late = set(np.flatnonzero(rng.random(4000) < 0.03).tolist())
    lost = {i for i in late if rng.random() < 0.5}
    daq = TimedDaq(late=late, lost=lost, latency_s=float(rng.uniform(0.0005, 0.02)),
                   timeout_s=float(rng.uniform(0.05, 0.15)))
    link, ok, faulted = up_link(daq), 0, False
    while daq.n < 3000:
        try:   # after a lost link the driver's guard writes 0 V until reset + arm
            link.exchange(0.0 if faulted else float(rng.uniform(100.0, 9000.0)))
            ok, faulted = ok + 1, False      # (the operator re-arms at once here)
        except BackendError:
            faulted = True
            link.drop(daq.t)
            daq.t += 0.5
            assert link.connect(daq.t) is None    # (the next exchange is a first one)
    assert daq.zeroed_then_written == 0
    assert ok > 500
    # a late write answered within the ride-through: previous exchange (2 requests),
    # this write's timeout, one more request
    if 3 * daq.latency_s + daq.timeout_s < 0.15:
        assert link.ridden_through > 0
