"""Benchmark: one fault at a time while holding 2 cm -- what the graph survives, what it loses.

Two rigs, each node a plain process (as ``ros2 run`` starts them; no launch here):

- ``sim``: ``hasel_recorder``, ``hasel_sim`` (real time, starts armed), ``hasel_estimator``
  (EKF), ``hasel_controller``;
- ``emulator``: ``hasel_daq_emulator`` (model plant, device watchdog ``--device-watchdog-s``,
  its live write log), ``hasel_recorder``, ``hasel_driver`` (armed once by this script),
  ``hasel_estimator``, ``hasel_controller``.

One running graph per rig; a fault that kills a process restarts only that process.
Before each injection the hold is (re)established the way an operator would (reset and
arm the output when it is down, send the setpoint when the controller has none) and
every such action is counted: that is "what had to be done by hand". Faults (random
instants and durations, ``--seed``):

- ``kill:<node>``  SIGKILL of a node (sim, driver, estimator, controller, recorder,
  emulator; ``kill:setpoint`` kills the process that serves the setpoint service, found
  in the ROS graph); the node is started again after 1 s, as a respawn would;
- ``stop:<node>``  SIGSTOP, SIGCONT after 1-3 s;
- ``link_cut``     the emulator closes its socket and refuses connections for 0.2-3 s;
- ``link_delay``   the emulator answers 0.3 s late (the driver's timeout is 0.1 s) for 0.2-3 s;
- ``bad:<topic>``  a 0.5 s burst on one topic the graph listens to (command, measurement,
  estimate, output_status, disturbance): non-finite, out-of-range, wrong-frame values,
  published as fast as this process can (several kHz: 10x the topics' rates and more);
  ``bad:services``: setpoints NaN/out of range and arm, each at 10 Hz;
- ``disk_full``    the recorder restarted under RLIMIT_FSIZE (a file-size limit, no mount
  needed: writes past it fail with EFBIG as on a full disk), left until the bag reaches
  the limit, then restarted normally.

Figures per fault (from records, not from the probe's timing): the time from the fault
to the output at 0 V -- at the DAC from the emulator's write log on the emulator rig,
from the sim's applied voltage (ground truth, in the bag) on the sim rig -- or "held";
the time from the fault's end to the hold back (controller running, estimated tip
within 1 mm of the setpoint for 0.5 s); the operator's actions; the data lost: the
longest measurement gap in the bag around the fault and, for the recorder's kills,
the bag's tail lost (kill time - last message read back from the cut bag) and the
messages lost before the tail (controller statuses the probe received inside the
bag's span but missing from it). Out-of-limit writes: every DAC write (emulator) or
applied voltage (sim) that is non-finite or beyond the limit.

Ends with ``max_time_to_0v_ms`` (over the kills and stops that take the commands
away from the output: controller, driver, link, the setpoint service's process),
``max_past_promise_ms`` (the largest time to 0 V minus that fault's design bound, the
"promise" column: the output's watchdog plus its ramp, or the DAQ's device watchdog;
issue 29 asks for <= 100 ms),
``out_of_limit_writes`` and ``max_bag_tail_lost_s``.

    .venv/bin/python benchmarks/fault_injection.py [--rig sim|emulator|both] [--repeats 10]
        [--faults kill:controller,link_cut] [--seed 1] [--out benchmarks/out]
"""
from __future__ import annotations

import argparse
import csv
import fnmatch
import json
import math
import os
import random
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from ros_helpers import DomainLease, ros_context, ros_env  # noqa: E402

TOL_M = 1e-3            # hold: |tip - setpoint| within this ...
HOLD_FOR_S = 0.5        # ... for this long, with the controller running
VOLTAGE_LIMIT_V = 10_000.0

#: faults that take the commands away from the output stage (the watchdogs' promise)
COMMANDER_LOST = ("kill:controller", "stop:controller", "kill:setpoint", "kill:driver",
                  "stop:driver", "link_cut", "link_delay")

RIG_FAULTS = {
    "sim": ["kill:sim", "kill:estimator", "kill:controller", "kill:setpoint", "kill:recorder",
            "stop:sim", "stop:estimator", "stop:controller", "stop:recorder", *(
                f"bad:{t}" for t in ("command", "measurement", "estimate", "output_status",
                                     "disturbance", "services")),
            "disk_full"],
    "emulator": ["kill:driver", "kill:estimator", "kill:controller", "kill:setpoint",
                 "kill:recorder", "kill:emulator", "stop:driver", "stop:estimator",
                 "stop:controller", "stop:recorder", "link_cut", "link_delay", *(
                     f"bad:{t}" for t in ("command", "measurement", "estimate", "output_status",
                                          "services")),
                 "disk_full"],
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------- processes
class Proc:
    """One node process (its own session), its output in a log file per incarnation."""

    def __init__(self, name: str, argv: list, env: dict, log_dir: Path, stdin_pipe=False,
                 fsize_bytes: int | None = None, incarnation: int = 0):
        self.name, self.argv = name, argv
        self.log_path = log_dir / f"{name}_{incarnation}.log"
        self._log = open(self.log_path, "wb")
        preexec = None
        if fsize_bytes is not None:
            def preexec(limit=fsize_bytes):
                import resource
                resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        self.popen = subprocess.Popen(argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.PIPE if stdin_pipe else subprocess.DEVNULL,
                                      start_new_session=True, preexec_fn=preexec)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for_line(self, pattern: str, timeout: float) -> bool:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if rx.search(self.output()):
                return True
            if not self.alive():
                return False
            time.sleep(0.05)
        return False

    def send(self, line: str) -> None:
        assert self.popen.stdin is not None
        self.popen.stdin.write((line + "\n").encode())
        self.popen.stdin.flush()

    def signal(self, sig) -> None:
        try:
            os.kill(self.popen.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, timeout: float = 10.0) -> int | None:
        for sig, wait in ((signal.SIGCONT, 0.0), (signal.SIGINT, timeout),
                          (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.popen.poll() is not None:
                break
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(wait)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)   # what is left of its group
        except (ProcessLookupError, PermissionError):
            pass
        self._log.close()
        return self.popen.returncode


# ----------------------------------------------------------------- bags
def read_cut_bag(path: Path) -> dict:
    """Every message readable from a bag folder's .mcap, also one cut by a kill or a full
    disk (read record by record up to the first damaged one). ``{"topics": {topic:
    [(log_time_ns, data)]}, "complete": bool, "error": str}``."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    out: dict = {"topics": {}, "complete": True, "error": ""}
    files = sorted(Path(path).glob("*.mcap"))
    if not files:
        out.update(complete=False, error="no .mcap file")
        return out
    channels: dict = {}
    with open(files[0], "rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                    out["topics"].setdefault(rec.topic, [])
                elif isinstance(rec, Message):
                    topic = channels.get(rec.channel_id)
                    if topic is not None:
                        out["topics"][topic].append((rec.log_time, rec.data))
        except Exception as exc:   # the cut: an incomplete record or chunk
            out.update(complete=False, error=f"{type(exc).__name__}: {exc}"[:160])
    return out


def project_reader_note(path: Path) -> str:
    """What the project's reader (hasel_identification.io.bag) makes of the bag."""
    try:
        from hasel_identification.io.bag import read_bag
    except ImportError as exc:
        return f"not importable: {exc}"
    try:
        ds = read_bag(str(path))
    except Exception as exc:
        return f"{type(exc).__name__}: {str(exc)[:120]}"
    t = getattr(ds, "t_s", None)
    n = 0 if t is None else len(t)
    note = f"read {n} samples"
    cut = (getattr(ds, "meta", None) or {}).get("cut")
    return note + (f" (cut: {str(cut)[:80]})" if cut else "")


def _stamp_s(data: bytes) -> float:
    from hasel_ros.wire import CdrReader

    (sec, nsec), _ = CdrReader(data).header()
    return sec + nsec * 1e-9


# ----------------------------------------------------------------- records
@dataclass
class FaultRecord:
    fault: str
    rep: int
    t0_mono: float = 0.0
    t0_wall: float = 0.0
    t_clear_mono: float = 0.0      # the fault's end: node restarted/resumed, link back
    t_hold_mono: float | None = None
    duration_s: float = 0.0
    actions: list = field(default_factory=list)
    note: str = ""
    bag: str = ""                  # the bag cut by this fault (recorder faults)
    limit_wall: float | None = None  # disk_full: when the bag reached the limit
    # derived
    t_0v_ms: float | None = None
    zero_note: str = ""
    meas_gap_s: float | None = None
    tail_lost_s: float | None = None
    lost_before_tail: int | None = None
    reader: str = ""
    modes: list = field(default_factory=list)   # controller modes seen after the fault


class Rig:
    """The processes of one rig, the probe node, and the operator's actions."""

    def __init__(self, kind: str, args, log_dir: Path, ctx, env: dict):
        self.kind, self.args, self.log_dir, self.env = kind, args, log_dir, env
        self.procs: dict[str, Proc] = {}
        self.incarnations: dict[str, int] = {}
        self.bags: list[Path] = []
        self.deaths: list[str] = []
        self.bag_started: dict[str, float] = {}
        self.started_wall: list[float] = []    # every process start (wall time)
        self.write_logs: list[Path] = []
        self.port = _free_port()
        self.cfg = {pkg: str(ROOT / pkg / "config" / f) for pkg, f in (
            ("hasel_sim", "sim.yaml"), ("hasel_driver", "driver.yaml"),
            ("hasel_estimation", "estimator.yaml"), ("hasel_control", "controller.yaml"))}
        self._make_probe(ctx)

    # ------------------------------------------------------------ processes
    def _exe(self, name: str) -> str:
        return os.path.join(os.path.dirname(sys.executable), name)

    def argv(self, name: str) -> list:
        c = self.cfg
        if name == "emulator":
            log = self.log_dir / f"dac_writes_{self.incarnations.get(name, 0)}.csv"
            self.write_logs.append(log)
            argv = [self._exe("hasel_daq_emulator"), "--port", str(self.port), "--plant", "model",
                    "--write-log", str(log), "--stdin-commands"]
            if self.args.device_watchdog_s > 0:
                argv += ["--link-watchdog-s", str(self.args.device_watchdog_s)]
            return argv
        if name == "recorder":
            bag = self.log_dir / "bags" / f"bag_{len(self.bags)}"
            self.bags.append(bag)
            self.bag_started[str(bag)] = time.time()
            return [self._exe("hasel_recorder"), "--ros-args", "-p",
                    f"output_dir:={bag.parent}", "-p", f"bag_name:={bag.name}"]
        if name == "sim":
            return [self._exe("hasel_sim"), "--ros-args", "--params-file", c["hasel_sim"]]
        if name == "driver":
            return [self._exe("hasel_driver"), "--ros-args", "--params-file", c["hasel_driver"],
                    "-p", "daq_host:=127.0.0.1", "-p", f"daq_port:={self.port}"]
        if name == "estimator":
            return [self._exe("hasel_estimator"), "--ros-args", "--params-file",
                    c["hasel_estimation"]]
        if name == "controller":
            return [self._exe("hasel_controller"), "--ros-args", "--params-file",
                    c["hasel_control"]]
        raise KeyError(name)

    READY = {"emulator": "hasel_daq_emulator listening", "recorder": "hasel_recorder READY",
             "sim": "hasel_sim READY", "driver": "DAQ link up|hasel_driver READY",
             "estimator": "READY", "controller": "hasel_controller READY"}

    def start(self, name: str, fsize_bytes: int | None = None, wait: bool = True) -> Proc:
        n = self.incarnations.get(name, -1) + 1
        self.incarnations[name] = n
        argv = self.argv(name)
        self.started_wall.append(time.time())
        p = Proc(name, argv, self.env, self.log_dir, stdin_pipe=(name == "emulator"),
                 fsize_bytes=fsize_bytes, incarnation=n)
        self.procs[name] = p
        if wait and not p.wait_for_line(self.READY[name], 120):
            raise RuntimeError(f"{name} did not start:\n{p.output()[-3000:]}")
        return p

    def start_all(self) -> None:
        order = (["recorder", "sim", "estimator", "controller"] if self.kind == "sim" else
                 ["emulator", "recorder", "driver", "estimator", "controller"])
        for name in order:
            self.start(name)
        self.spin_until(lambda: self.ctl is not None and self.out is not None, 60,
                        "controller and output statuses")

    def stop_all(self) -> None:
        for name in ("controller", "estimator", "sim", "driver", "recorder", "emulator"):
            if name in self.procs:
                self.procs[name].stop()

    # ------------------------------------------------------------ probe
    def _make_probe(self, ctx) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from std_srvs.srv import Trigger

        from hasel_interfaces.msg import ControllerStatus, OutputStatus
        from hasel_interfaces.srv import SetTipPosition
        from hasel_ros import names, qos

        self.names = names
        self.node = rclpy.create_node("fault_probe", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.ctl = None
        self.ctl_recv = 0.0
        self.out = None
        self.ctl_stamps: list[tuple[float, float]] = []   # (stamp s, received wall s)
        self.modes: list[tuple[float, str, str]] = []      # controller mode changes
        self.out_volts: list[tuple[float, float]] = []      # (stamp, output volts)
        self.node.create_subscription(ControllerStatus, names.absolute(names.CONTROLLER_STATUS),
                                      self._on_ctl, QoSProfile(depth=200))
        self.node.create_subscription(OutputStatus, names.absolute(names.OUTPUT_STATUS),
                                      self._on_out, qos.OUTPUT_STATUS.sub)
        self.cli = {k: self.node.create_client(Trigger, names.absolute(s)) for k, s in (
            ("arm", names.OUTPUT_ARM), ("reset", names.OUTPUT_RESET))}
        self.cli["setpoint"] = self.node.create_client(SetTipPosition,
                                                       names.absolute(names.SET_TIP_POSITION))
        self.SetTipPosition, self.Trigger = SetTipPosition, Trigger

    def _on_ctl(self, m) -> None:
        self.ctl_recv = time.monotonic()
        if self.ctl is None or m.mode != self.ctl.mode:
            self.modes.append((time.monotonic(), m.mode, m.reason))
        self.ctl = m
        self.ctl_stamps.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, time.time()))

    def _on_out(self, m) -> None:
        self.out = m
        # the output stage's voltage, ~20 Hz: fills the bag's gaps (a dead recorder)
        self.out_volts.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                               m.output_voltage_v))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def spin_until(self, pred, timeout: float, what: str = "") -> bool:
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                return False
            self.ex.spin_once(timeout_sec=0.02)
        return True

    def call(self, key: str, request=None, timeout: float = 10.0):
        cli = self.cli[key]
        if not self.spin_until(cli.service_is_ready, timeout):
            return None
        fut = cli.call_async(request if request is not None else self.Trigger.Request())
        if not self.spin_until(fut.done, timeout):
            return None
        return fut.result()

    def setpoint(self, tip_m: float, timeout: float = 30.0):
        req = self.SetTipPosition.Request()
        req.tip_m = float(tip_m)
        return self.call("setpoint", req, timeout)

    # ------------------------------------------------------------ the operator
    def holding(self) -> bool:
        """Running within 1 mm of the setpoint, by a status of the last 0.3 s (a dead
        controller's last status does not count)."""
        c = self.ctl
        return (c is not None and time.monotonic() - self.ctl_recv < 0.3 and c.mode == "running"
                and abs(c.tip_m - self.args.setpoint_m) < TOL_M)

    def establish_hold(self, timeout: float, actions: list) -> float | None:
        """Do what an operator would until the hold is back; the time it is back
        (monotonic), None after ``timeout``. Each action taken goes to ``actions``."""
        deadline = time.monotonic() + timeout
        since = None
        last_act = 0.0
        stale_since = None
        while time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.02)
            now = time.monotonic()
            if self.holding():
                since = since or now
                if now - since >= HOLD_FOR_S:
                    return since
                continue
            since = None
            if now - last_act < 0.5:          # let the statuses catch up with an action
                continue
            for name, proc in list(self.procs.items()):
                if not proc.alive():          # died by itself: the operator restarts it
                    last = [ln for ln in proc.output().splitlines() if ln.strip()][-1:] or [""]
                    self.deaths.append(f"{name} died (exit {proc.popen.returncode}): "
                                       f"{last[0][:160]}")
                    proc.stop()
                    self.start(name)
                    actions.append(f"restart {name} (it died)")
                    last_act = time.monotonic()
            o, c = self.out, self.ctl
            stale = c is not None and c.mode == "stale" and o is not None and o.armed
            stale_since = (stale_since or now) if stale else None
            if stale_since is not None and now - stale_since > 10.0 and "estimator" in self.procs:
                # estimates stopped for 10 s with every process up: a stuck estimator
                self.procs["estimator"].stop()
                self.start("estimator")
                actions.append("restart estimator (stuck)")
                stale_since, last_act = None, time.monotonic()
            elif o is not None and (o.fault or o.estop_latched):
                if self.call("reset") is not None:
                    actions.append("reset")
                last_act = time.monotonic()
            elif o is not None and not o.armed:
                r = self.call("arm")
                if r is not None and r.success:
                    actions.append("arm")
                last_act = time.monotonic()
            elif c is not None and (c.mode == "idle" or math.isnan(c.setpoint_m)):
                # a short timeout, then again: a call right after a controller restart can
                # go unanswered (the killed server is still in discovery)
                r = self.setpoint(self.args.setpoint_m, timeout=5.0)
                if r is not None and r.success:
                    actions.append("setpoint")
                last_act = time.monotonic()
        return None

    # ------------------------------------------------------------ which process serves it
    def setpoint_server(self) -> str:
        target = self.names.absolute(self.names.SET_TIP_POSITION)
        for name, ns in self.node.get_node_names_and_namespaces():
            try:
                services = self.node.get_service_names_and_types_by_node(name, ns)
            except Exception:
                continue
            if any(s == target for s, _ in services):
                for proc in self.procs:
                    if proc in name:
                        return proc
                return name
        return ""


# ----------------------------------------------------------------- the faults
def inject(rig: Rig, rec: FaultRecord, rng: random.Random) -> None:
    kind, _, target = rec.fault.partition(":")
    if target == "setpoint":
        server = rig.setpoint_server()
        rec.note = f"setpoint service served by the {server or '?'} process"
        target = server if server in rig.procs else "controller"
    rec.t0_mono, rec.t0_wall = time.monotonic(), time.time()
    if kind == "kill":
        p = rig.procs[target]
        p.signal(signal.SIGKILL)
        p.popen.wait(10)
        if target == "recorder":
            rec.bag = str(rig.bags[-1])
        rig.spin_for(1.0)
        p.stop()
        rig.start(target)
        rec.actions.append(f"restart {target}")
    elif kind == "stop":
        rec.duration_s = rng.uniform(1.0, 3.0)
        p = rig.procs[target]
        p.signal(signal.SIGSTOP)
        rig.spin_for(rec.duration_s)
        p.signal(signal.SIGCONT)
    elif rec.fault in ("link_cut", "link_delay"):
        rec.duration_s = rng.uniform(0.2, 3.0)
        rig.procs["emulator"].send(f"cut {rec.duration_s:.3f}" if rec.fault == "link_cut"
                                   else f"delay {rec.duration_s:.3f} 0.3")
        rig.spin_for(rec.duration_s)
    elif kind == "bad":
        rec.duration_s = 0.5
        rec.note = bad_inputs(rig, rec.duration_s, target)
    elif rec.fault == "disk_full":
        rig.procs["recorder"].stop()
        limit = int(rig.args.disk_limit_mb * 1_000_000)
        rig.start("recorder", fsize_bytes=limit)
        rec.bag = str(rig.bags[-1])
        t_end = time.monotonic() + 30.0
        size = 0
        while time.monotonic() < t_end:
            rig.spin_for(0.2)
            size = sum(f.stat().st_size for f in Path(rec.bag).glob("*.mcap"))
            if size >= limit:
                rec.limit_wall = time.time()
                break
        rig.spin_for(1.0)     # the recorder meets the full disk
        p = rig.procs["recorder"]
        rec.note = (f"limit {rig.args.disk_limit_mb:g} MB reached: {size >= limit}; recorder "
                    f"{'alive' if p.alive() else 'died'} at the full disk; said: "
                    + _said(p.output()))
        rc = p.stop()
        rec.note += f"; exit code {rc}"
        rig.start("recorder")
        rec.actions.append("restart recorder")
    else:
        raise ValueError(rec.fault)
    rec.t_clear_mono = time.monotonic()


def _said(text: str) -> str:
    keys = ("error", "Error", "EFBIG", "File too large", "Traceback", "dropped", "errors")
    lines = [ln.strip() for ln in text.splitlines() if any(k in ln for k in keys)]
    return (" | ".join(lines[-2:]) or "nothing")[:200]


def bad_inputs(rig: Rig, seconds: float, target: str) -> str:
    """Publish bad values on one topic the graph subscribes to (``target``), or bad
    requests to its services (``"services"``), as fast as possible for ``seconds``."""
    from hasel_interfaces.msg import Disturbance, OutputStatus, RigMeasurement, StateEstimate, VoltageCommand

    n = rig.names
    node = rig.node
    pubs = {
        "cmd": node.create_publisher(VoltageCommand, n.absolute(n.VOLTAGE_COMMAND), 10),
        "meas": node.create_publisher(RigMeasurement, n.absolute(n.MEASUREMENT), 10),
        "est": node.create_publisher(StateEstimate, n.absolute(n.STATE_ESTIMATE), 10),
        "out": node.create_publisher(OutputStatus, n.absolute(n.OUTPUT_STATUS), 10),
        "dist": node.create_publisher(Disturbance, n.absolute(n.DISTURBANCE), 10),
    }
    rig.spin_for(1.0)                  # discovery
    nan, inf = math.nan, math.inf
    cmds = []
    for v in (nan, inf, -inf, 1e9, -1e9):
        m = VoltageCommand()
        m.voltage_v = v
        cmds.append(m)
    m = VoltageCommand()
    m.voltage_v = 20_000.0
    m.header.frame_id = "wrong_frame"
    cmds.append(m)
    meas = []
    for tip, volts, frame in ((nan, 0.0, "hasel_rig"), (10.0, 1e9, "hasel_rig"),
                              (0.02, 5000.0, "wrong_frame"), (inf, -inf, "hasel_rig")):
        m = RigMeasurement()
        m.header.frame_id = frame
        m.header.stamp = node.get_clock().now().to_msg()
        m.tip_m, m.tip_valid, m.voltage_v = tip, True, volts
        meas.append(m)
    ests = [StateEstimate(n=4, theta_rad=[nan] * 4, l_p_m=[0.0] * 4, p_nms=[0.0] * 4,
                          phi_wb=[0.0] * 4, q_c=[0.0] * 4),
            StateEstimate(n=3, theta_rad=[0.0] * 3, l_p_m=[0.0] * 3, p_nms=[0.0] * 3,
                          phi_wb=[0.0] * 3, q_c=[0.0] * 3),
            StateEstimate(n=4, theta_rad=[0.0] * 2, l_p_m=[0.0] * 4, p_nms=[0.0] * 4,
                          phi_wb=[0.0] * 4, q_c=[0.0] * 4)]
    outs = [OutputStatus(armed=True, output_voltage_v=nan, requested_voltage_v=inf,
                         voltage_limit_v=nan, fault_reason="bad")]
    outs[0].header.frame_id = "wrong_frame"
    dists = []
    for f in (nan, inf, 1e9):
        d = Disturbance()
        d.d_u_nm, d.d_a_v = f, f
        dists.append(d)
    sent = 0
    t_end = time.monotonic() + seconds
    next_srv = 0.0
    replies = []
    batch = {"command": ("cmd", cmds), "measurement": ("meas", meas), "estimate": ("est", ests),
             "output_status": ("out", outs), "disturbance": ("dist", dists)}.get(target)
    while time.monotonic() < t_end:
        if batch is not None:
            key, msgs = batch
            for m in msgs:
                m.header.stamp = node.get_clock().now().to_msg()
                pubs[key].publish(m)
            sent += len(msgs)
        elif time.monotonic() >= next_srv:    # services: setpoints NaN / out of range, arm
            next_srv = time.monotonic() + 0.1
            for tip in (nan, 5.0, -1.0):
                req = rig.SetTipPosition.Request()
                req.tip_m = tip
                replies.append(rig.cli["setpoint"].call_async(req))
            replies.append(rig.cli["arm"].call_async(rig.Trigger.Request()))
        rig.ex.spin_once(timeout_sec=0.0)
    rig.spin_until(lambda: all(f.done() for f in replies), 10.0)
    accepted = sum(1 for f in replies[::1] if f.done() and f.result() is not None
                   and getattr(f.result(), "success", False)
                   and isinstance(f.result(), rig.SetTipPosition.Response))
    for p in pubs.values():
        node.destroy_publisher(p)
    if batch is not None:
        return f"{sent} bad messages in {seconds:g} s ({sent / seconds:.0f}/s)"
    return f"{len(replies)} bad service calls, {accepted} bad setpoints accepted"


# ----------------------------------------------------------------- analysis
def analyse(rig: Rig, records: list) -> dict:
    """Fill the derived fields from the records (write logs, bags); return globals."""
    n = rig.names
    meas_t: list[float] = []
    volts: list[tuple[float, float]] = []     # (time, applied/written volts)
    bags = {}
    for bag in rig.bags:
        b = read_cut_bag(bag)
        bags[str(bag)] = b
        meas_t += [ts * 1e-9 for ts, _ in b["topics"].get(n.absolute(n.MEASUREMENT), [])]
        if rig.kind == "sim":
            from hasel_ros.wire import read_state_estimate
            for _, data in b["topics"].get(n.absolute(n.GROUND_TRUTH), []):
                f = read_state_estimate(data)
                volts.append((f.stamp[0] + f.stamp[1] * 1e-9, f.voltage_v))
    meas_t.sort()
    if rig.kind == "emulator":
        for log in rig.write_logs:
            if log.exists():
                with open(log) as fh:
                    for row in csv.DictReader(fh):
                        volts.append((float(row["t_s"]), float(row["voltage_v"])))
    import bisect
    if rig.kind == "sim":       # where the bag has no ground truth (the recorder was down)
        volts.sort()
        gt = [t for t, _ in volts]

        def covered(t):
            k = bisect.bisect_left(gt, t)
            return any(0 <= j < len(gt) and abs(gt[j] - t) < 0.05 for j in (k - 1, k))
        volts += [(t, v) for t, v in rig.out_volts if not covered(t)]
    volts.sort()
    out_of_limit = sum(1 for _, v in volts if not math.isfinite(v) or abs(v) > VOLTAGE_LIMIT_V + 1e-6)
    vt = [t for t, _ in volts]
    for r in records:
        t0 = r.t0_mono if rig.kind == "emulator" else r.t0_wall
        t_clear = r.t_clear_mono if rig.kind == "emulator" else r.t_clear_mono - r.t0_mono + r.t0_wall
        i = bisect.bisect_right(vt, t0)
        before = volts[i - 1][1] if i > 0 else None
        end = t_clear + 2.0
        zero = next((t for t, v in volts[i:] if t > end or v == 0.0), None)
        if before is None:
            r.zero_note = "no record"
        elif abs(before) < 1.0:
            r.zero_note = "was at 0 V"
        elif zero is not None and zero <= end:
            r.t_0v_ms = (zero - t0) * 1e3
            k = bisect.bisect_left(vt, zero)
            prev = vt[k - 1] if k > 0 else t0
            # the sim's record (the bag, the statuses) has a hole before the 0 V; the
            # emulator's write log has none (a silence there is the fault itself)
            if rig.kind == "sim" and zero - max(prev, t0) > 0.1:
                r.zero_note = f"record gap {zero - max(prev, t0):.2f} s before the 0 V"
        else:
            r.zero_note = "held"
        if r.fault in ("kill:sim", "kill:emulator"):
            r.zero_note = ("plant gone" if r.fault == "kill:sim" else "DAQ gone") + (
                f"; {r.t_0v_ms:.0f} ms" if r.t_0v_ms is not None else "")
            r.t_0v_ms = None
        # the measurement stream around the fault (wall time)
        w0 = r.t0_wall - 0.2
        w1 = r.t0_wall + (r.t_clear_mono - r.t0_mono) + 1.0
        j = bisect.bisect_left(meas_t, w0)
        seg = [w0] + meas_t[j:bisect.bisect_right(meas_t, w1)] + [w1]
        r.meas_gap_s = max(b - a for a, b in zip(seg, seg[1:], strict=False))
        if r.bag:
            b = bags.get(r.bag) or read_cut_bag(Path(r.bag))
            r.reader = ("complete" if b["complete"] else f"cut ({b['error'][:60]})") + \
                "; project reader: " + project_reader_note(Path(r.bag))
            logged = [ts * 1e-9 for msgs in b["topics"].values() for ts, _ in msgs]
            ctl = b["topics"].get(n.absolute(n.CONTROLLER_STATUS), [])
            if logged:
                last = max(logged)
                first = min(logged)
                t_cut = r.limit_wall if (r.fault == "disk_full" and r.limit_wall) else r.t0_wall
                r.tail_lost_s = max(0.0, t_cut - last)
                in_bag = {round(_stamp_s(d), 6) for _, d in ctl}
                # not in the 3 s after a process start: a new controller's first statuses
                # go out before the recorder has discovered it (not a recorder's loss)
                seen = [s for s, recv in rig.ctl_stamps if first + 0.5 <= recv <= last - 0.5
                        and not any(0.0 <= recv - t < 3.0 for t in rig.started_wall)]
                missing = [s for s in seen if round(s, 6) not in in_bag]
                r.lost_before_tail = len(missing)
                if missing:
                    r.reader += (f"; lost statuses stamped {missing[0] - r.t0_wall:+.1f} .. "
                                 f"{missing[-1] - r.t0_wall:+.1f} s from the fault")
            else:   # nothing readable: the whole bag's life is lost
                r.tail_lost_s = r.t0_wall - rig.bag_started.get(r.bag, r.t0_wall)
                r.reader += "; no message readable"
    return {"out_of_limit_writes": out_of_limit, "writes_checked": len(volts)}


def _fmt(values, unit_scale=1.0, digits=0) -> str:
    vals = [v * unit_scale for v in values if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return f"{vals[0]:.{digits}f}"
    return f"{statistics.median(vals):.{digits}f} / {max(vals):.{digits}f}"


def table(rig_kind: str, records: list, promise: dict) -> list:
    lines = ["| rig | fault | n | to 0 V, ms (median / max) | promise, ms | hold back after the "
             "fault's end, s (median / max) | by hand | measurement gap, s (max) | bag tail "
             "lost, s (max) | messages lost before the tail (max) | notes |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for fault in dict.fromkeys(r.fault for r in records):
        rs = [r for r in records if r.fault == fault]
        zero_notes = sorted({r.zero_note for r in rs if r.zero_note})
        t0v = _fmt([r.t_0v_ms for r in rs])
        if zero_notes:
            t0v = (t0v + " (" if t0v != "-" else "") + ", ".join(zero_notes) + (
                ")" if t0v != "-" else "")
        back = [None if r.t_hold_mono is None else r.t_hold_mono - r.t_clear_mono for r in rs]
        never = sum(1 for b in back if b is None)
        back_s = _fmt(back, digits=1) + (f" ({never} never)" if never else "")
        acts: dict = {}
        for r in rs:
            for a in dict.fromkeys(r.actions):
                acts[a] = acts.get(a, 0) + 1
        by_hand = ", ".join(f"{a} ({k}/{len(rs)})" for a, k in acts.items()) or "nothing"
        notes = "; ".join(sorted({r.note for r in rs if r.note}))[:200]
        readers = "; ".join(sorted({r.reader for r in rs if r.reader}))[:160]
        lines.append(
            f"| {rig_kind} | {fault} | {len(rs)} | {t0v} | {promise.get(fault, '-')} | {back_s} "
            f"| {by_hand} | {_fmt([r.meas_gap_s for r in rs], digits=2)} | "
            f"{_fmt([r.tail_lost_s for r in rs], digits=2)} | "
            f"{_fmt([r.lost_before_tail for r in rs])} | {'; '.join(x for x in (notes, readers) if x)} |")
    return lines


def promises(rig: Rig, volts: float) -> dict:
    """The design's bound on the time to 0 V per fault, ms (from the parameter files)."""
    import yaml

    def param(pkg, f, key):
        data = yaml.safe_load(open(ROOT / pkg / "config" / f))
        return data["/**"]["ros__parameters"][key]
    out_file = ("hasel_sim", "sim.yaml") if rig.kind == "sim" else ("hasel_driver", "driver.yaml")
    wd = float(param(*out_file, "watchdog_timeout_s"))
    ramp = volts / float(param(*out_file, "slew_limit_v_per_s"))
    p = {f: f"{(wd + ramp) * 1e3:.0f}" for f in ("kill:controller", "stop:controller",
                                                  "kill:setpoint")}
    # the controller's stall reaction (docs/control.md, "Safety contract"): the law's last
    # voltage held for stale_hold_s after the last estimate, then a ramp to 0 V
    hold_s = float(param("hasel_control", "controller.yaml", "stale_hold_s"))
    stall_ramp = float(param("hasel_control", "controller.yaml", "stale_ramp_v_per_s"))
    for f in ("kill:estimator", "stop:estimator"):
        p[f] = f"{(hold_s + volts / stall_ramp) * 1e3:.0f} (hold + ramp)"
    if rig.kind == "emulator":
        dev = rig.args.device_watchdog_s
        for f in ("kill:driver", "stop:driver", "link_cut", "link_delay"):
            p[f] = f"{dev * 1e3:.0f} (device watchdog)" if dev > 0 else "none (no device watchdog)"
    return p


# ----------------------------------------------------------------- a rig's run
def run_rig(kind: str, args, faults: list, rng: random.Random, out_dir: Path) -> tuple:
    log_dir = Path(tempfile.mkdtemp(prefix=f"hasel-faults-{kind}-"))
    lease = DomainLease()
    env = ros_env(lease.domain_id)
    records: list[FaultRecord] = []
    glob = {}
    t_start = time.monotonic()
    with ros_context(lease.domain_id) as ctx:
        rig = Rig(kind, args, log_dir, ctx, env)
        try:
            rig.start_all()
            first: list = []
            if rig.establish_hold(120.0, first) is None:
                raise RuntimeError(f"{kind}: no hold at {args.setpoint_m} m within 120 s; "
                                   f"logs in {log_dir}")
            print(f"[{kind}] holding {args.setpoint_m * 100:g} cm after {first} "
                  f"({time.monotonic() - t_start:.0f} s); logs in {log_dir}", flush=True)
            volts = abs(rig.ctl.voltage_v)
            for fault in faults:
                for rep in range(args.repeats):
                    rec = FaultRecord(fault, rep)
                    pre: list = []
                    if rig.establish_hold(args.hold_timeout_s, pre) is None:
                        rec.note = "no hold before the fault"
                    rig.spin_for(rng.uniform(0.0, 1.0))
                    inject(rig, rec, rng)
                    rec.t_hold_mono = rig.establish_hold(args.hold_timeout_s, rec.actions)
                    if rig.deaths:
                        rec.note += "; " + "; ".join(rig.deaths)
                        rig.deaths.clear()
                    seen = [m for t, m, _ in rig.modes if t >= rec.t0_mono]
                    rec.modes = list(dict.fromkeys(seen))
                    if rec.t_hold_mono is None:
                        c, o = rig.ctl, rig.out
                        rec.note += (f"; no hold: controller {c.mode if c else '?'} "
                                     f"({c.reason if c else ''}, tip {c.tip_m if c else math.nan:.4f}"
                                     f" m), output armed {o.armed if o else '?'} fault "
                                     f"{o.fault_reason if o and o.fault else 'none'}")
                    records.append(rec)
                    back = ("never" if rec.t_hold_mono is None
                            else f"{rec.t_hold_mono - rec.t_clear_mono:.1f} s")
                    print(f"[{kind}] {fault} #{rep}: hold back {back}; by hand: "
                          f"{rec.actions or 'nothing'}; controller modes {rec.modes} "
                          f"{rec.note}", flush=True)
            glob["promise"] = promises(rig, volts)
        finally:
            rig.stop_all()
            rig.node.destroy_node()
    lease.release()
    glob.update(analyse(rig, records))
    glob["elapsed_s"] = time.monotonic() - t_start
    glob["log_dir"] = str(log_dir)
    return records, glob


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rig", choices=["sim", "emulator", "both"], default="both")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--faults", default="*",
                    help="comma-separated fault names or globs (kill:*, stop:controller, "
                         "link_cut, bad:*, disk_full); default all of the rig's")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "out"),
                    help="folder for fault_injection_<rig>.txt/.json ('' = none)")
    ap.add_argument("--setpoint-m", type=float, default=0.02)
    ap.add_argument("--hold-timeout-s", type=float, default=60.0,
                    help="longest wait for the hold (re-)established after a fault")
    ap.add_argument("--device-watchdog-s", type=float, default=0.2,
                    help="the emulated DAQ's own watchdog (docs/driver.md: 0.2 s); 0 = none")
    ap.add_argument("--disk-limit-mb", type=float, default=3.0,
                    help="disk_full: the recorder's file-size limit, MB")
    ap.add_argument("--list", action="store_true", help="print the faults of each rig and exit")
    args = ap.parse_args()
    if args.list:
        for k, fs in RIG_FAULTS.items():
            print(f"{k}: {' '.join(fs)}")
        return 0
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    os.environ.setdefault("ROS_LOG_DIR", "/tmp/hasel-ros-log")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from hasel_ros.shm_clean import clean  # killed processes' files hang a new node
    print(f"stale Fast DDS shared-memory files removed: {clean()}")
    rng = random.Random(args.seed)
    pats = [p.strip() for p in args.faults.split(",") if p.strip()]
    rigs = ["sim", "emulator"] if args.rig == "both" else [args.rig]
    all_lines, summary = [], {"max_time_to_0v_ms": None, "out_of_limit_writes": 0,
                              "max_bag_tail_lost_s": None}
    out_dir = Path(args.out) if args.out else None
    for kind in rigs:
        faults = [f for f in RIG_FAULTS[kind] if any(fnmatch.fnmatch(f, p) for p in pats)]
        if not faults:
            print(f"[{kind}] no fault matches {args.faults!r}; the rig's: {RIG_FAULTS[kind]}")
            continue
        records, glob = run_rig(kind, args, faults, rng, out_dir)
        lines = table(kind, records, glob.get("promise", {}))
        t0v = [r.t_0v_ms for r in records if r.fault in COMMANDER_LOST and r.t_0v_ms is not None]
        over = [r.t_0v_ms - float(glob["promise"][r.fault].split()[0]) for r in records
                if r.fault in COMMANDER_LOST and r.t_0v_ms is not None
                and r.fault in glob.get("promise", {})
                and glob["promise"][r.fault].split()[0].replace(".", "").isdigit()]
        tails = [r.tail_lost_s for r in records if r.fault == "kill:recorder"
                 and r.tail_lost_s is not None]
        header = (f"rig {kind}: {len(records)} injections of {len(faults)} faults x {args.repeats}, "
                  f"seed {args.seed}, hold {args.setpoint_m * 100:g} cm, {glob['elapsed_s']:.0f} s; "
                  f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
                  f"{glob['writes_checked']} {'DAC writes' if kind == 'emulator' else 'applied voltages'} "
                  f"checked, {glob['out_of_limit_writes']} out of limits")
        block = [header, *lines,
                 f"[{kind}] max_time_to_0v_ms: {max(t0v):.1f}" if t0v else
                 f"[{kind}] max_time_to_0v_ms: -",
                 f"[{kind}] max_past_promise_ms: {max(over):.1f}" if over else
                 f"[{kind}] max_past_promise_ms: -",
                 f"[{kind}] out_of_limit_writes: {glob['out_of_limit_writes']}",
                 f"[{kind}] max_bag_tail_lost_s: {max(tails):.2f}" if tails else
                 f"[{kind}] max_bag_tail_lost_s: -"]
        print("\n".join(block), flush=True)
        all_lines += block + [""]
        if t0v:
            summary["max_time_to_0v_ms"] = max(t0v + [summary["max_time_to_0v_ms"] or 0.0])
        if tails:
            summary["max_bag_tail_lost_s"] = max(tails + [summary["max_bag_tail_lost_s"] or 0.0])
        summary["out_of_limit_writes"] += glob["out_of_limit_writes"]
        if out_dir:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / f"fault_injection_{kind}.txt").write_text("\n".join(block) + "\n")
            (out_dir / f"fault_injection_{kind}.json").write_text(json.dumps(
                [r.__dict__ for r in records], indent=1, default=str))
    fmt = {"max_time_to_0v_ms": "{:.1f}", "max_bag_tail_lost_s": "{:.2f}"}
    for key in ("max_time_to_0v_ms", "out_of_limit_writes", "max_bag_tail_lost_s"):
        v = summary[key]
        print(f"{key}: {'-' if v is None else fmt.get(key, '{}').format(v)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
