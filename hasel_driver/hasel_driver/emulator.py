"""Emulator of the Modbus TCP DAQ, for tests and benchmarks. Imports no ROS.

A pymodbus TCP server on loopback that exposes the register map of a
:class:`~hasel_driver.modbus_daq.DaqConfig`. Its analog inputs are computed
from a plant model driven (zero-order hold) by the voltage its DAC programs;
every DAC write is recorded with its arrival time, so tests can check that no
value outside the limits ever reached the "hardware".

It can cut its connections (and refuse new ones for a while) to test link
loss, and can model a device-side communication watchdog (a T7 can be set up
to drive its DAC to a safe value when the host stops talking to it).

Command line (for running a driver against it by hand)::

    hasel_daq_emulator --port 5020 [--config labjack_t7.yaml] [--plant model|first-order]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import os
import signal
import threading
import time
from dataclasses import dataclass

from .modbus_daq import DaqConfig, decode_float32, encode_float32, quiet_pymodbus_logging

__all__ = ["DacWrite", "DaqEmulator", "FirstOrderPlant", "ProcessPlant", "make_plant",
           "plant_for_emulator", "main"]


@dataclass(frozen=True, slots=True)   # no __dict__: a 600 s run keeps ~300k of them
class DacWrite:
    """One value that reached the emulated DAC.

    Attributes
    ----------
    t_s : float
        ``time.monotonic()`` at arrival, s.
    dac_v : float
        DAC volts written.
    voltage_v : float
        Actuator volts it programs (``dac_v`` through the amplifier gain).
    source : str
        ``"modbus"`` for a client write, ``"device_watchdog"`` for the
        emulated device-side watchdog.
    """

    t_s: float
    dac_v: float
    voltage_v: float
    source: str = "modbus"


class FirstOrderPlant:
    """Stand-in plant: tip follows ``gain * U**2`` with a first-order lag.

    Same interface as ``hasel_model.Plant`` (``advance``, ``tip_m``,
    ``voltage_v``, ``current_a``, ``time_s``), used when hasel_model is not
    installed and in fast unit tests.
    """

    def __init__(self, gain_m_per_v2: float = 2e-10, tau_s: float = 0.05,
                 capacitance_f: float = 1e-9):
        self.gain = gain_m_per_v2
        self.tau = tau_s
        self.capacitance = capacitance_f
        self.tip_m = 0.0
        self.voltage_v = 0.0
        self.current_a = 0.0
        self.time_s = 0.0

    def advance(self, voltage_v: float, duration_s: float) -> None:
        if duration_s <= 0:
            return
        target = self.gain * voltage_v * voltage_v
        self.tip_m = target + (self.tip_m - target) * math.exp(-duration_s / self.tau)
        self.current_a = self.capacitance * (voltage_v - self.voltage_v) / duration_s
        self.voltage_v = voltage_v
        self.time_s += duration_s


def make_plant(kind: str = "auto"):
    """The plant behind the emulator -- the one place to change.

    ``"model"``: ``hasel_model.Plant(HaselModel(HaselParameters.default()),
    method="fast")`` (the compiled fast path the sim runs for a base model, ~20 us per
    ms of plant time; the structure-preserving DG at 1-3 ms per ms fell 3-4x behind
    real time next to a driver, EKF and controller on 2 cores, issue 19, and the
    closed loop then saw a plant 4x slower than the real one);
    ``"first-order"``: :class:`FirstOrderPlant`; ``"auto"``: the model when
    hasel_model provides it, else the stand-in. (In-process objects; the
    emulator runs the model in a child process, see :class:`ProcessPlant`.)
    """
    if kind in ("model", "auto"):
        try:
            from hasel_model import HaselModel, HaselParameters, Plant
        except ImportError:
            if kind == "model":
                raise
        else:
            return Plant(HaselModel(HaselParameters.default()), method="fast")
    if kind in ("first-order", "auto"):
        return FirstOrderPlant()
    raise ValueError(f"unknown plant kind {kind!r}")


def _plant_process_main(kind, u_in, out, stop, ready, max_step_s, period_s, duty,
                        parent_pid=None):
    """Child process of :class:`ProcessPlant`: advance the plant in real time.

    It ignores SIGINT: a Ctrl-C reaches the whole process group, and the parent
    stops the child through ``stop`` (a KeyboardInterrupt here printed a traceback
    on every Ctrl-C of ``hasel_daq_emulator``). It ends by itself when its parent
    is gone (a SIGKILL of the emulator must not leave a plant running).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    plant = make_plant(kind)
    out[:] = [float(plant.tip_m), float(plant.voltage_v), float(plant.current_a), 0.0]
    ready.set()
    t_prev = time.monotonic()
    sim_t = 0.0
    checked = t_prev
    while not stop.is_set():
        now = time.monotonic()
        if parent_pid is not None and now - checked > 0.2:
            checked = now
            if os.getppid() != parent_pid:
                return
        dt = now - t_prev
        if dt < period_s:
            time.sleep(period_s - dt)
            continue
        step = min(dt, max_step_s)  # slower than real time: drop time, do not lag
        c0 = time.perf_counter()
        plant.advance(float(u_in.value), step)
        cost = time.perf_counter() - c0
        sim_t += step
        if cost > 1e-4 and duty < 1.0:  # leave CPU for the emulator and the driver
            time.sleep(cost * (1.0 - duty) / duty)
            now = time.monotonic()
        t_prev = now
        out[:] = [float(plant.tip_m), float(plant.voltage_v), float(plant.current_a), sim_t]


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored in this process for the block (main thread only; else no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class ProcessPlant:
    """A plant run in a child process, paced by wall-clock time.

    The full hasel_model plant is far heavier than a Modbus request; in a
    thread of the emulator's process it would hold the interpreter lock and
    delay the protocol. Here it computes in its own process: :meth:`advance`
    only sets the held input voltage, and the properties read the latest
    state from shared memory.

    Parameters
    ----------
    kind : str
        Passed to :func:`make_plant` in the child.
    max_step_s : float
        Longest advance per step, s.
    period_s : float
        Step period when the plant keeps up with real time, s.
    duty : float
        Largest share of one core the child computes; it sleeps the rest.
    """

    def __init__(self, kind: str = "model", max_step_s: float = 0.02, period_s: float = 0.001,
                 duty: float = 0.5):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self._u = ctx.Value("d", 0.0, lock=False)
        self._out = ctx.Array("d", 4, lock=False)
        self._stop = ctx.Event()
        ready = ctx.Event()
        self._proc = ctx.Process(target=_plant_process_main, name=f"hasel-plant-{kind}",
                                 args=(kind, self._u, self._out, self._stop, ready,
                                       max_step_s, period_s, duty, os.getpid()), daemon=True)
        # the child starts with SIGINT ignored (inherited through exec), so that a
        # Ctrl-C during its start-up (imports, compilation) cannot interrupt it either
        with _sigint_ignored():
            self._proc.start()
        if not ready.wait(60.0):
            self.close()
            raise RuntimeError(f"plant process ({kind}) did not start")

    def advance(self, voltage_v: float, duration_s: float) -> None:
        self._u.value = float(voltage_v)

    @property
    def tip_m(self) -> float:
        return self._out[0]

    @property
    def voltage_v(self) -> float:
        return self._out[1]

    @property
    def current_a(self) -> float:
        return self._out[2]

    @property
    def time_s(self) -> float:
        return self._out[3]

    def close(self) -> None:
        self._stop.set()
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(2.0)


def plant_for_emulator(kind: str = "auto"):
    """Plant object for :class:`DaqEmulator` from a kind name.

    ``"first-order"`` runs in the emulator's thread; ``"model"`` (and
    ``"auto"`` when hasel_model provides a Plant) run in a :class:`ProcessPlant`.
    """
    if kind == "first-order":
        return FirstOrderPlant()
    if kind == "auto":
        try:
            from hasel_model import Plant  # noqa: F401
        except ImportError:
            return FirstOrderPlant()
    if kind in ("model", "auto"):
        return ProcessPlant("model")
    raise ValueError(f"unknown plant kind {kind!r}")


class DaqEmulator:
    """Modbus TCP server emulating the DAQ, run in a background thread.

    Parameters
    ----------
    config : DaqConfig
        Register map and scales (the same object the backend uses).
    plant : object or str, optional
        Plant with ``advance(voltage_v, duration_s)``, ``tip_m``,
        ``voltage_v``, ``current_a``, or a kind for :func:`plant_for_emulator`
        (``"model"``, ``"first-order"``, ``"auto"``, the default). A plant
        object with a ``close()`` method is closed by :meth:`stop`.
    host : str
        Bind address; loopback only by default.
    port : int
        0 picks a free port (see :attr:`port` after :meth:`start`).
    link_watchdog_s : float or None
        When set, emulate a device watchdog: after this long without any
        request, the DAC goes to ``offset_v`` (0 V at the amplifier).
    max_step_s : float
        Longest plant advance per step, s. The plant runs in its own thread,
        decoupled from the Modbus requests, so a plant slower than real time
        (the full hasel_model on a small machine) falls behind wall-clock time
        instead of delaying the protocol: the analog inputs then show the
        latest computed state.
    plant_period_s : float
        Plant step period when the plant keeps up with real time, s.
    plant_duty : float
        Largest share of time the plant thread computes (it sleeps the rest),
        so that the Modbus server thread always gets the interpreter lock
        promptly and answers well within the client's timeout.

    Examples
    --------
    >>> emu = DaqEmulator(DaqConfig(), port=0).start()   # doctest: +SKIP
    >>> emu.port, emu.writes()[-1].voltage_v             # doctest: +SKIP
    >>> emu.stop()                                        # doctest: +SKIP
    """

    def __init__(self, config: DaqConfig | None = None, plant=None, *, host: str = "127.0.0.1",
                 port: int = 0, link_watchdog_s: float | None = None, max_step_s: float = 0.02,
                 plant_period_s: float = 0.001, plant_duty: float = 0.5):
        self.config = config or DaqConfig()
        if plant is None or isinstance(plant, str):
            plant = plant_for_emulator(plant or "auto")
        self.plant = plant
        self.host = host
        self.port = port
        self.link_watchdog_s = link_watchdog_s
        self.max_step_s = max_step_s
        self.plant_period_s = plant_period_s
        self.plant_duty = plant_duty
        self._plant_time_s = 0.0
        self._plant_thread: threading.Thread | None = None
        self._plant_stop = threading.Event()
        self._lock = threading.Lock()
        self._writes: list[DacWrite] = []
        self._dac_v = self.config.dac.offset_v
        self._last_request_s = time.monotonic()
        self._requests = 0
        self._connections = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop_event: asyncio.Event | None = None
        self._listening = False
        self._link_down = False
        self._delay_until_s = 0.0
        self._delay_s = 0.0

    # ------------------------------------------------------------- records
    def writes(self) -> list[DacWrite]:
        """Copy of every DAC write so far, in arrival order."""
        with self._lock:
            return list(self._writes)

    def writes_since(self, index: int) -> list[DacWrite]:
        """The DAC writes from number ``index`` on (0: all), in arrival order; with
        :meth:`clear_writes` the numbering restarts."""
        with self._lock:
            return self._writes[index:]

    def clear_writes(self) -> None:
        with self._lock:
            self._writes.clear()

    @property
    def dac_v(self) -> float:
        """DAC volts currently held."""
        return self._dac_v

    @property
    def output_voltage_v(self) -> float:
        """Actuator volts currently programmed."""
        return self.config.dac.to_actuator(self._dac_v)

    @property
    def request_count(self) -> int:
        return self._requests

    @property
    def listening(self) -> bool:
        return self._listening

    # -------------------------------------------------------------- plant
    @property
    def plant_time_s(self) -> float:
        """Plant time simulated so far, s (behind wall-clock when the plant is slow)."""
        return self._plant_time_s

    def _plant_loop(self) -> None:
        t_prev = time.monotonic()
        while not self._plant_stop.is_set():
            now = time.monotonic()
            dt = now - t_prev
            if dt < self.plant_period_s:
                time.sleep(self.plant_period_s - dt)
                continue
            step = min(dt, self.max_step_s)  # a slow plant drops time rather than lagging
            volts = self.config.dac.to_actuator(self._dac_v)
            c0 = time.perf_counter()
            try:
                self.plant.advance(volts, step)
            except Exception as exc:
                self._error = exc
                return
            cost = time.perf_counter() - c0
            if cost > 1e-4:
                time.sleep(cost * (1.0 - self.plant_duty) / self.plant_duty)
            self._plant_time_s += step
            t_prev = now
            analog = self._analog_volts()
            with self._lock:
                self._analog = analog

    #: Analog-input saturation of the emulated ADC, V (a T7 reads about +-10.6 V at most).
    ADC_LIMIT_V = 10.6

    def _analog_volts(self) -> dict[int, float]:
        out = self._analog_volts_unclipped()
        lim = self.ADC_LIMIT_V
        return {a: (v if math.isnan(v) else min(max(v, -lim), lim)) for a, v in out.items()}

    def _analog_volts_unclipped(self) -> dict[int, float]:
        c = self.config
        out = {
            c.tip.address: c.tip.from_physical(float(self.plant.tip_m)),
            c.voltage_monitor.address: c.voltage_monitor.from_physical(float(self.plant.voltage_v)),
        }
        if c.current_monitor is not None:
            out[c.current_monitor.address] = c.current_monitor.from_physical(
                float(self.plant.current_a))
        return out

    def _set_dac(self, dac_v: float, now: float, source: str) -> None:
        with self._lock:
            self._dac_v = dac_v
            self._writes.append(DacWrite(now, dac_v, self.config.dac.to_actuator(dac_v), source))

    # ------------------------------------------------------ modbus action
    async def _action(self, function_code, start_address, address, count, registers,
                      set_values):
        if self._link_down:
            # a request already read from the socket when the link was cut: a cut
            # cable lets nothing through, so it never reaches the "hardware"
            from pymodbus.constants import ExcCodes
            return ExcCodes.GATEWAY_NO_RESPONSE
        try:
            result = self._handle(start_address, address, registers, set_values)
            if self._delay_s > 0.0 and time.monotonic() < self._delay_until_s:
                # a slow device: the request took effect, its answer comes late
                await asyncio.sleep(self._delay_s)
            return result
        except Exception as exc:
            import sys
            import traceback
            print(f"DaqEmulator: request failed: {exc!r}", file=sys.stderr)
            traceback.print_exc()
            from pymodbus.constants import ExcCodes
            return ExcCodes.DEVICE_FAILURE

    def _handle(self, start_address, address, registers, set_values):
        now = time.monotonic()
        self._last_request_s = now
        self._requests += 1
        wo = self.config.word_order
        dac_addr = self.config.dac.address
        if set_values is not None:
            # a write: record it when it covers the DAC float
            if address <= dac_addr and address + len(set_values) >= dac_addr + 2:
                i = dac_addr - address
                self._set_dac(decode_float32(set_values[i:i + 2], wo), now, "modbus")
            return None
        with self._lock:
            volts = self._analog
        for addr, v in volts.items():
            j = addr - start_address
            registers[j:j + 2] = encode_float32(v, wo)
        j = dac_addr - start_address
        registers[j:j + 2] = encode_float32(self._dac_v, wo)
        return None

    def _simdevice(self):
        from pymodbus.simulator import DataType, SimData, SimDevice

        addrs = [c.address for c in self.config.analog_channels()] + [self.config.dac.address]
        simdata = [SimData(address=a, count=2, values=0, datatype=DataType.REGISTERS)
                   for a in sorted(addrs)]
        return SimDevice(id=0, simdata=simdata, action=self._action)

    # ----------------------------------------------------------- lifecycle
    def start(self, timeout_s: float = 5.0) -> DaqEmulator:
        """Start serving in a background thread; returns self once listening."""
        self._thread = threading.Thread(target=self._run, name="daq-emulator", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError("DAQ emulator did not start")
        if self._error is not None:
            raise RuntimeError(f"DAQ emulator failed: {self._error}") from self._error
        return self

    def _run(self) -> None:
        quiet_pymodbus_logging()
        self._analog = self._analog_volts()
        self._plant_thread = threading.Thread(target=self._plant_loop, name="daq-emulator-plant",
                                              daemon=True)
        self._plant_thread.start()
        try:
            asyncio.run(self._main())
        except BaseException as exc:
            self._error = exc
            self._ready.set()

    async def _listen(self) -> None:
        from pymodbus.server import ModbusTcpServer

        self._server = ModbusTcpServer(self._device, address=(self.host, self.port),
                                       trace_connect=self._on_connect)
        await self._server.serve_forever(background=True)
        if self.port == 0:
            self.port = self._server.transport.sockets[0].getsockname()[1]
        self._listening = True

    def _on_connect(self, connected: bool) -> None:
        if connected:
            self._connections += 1

    @property
    def connection_count(self) -> int:
        """Connections accepted so far."""
        return self._connections

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop_event = asyncio.Event()
        self._device = self._simdevice()
        await self._listen()
        self._ready.set()
        wd = asyncio.create_task(self._device_watchdog())
        await self._stop_event.wait()
        wd.cancel()
        if self._server is not None:
            await self._server.shutdown()
        self._listening = False

    async def _device_watchdog(self) -> None:
        safe = self.config.dac.offset_v
        while True:
            await asyncio.sleep(0.002)
            if self.link_watchdog_s is None:
                continue
            now = time.monotonic()
            if now - self._last_request_s > self.link_watchdog_s and self._dac_v != safe:
                self._set_dac(safe, now, "device_watchdog")

    def _call(self, coro_fn, timeout_s: float = 5.0):
        if self._loop is None:
            raise RuntimeError("emulator not started")
        return asyncio.run_coroutine_threadsafe(coro_fn(), self._loop).result(timeout_s)

    def cut(self, duration_s: float | None = None) -> None:
        """Drop every connection and stop listening.

        With ``duration_s`` the emulator listens again after that long (on the
        same port); with ``None`` it stays down until :meth:`restore`.
        """
        async def _cut():
            self._link_down = True
            if self._server is not None:
                self._server.close()
            self._listening = False
            if duration_s is not None:
                self._loop.call_later(duration_s, lambda: asyncio.ensure_future(self._relisten()))
        self._call(_cut)

    def delay(self, duration_s: float, latency_s: float) -> None:
        """For the next ``duration_s``, answer every request ``latency_s`` late (it
        still takes effect on arrival): a slow or congested link, not a cut one."""
        self._delay_s = float(latency_s)
        self._delay_until_s = time.monotonic() + float(duration_s)

    async def _relisten(self) -> None:
        self._link_down = False
        if not self._listening:
            await self._listen()

    def restore(self) -> None:
        """Listen again after :meth:`cut`."""
        self._call(self._relisten)

    def drop_connections(self) -> None:
        """Close the open connections but keep listening (a TCP reset, a cable blip)."""
        async def _drop():
            if self._server is not None:
                for conn in list(self._server.active_connections.values()):
                    conn.close()
                self._server.active_connections = {}
        self._call(_drop)

    def stop(self) -> None:
        """Stop the server and join the thread (idempotent)."""
        if self._loop is not None and self._stop_event is not None and self._thread \
                and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop_event.set)
            self._thread.join(5.0)
        self._plant_stop.set()
        if self._plant_thread is not None:
            self._plant_thread.join(5.0)
        close = getattr(self.plant, "close", None)
        if callable(close):
            close()

    def __enter__(self) -> DaqEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


_written = [0]      # DAC writes appended to the --write-log file so far


def _append_writes(emu: DaqEmulator, path: str, start: int) -> int:
    new = emu.writes_since(start)
    if new:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write("".join(f"{w.t_s:.6f},{w.dac_v:.9g},{w.voltage_v:.9g},{w.source}\n"
                             for w in new))
    return start + len(new)


def _stream_writes(emu: DaqEmulator, path: str, stop: threading.Event) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("t_s,dac_v,voltage_v,source\n")
    while not stop.wait(0.02):
        _written[0] = _append_writes(emu, path, _written[0])


def _stdin_commands(emu: DaqEmulator) -> None:
    import sys

    for line in sys.stdin:
        words = line.split()
        try:
            if words[:1] == ["cut"]:
                emu.cut(float(words[1]))
            elif words[:1] == ["delay"]:
                emu.delay(float(words[1]), float(words[2]))
            elif words[:1] == ["drop"]:
                emu.drop_connections()
            elif words:
                raise ValueError("unknown command")
            print(f"hasel_daq_emulator: {line.strip()}: done", flush=True)
        except (IndexError, ValueError) as exc:
            print(f"hasel_daq_emulator: {line.strip()!r}: {exc}; commands: 'cut SECONDS', "
                  "'delay SECONDS LATENCY_S', 'drop'", flush=True)


class _Interrupted(Exception):
    """SIGINT/SIGTERM arrived while the emulator was starting."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def main(argv=None) -> int:
    """``hasel_daq_emulator``: serve the emulated DAQ until SIGINT/SIGTERM."""
    p = argparse.ArgumentParser(prog="hasel_daq_emulator", description=__doc__.split("\n")[0])
    p.add_argument("--host", default="127.0.0.1", help="bind address (default loopback)")
    p.add_argument("--port", type=int, default=5020)
    p.add_argument("--config", default=None, help="DAQ YAML (default: packaged labjack_t7.yaml)")
    p.add_argument("--plant", default="auto", choices=["auto", "model", "first-order"])
    p.add_argument("--link-watchdog-s", type=float, default=None,
                   help="emulate a device watchdog that zeroes the DAC after this silence")
    p.add_argument("--record", default=None, help="write every DAC write to this CSV at exit")
    p.add_argument("--write-log", default=None,
                   help="append every DAC write to this CSV as it arrives (t_s is "
                        "time.monotonic(), flushed every 20 ms): a live record for tools")
    p.add_argument("--stdin-commands", action="store_true",
                   help="read link faults from stdin, one a line: 'cut SECONDS', "
                        "'delay SECONDS LATENCY_S', 'drop' (for fault-injection runs)")
    args = p.parse_args(argv)
    cfg = DaqConfig.from_yaml(args.config)
    # SIGINT/SIGTERM end the emulator with exit code 0 and no traceback, also while it
    # starts (the model plant's process takes seconds): during the start the handler
    # unwinds it, afterwards it only wakes the wait below
    stop = threading.Event()
    starting = [True]

    def on_signal(signum, _frame):
        stop.set()
        if starting[0]:
            raise _Interrupted(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    emu = None
    try:
        emu = DaqEmulator(cfg, args.plant, host=args.host, port=args.port,
                          link_watchdog_s=args.link_watchdog_s)
        emu.start()
        starting[0] = False
    except _Interrupted as exc:
        print(f"hasel_daq_emulator: {signal.Signals(exc.signum).name} while starting; stopped",
              flush=True)
        if emu is not None:
            emu.stop()
        return 0
    print(f"hasel_daq_emulator listening on {args.host}:{emu.port}", flush=True)
    streamer = None
    if args.write_log:
        streamer = threading.Thread(target=_stream_writes, args=(emu, args.write_log, stop),
                                    daemon=True)
        streamer.start()
    if args.stdin_commands:
        threading.Thread(target=_stdin_commands, args=(emu,), daemon=True).start()
    stop.wait()
    emu.stop()
    if streamer is not None:
        streamer.join(2.0)
        _append_writes(emu, args.write_log, _written[0])
    print("hasel_daq_emulator: stopped", flush=True)
    if args.record:
        with open(args.record, "w", encoding="utf-8") as fh:
            fh.write("t_s,dac_v,voltage_v,source\n")
            for w in emu.writes():
                fh.write(f"{w.t_s:.6f},{w.dac_v:.9g},{w.voltage_v:.9g},{w.source}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
