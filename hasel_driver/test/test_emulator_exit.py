"""hasel_daq_emulator as a process: a clean exit on SIGINT/SIGTERM (code 0, no traceback,
also from the model plant's child process), no orphaned plant after a SIGKILL, and the
tools of the fault-injection benchmark (live write log, stdin link faults, late answers)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hasel_driver.backend import BackendError
from hasel_driver.emulator import DaqEmulator, FirstOrderPlant
from hasel_driver.modbus_daq import DaqConfig, ModbusDaqBackend

YAML = Path(__file__).resolve().parents[1] / "config" / "labjack_t7.yaml"
EXE = Path(sys.executable).parent / "hasel_daq_emulator"


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(tmp_path, *extra, stdin=subprocess.DEVNULL):
    log = open(tmp_path / "emulator.log", "wb")
    port = _free_port()
    proc = subprocess.Popen([str(EXE), "--port", str(port), *extra], stdout=log,
                            stderr=subprocess.STDOUT, stdin=stdin, start_new_session=True)
    deadline = time.monotonic() + 120
    while b"listening" not in (tmp_path / "emulator.log").read_bytes():
        assert proc.poll() is None, (tmp_path / "emulator.log").read_text()
        assert time.monotonic() < deadline, "emulator did not start"
        time.sleep(0.05)
    return proc, port


def _children(pid):
    found = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        found.update(int(c) for c in text.split())
    return found


@pytest.mark.skipif(not EXE.exists(), reason="hasel_daq_emulator not installed (scripts/setup.sh)")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_ends_the_emulator_cleanly(tmp_path, sig):
    # the model plant runs in a child process: a Ctrl-C reaches the whole process
    # group, and the child's KeyboardInterrupt used to print a traceback
    proc, _ = _start(tmp_path, "--plant", "model")
    time.sleep(0.3)
    os.killpg(proc.pid, sig)       # as a terminal's Ctrl-C: the whole group
    rc = proc.wait(30)
    out = (tmp_path / "emulator.log").read_text()
    assert rc == 0, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    assert "stopped" in out


@pytest.mark.skipif(not EXE.exists(), reason="hasel_daq_emulator not installed (scripts/setup.sh)")
def test_sigkill_leaves_no_plant_process(tmp_path):
    proc, _ = _start(tmp_path, "--plant", "model")
    plants = _children(proc.pid)
    assert plants, "the model plant should run in a child process"
    proc.send_signal(signal.SIGKILL)      # the emulator only, as a crash
    proc.wait(10)
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{c}").exists() and "Z" not in _state(c) for c in plants):
        assert time.monotonic() < deadline, "the plant process outlived its emulator"
        time.sleep(0.05)


def _state(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return "Z"


@pytest.mark.skipif(not EXE.exists(), reason="hasel_daq_emulator not installed (scripts/setup.sh)")
def test_live_write_log_and_stdin_cut(tmp_path):
    log = tmp_path / "writes.csv"
    proc, port = _start(tmp_path, "--plant", "first-order", "--write-log", str(log),
                        "--stdin-commands", stdin=subprocess.PIPE)
    try:
        daq = ModbusDaqBackend(DaqConfig.from_yaml(YAML, port=port))
        daq.connect()
        daq.write_voltage(1500.0)     # exact in float32 (1.5 V at the DAC)
        deadline = time.monotonic() + 10
        while ",1500," not in (log.read_text() if log.exists() else ""):
            assert time.monotonic() < deadline, "the write never reached the live log"
            time.sleep(0.02)
        t_written = float(log.read_text().splitlines()[-1].split(",")[0])
        assert abs(t_written - time.monotonic()) < 10.0     # the monotonic clock of this host
        proc.stdin.write(b"cut 30\n")
        proc.stdin.flush()
        deadline = time.monotonic() + 10
        while b"cut 30: done" not in (tmp_path / "emulator.log").read_bytes():
            assert time.monotonic() < deadline
            time.sleep(0.02)
        with pytest.raises(BackendError):
            daq.write_voltage(0.0)
            daq.write_voltage(0.0)
        daq.close()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(30) == 0


def test_delayed_answers_take_effect_but_time_out_the_client():
    emu = DaqEmulator(DaqConfig.from_yaml(YAML), FirstOrderPlant(), port=0).start()
    try:
        daq = ModbusDaqBackend(DaqConfig.from_yaml(YAML, port=emu.port))   # timeout 0.1 s
        daq.connect()
        daq.write_voltage(500.0)
        emu.delay(5.0, 0.3)
        with pytest.raises(BackendError):
            daq.write_voltage(700.0)
        deadline = time.monotonic() + 5
        while emu.writes()[-1].voltage_v != pytest.approx(700.0):
            assert time.monotonic() < deadline, "the delayed write never took effect"
            time.sleep(0.01)
        n = len(emu.writes())
        assert [w.voltage_v for w in emu.writes_since(n - 2)] == pytest.approx([500.0, 700.0])
        daq.close()
    finally:
        emu.stop()
