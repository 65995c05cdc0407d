"""hasel_ros.spin's SIGINT/SIGTERM handler (issue 27): a repeated SIGINT while stopping
(``ros2 launch``'s own, after the terminal's) leaves the context valid for the node's
exit step; a SIGTERM while stopping (launch's escalation) or Ctrl-C again and again
shuts it down at once, so a process still ends."""
import os
import signal
import time

import pytest

from hasel_ros import spin


class FakeContext:
    def __init__(self):
        self.shutdowns = 0

    def try_shutdown(self):
        self.shutdowns += 1


@pytest.fixture
def handler_ctx():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    ctx = FakeContext()
    spin.stop_requested.clear()
    spin.signals_received.clear()
    assert spin.install_shutdown_handler(ctx)
    yield ctx
    spin.cancel_forced_shutdown()
    spin.stop_requested.clear()
    spin.signals_received.clear()
    spin.stop_signal = None
    for s, h in saved.items():
        signal.signal(s, h)


def _send(signals):
    for sig in signals:
        os.kill(os.getpid(), sig)
        time.sleep(0.01)          # the Python handler runs between bytecodes


@pytest.mark.parametrize("signals, shutdowns", [
    ((signal.SIGINT,), 0),                                   # Ctrl-C: stop, context kept
    ((signal.SIGINT, signal.SIGINT), 0),                     # ros2 launch: terminal + launch
    ((signal.SIGTERM,), 0),                                  # a plain kill: stop, context kept
    ((signal.SIGINT, signal.SIGTERM), 1),                    # launch's escalation: at once
    ((signal.SIGINT, signal.SIGINT, signal.SIGTERM), 1),
    ((signal.SIGINT, signal.SIGINT, signal.SIGINT), 1),      # Ctrl-C again and again
    ((signal.SIGTERM, signal.SIGTERM), 1),
])
def test_repeated_signals_while_stopping(handler_ctx, signals, shutdowns):
    _send(signals)
    assert spin.stop_requested.is_set()
    assert spin.stop_signal == signals[0]
    assert handler_ctx.shutdowns == shutdowns, (signals, handler_ctx.shutdowns)


def test_the_fallback_still_shuts_a_loop_down_that_never_returns(handler_ctx, monkeypatch):
    """The bounded way out of a loop that ignores the stop: the fallback timer."""
    monkeypatch.setattr(spin, "FORCED_SHUTDOWN_S", 0.05)
    _send((signal.SIGINT, signal.SIGINT))
    time.sleep(0.3)
    assert handler_ctx.shutdowns == 1


def test_a_late_sigint_after_the_node_is_gone_does_not_change_the_exit(handler_ctx):
    """rclpy's shutdown restores Python's KeyboardInterrupt handler; launch's second
    SIGINT arriving then must not end a clean exit with -2."""
    _send((signal.SIGINT,))
    assert spin.install_exit_handler()
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN    # survives finalisation
    _send((signal.SIGINT,))                 # would raise KeyboardInterrupt without it
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL   # the way out stays
