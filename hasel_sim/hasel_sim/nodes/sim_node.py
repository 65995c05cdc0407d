"""hasel_sim node: the simulated rig behind exactly the driver's topics.

Publishes ``/hasel/measurement`` (RigMeasurement, at ``sensor_rate_hz``),
``/hasel/output/status`` (OutputStatus) and the sim-only
``/hasel/sim/ground_truth`` (StateEstimate, zero std); subscribes
``/hasel/voltage_command`` (VoltageCommand) and ``/hasel/sim/disturbance``
(Disturbance: applied at once, or when the sim reaches its header stamp if that
lies in the future -- so a scenario can schedule fig. 7 exactly); serves
``/hasel/output/arm|estop|reset`` (std_srvs/Trigger).
Every voltage the plant sees comes out of the same
:class:`hasel_driver.safety.OutputGuard` as on the real rig (constructed
armed unless ``start_armed`` is false).

Time (see ``docs/graph.md``):

* ``real_time_factor: 1.0``, ``publish_clock: false`` -- real time, like the
  driver: a wall timer ticks at the sensor rate, stamps are the ROS clock and
  the guard runs on the monotonic clock. Sim time keeps up with wall time: a
  timer callback that comes late runs every tick due since the last one (at
  most ``max_catchup_ticks``; beyond that the schedule is moved on and the
  lost ticks are counted as overruns and logged), instead of losing ticks
  and running slower than real time.
* ``real_time_factor: r > 0`` with ``publish_clock`` -- paced at r x real time;
  stamps are sim time, published on ``/clock``; other nodes use
  ``use_sim_time:=true``.
* ``real_time_factor: 0`` -- lock-step, as fast as possible: the sim publishes
  the sample at t = 0, then repeatedly waits (at most
  ``lockstep_timeout_s`` of wall time) for a voltage command that reacts to the
  newest sample (its ``measurement_stamp``, or without one its stamp, is at
  least the current sim time) and advances ``lockstep_period_s`` of sim time,
  publishing measurement, ground truth and ``/clock`` at every sensor tick.
  The loop is thus the sampled loop of the paper: U(t_k) = law(x(t_k)), held
  over [t_k, t_k+1]. After a timed-out wait (no controller) it runs on
  without waiting until any new command arrives, then waits again; the
  guard's watchdog, on sim time, meanwhile ramps the output to 0 V exactly as
  on the rig. Before sim time starts it waits (at most ``startup_wait_s``)
  for a matched command publisher, ``startup_subscribers`` and the ready flags
  of ``startup_ready_topics`` (the recorder's; see docs/graph.md).

Run::

    hasel_sim --ros-args --params-file hasel_sim/config/sim.yaml
"""
from __future__ import annotations

import math
import os
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from hasel_driver.nodes.output_params import GUARD_PARAMETERS, GUARD_PARAMS, guard_config_from
from hasel_interfaces.msg import Disturbance, OutputStatus, RigMeasurement, StateEstimate, VoltageCommand
from hasel_ros import names, qos
from hasel_ros.params import declare_table
from hasel_ros.spin import executor_name, spin, start_node
from hasel_ros.wire import read_voltage_command, stamp_seconds

from ..plant_factory import build_model, build_parameters
from ..sensor_model import SensorConfig
from ..sim_core import SimRig

MEASUREMENT_TOPIC, COMMAND_TOPIC, STATUS_TOPIC = (names.MEASUREMENT, names.VOLTAGE_COMMAND,
                                                  names.OUTPUT_STATUS)
TRUTH_TOPIC, DISTURBANCE_TOPIC = names.GROUND_TRUTH, names.DISTURBANCE
ARM_SERVICE, ESTOP_SERVICE, RESET_SERVICE = names.OUTPUT_ARM, names.OUTPUT_ESTOP, names.OUTPUT_RESET
MEASUREMENT_QOS, COMMAND_QOS, STATUS_QOS = qos.MEASUREMENT.pub, qos.VOLTAGE_COMMAND.sub, qos.OUTPUT_STATUS.pub
DISTURBANCE_QOS, CLOCK_QOS, READY_QOS = qos.DISTURBANCE.sub, qos.CLOCK.pub, qos.READY.sub

PARAMETERS = {
    # --- time
    "sensor_rate_hz": (1000.0, "sensor (DAQ) rate: one plant advance + one measurement per "
                       "period, Hz", (1.0, 10000.0), True),
    "integration_step_s": (0.0, "largest internal integrator step, s; 0 = one step per sensor "
                           "period", (0.0, 0.1), True),
    "real_time_factor": (1.0, "sim time per wall time; 0 = lock-step, as fast as possible",
                         (0.0, 100.0), True),
    "publish_clock": (False, "publish /clock (sim time) and stamp with sim time; forced on "
                      "when real_time_factor != 1", None, True),
    "lockstep_period_s": (0.002, "lock-step mode: sim time advanced between waits for the "
                          "controller (= its period), s", (1e-4, 1.0), True),
    "lockstep_timeout_s": (0.2, "lock-step mode: longest wall-time wait for a command, s",
                           (0.0, 60.0), True),
    "startup_wait_s": (10.0, "lock-step mode: wait at most this long (wall) for the startup "
                       "conditions (a publisher on /hasel/voltage_command, "
                       "startup_subscribers, startup_ready_topics) before sim time starts, "
                       "then start anyway and log what is missing, s", (0.0, 600.0), True),
    "startup_subscribers": (list, "lock-step mode: also wait (within startup_wait_s) until "
                            "these of the sim's topics have that many subscribers, "
                            "'topic=count' (e.g. '/hasel/sim/ground_truth=2', '/clock=3')",
                            None, True),
    "startup_ready_topics": (list, "lock-step mode: also wait (within startup_wait_s) until "
                             "the latest std_msgs/Bool on each of these transient-local topics "
                             "is true (e.g. the recorder's '/hasel/recorder/ready': every "
                             "recorded publisher matched)", None, True),
    "startup_settle_s": (1.0, "lock-step mode: wait this long (wall) after the startup "
                         "conditions hold, for discovery to settle, s", (0.0, 60.0), True),
    "duration_s": (0.0, "stop and exit after this much sim time, s; 0 = run until stopped",
                   (0.0, 1e6), True),
    "max_catchup_ticks": (20, "paced modes: a late timer callback runs at most this many "
                          "due ticks at once; more are skipped (counted as overruns, logged)",
                          (1, 100000), True),
    "status_rate_hz": (20.0, "OutputStatus rate (sim time), Hz; also on every change",
                       (0.1, 1000.0), True),
    # --- plant
    "integrator": ("fast", "plant integrator: 'fast' (hasel_model.fast, compiled, adaptive; "
                   "base model only) or 'dg' (structure-preserving discrete gradient, "
                   "~100x slower); a model with extensions always runs on 'dg'", None, True),
    "refit_rtol": (1e-2, "integrator: relative change of d, C that triggers a refit of its "
                   "matrices (hasel_model.FittedDiscreteGradient); 1e-2 about halves the cost",
                   (1e-9, 1.0), True),
    "n_subsystems": (4, "number of subsystems n of the model", (1, 64), True),
    "parameters_file": ("", "model parameters YAML (HaselParameters.save_yaml); empty = "
                        "HaselParameters.default(n)", None, True),
    "reading": ("", "table reading for HaselParameters.from_table (e.g. gamma1_percent, "
                "table_literal); empty = default; ignored with parameters_file", None, True),
    "extensions": (list, "model extensions to switch on: registered names or "
                   "'module:Class' (see hasel_sim.plant_factory)", None, True),
    "extension_params": ("", "YAML mapping {extension: {param: value}}", None, True),
    "seed": (0, "seed of the sensor noise", (0, 2**31 - 1), True),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
    # --- output guard: the driver's own parameter table (hasel_driver.nodes.output_params)
    "start_armed": (True, "start with the output armed (the real driver never does)",
                    None, True),
    **GUARD_PARAMETERS,
}

_SENSOR_DESCRIPTIONS = {
    "scale_si_per_v": "SI units per DAQ volt",
    "offset_si": "SI value that reads 0 V at the DAQ",
    "noise_v_rms": "white noise at the DAQ input, V RMS",
    "sensor_noise_si_rms": "sensor noise before the analog chain, SI RMS",
    "adc_bits": "ADC bits over the input range (0 = no quantisation)",
    "input_range_v": "DAQ input range, +-V",
    "valid_range_v": "beyond +-this the reading is flagged invalid, V",
    "latency_s": "delay from the physical quantity to the DAQ sample, s",
}


def sensor_parameters() -> dict:
    """The ``sensor.*`` parameter table, defaults from :class:`SensorConfig`."""
    table = {}
    for key, value in SensorConfig().to_flat().items():
        chan, _, field = key.partition("_")
        desc = ("simulate the current monitor channel (false: current_valid is false)"
                if key == "current_wired" else f"{chan}: {_SENSOR_DESCRIPTIONS[field]}")
        if isinstance(value, bool):
            table["sensor." + key] = (value, desc, None, True)
        elif isinstance(value, int):
            table["sensor." + key] = (value, desc, (0, 32), True)
        else:
            table["sensor." + key] = (float(value), desc, None, True)
    return table


def _stamp(msg_stamp, t_s: float) -> None:
    ns = int(round(t_s * 1e9))
    msg_stamp.sec, msg_stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class SimNode(Node):
    """The simulated plant node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("hasel_sim", **kwargs)
        self.p = declare_table(self, PARAMETERS)
        self.p.update(declare_table(self, sensor_parameters()))
        rate = self.p["sensor_rate_hz"]
        self.period_s = 1.0 / rate
        self.rtf = float(self.p["real_time_factor"])
        self.sim_stamps = bool(self.p["publish_clock"]) or self.rtf != 1.0
        self.lockstep = self.rtf == 0.0
        sensor_cfg = SensorConfig.from_flat(
            {k[len("sensor."):]: v for k, v in self.p.items() if k.startswith("sensor.")})
        params = build_parameters(self.p["n_subsystems"], self.p["parameters_file"],
                                  self.p["reading"])
        model = build_model(params, self.p["extensions"], self.p["extension_params"])
        step = self.p["integration_step_s"] or self.period_s
        self.rig = SimRig(model, self.period_s, guard_config=guard_config_from(self.p),
                          sensor_config=sensor_cfg, integration_step_s=step,
                          start_armed=self.p["start_armed"], seed=self.p["seed"],
                          refit_rtol=self.p["refit_rtol"], integrator=self.p["integrator"])
        self.n = model.n
        self.sl = model.layout.slices
        self._t0_mono = time.monotonic()
        self._last_cmd_stamp_s = -math.inf
        self._cmd_count = 0
        self._published = 0
        self._status_published = 0
        self._next_status_s = 0.0
        self._last_status_key = None
        self._overruns = 0
        self._pending_dist = []
        #: set when duration_s of sim time has run (real-time modes): main stops spinning
        self.finished = threading.Event()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._meas_msg = RigMeasurement()
        self._meas_msg.header.frame_id = self.p["frame_id"]
        g = self._truth_msg = StateEstimate()
        g.header.frame_id = self.p["frame_id"]
        g.n = self.n
        g.std_dev = [0.0] * (5 * self.n)
        g.tip_std_m = 0.0
        g.diverged = False
        g.status = "ground_truth"
        self.pub_meas = self.create_publisher(RigMeasurement, MEASUREMENT_TOPIC, MEASUREMENT_QOS)
        self.pub_truth = self.create_publisher(StateEstimate, TRUTH_TOPIC, MEASUREMENT_QOS)
        self.pub_status = self.create_publisher(OutputStatus, STATUS_TOPIC, STATUS_QOS)
        self.pub_clock = (self.create_publisher(Clock, names.CLOCK, CLOCK_QOS)
                          if self.sim_stamps else None)
        # raw: the callback reads the three fields from the bytes (hasel_ros.wire)
        self.sub_cmd = self.create_subscription(VoltageCommand, COMMAND_TOPIC, self._on_command,
                                                COMMAND_QOS, raw=True)
        self.create_subscription(Disturbance, DISTURBANCE_TOPIC, self._on_disturbance,
                                 DISTURBANCE_QOS)
        self.create_service(Trigger, ARM_SERVICE, self._on_arm)
        self.create_service(Trigger, ESTOP_SERVICE, self._on_estop)
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        #: latest flag on each startup_ready_topics entry (None: nothing received yet)
        self.ready_flags = {}
        if self.lockstep:
            for topic in self.p["startup_ready_topics"]:
                topic = str(topic).strip()
                if not topic.startswith("/"):
                    raise ValueError(f"startup_ready_topics entry {topic!r} must be an "
                                     "absolute topic name")
                self.ready_flags[topic] = None
                self.create_subscription(Bool, topic, self._ready_callback(topic), READY_QOS)
        mode = ("lock-step (as fast as possible)" if self.lockstep else
                f"{self.rtf:g} x real time" + (" with /clock" if self.sim_stamps else ""))
        exts = ", ".join(e.describe() for e in model.extensions) if getattr(
            model, "extensions", None) else "none"
        self.get_logger().info(
            f"simulated rig: n = {self.n}, sensor {rate:g} Hz, {mode}; extensions: {exts}; "
            f"limits +-{self.rig.guard.config.voltage_limit_v:g} V, watchdog "
            f"{self.rig.guard.config.watchdog_timeout_s * 1e3:g} ms; output "
            f"{'ARMED' if self.rig.guard.armed else 'DISARMED'}")
        if self.pub_clock is not None:
            self._publish_clock(0.0)
        if self.rig.integrator == "fast":
            # load the compiled kernels now, not in the first tick (measured 345 ms: a
            # third of a second of ticks lost at the start of a real-time run)
            from hasel_model.fast import warm_up
            warm_up()
        if not self.lockstep:
            self._timer_period_s = self.period_s / self.rtf
            self._timer_t0 = None          # the schedule starts at the first callback
            self._timer_ticks = 0          # ticks run (or skipped) on the wall schedule
            self.create_timer(self._timer_period_s, self._on_timer)

    # ------------------------------------------------------------ time bases
    def guard_now(self) -> float:
        """Time base of the guard: monotonic wall time in plain real time (as the
        driver), sim time otherwise."""
        if self.sim_stamps:
            return self.rig.time_s
        return time.monotonic() - self._t0_mono

    def _stamp_now(self, header, t_sim: float) -> None:
        self._set_stamp(header.stamp, t_sim)
        header.frame_id = self.p["frame_id"]

    def _set_stamp(self, stamp, t_sim: float) -> None:
        """``stamp`` (in place) = sim time ``t_sim``, or the ROS clock in plain real time."""
        if self.sim_stamps:
            _stamp(stamp, t_sim)
        else:
            stamp.sec, stamp.nanosec = divmod(self.get_clock().now().nanoseconds,
                                              1_000_000_000)

    def _publish_clock(self, t_s: float) -> None:
        c = Clock()
        _stamp(c.clock, t_s)
        self.pub_clock.publish(c)

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params}
        safety = [n for n in changes if n in GUARD_PARAMS]
        if safety:
            merged = dict(self.p)
            merged.update(changes)
            try:
                cfg = guard_config_from(merged)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            ok, msg = self.rig.guard.reconfigure(cfg)
            if not ok:
                return SetParametersResult(successful=False, reason=msg)
        self.p.update(changes)
        return SetParametersResult(successful=True)

    def _ready_callback(self, topic):
        def cb(msg) -> None:
            self.ready_flags[topic] = bool(msg.data)
        return cb

    # ------------------------------------------------------------ inputs
    def _on_command(self, data: bytes) -> None:
        try:
            msg = read_voltage_command(data)
            value = msg.voltage_v
            # lock-step: the command answers sim time t if it reacts to the measurement
            # taken at t (or, without a measurement stamp, was computed at t)
            stamp_s = stamp_seconds(msg.measurement_stamp) or stamp_seconds(msg.stamp)
        except Exception as exc:
            value, stamp_s = exc, -math.inf
        res = self.rig.command(value, self.guard_now())
        self._cmd_count += 1
        if not res.accepted:
            self.get_logger().warning(
                f"rejected voltage command: {res.reason} "
                f"(total {self.rig.guard.status().rejected_commands})",
                throttle_duration_sec=1.0)
        elif res.reason.startswith("clamped"):
            self.get_logger().warning(f"voltage command {res.reason}", throttle_duration_sec=1.0)
        self._last_cmd_stamp_s = max(self._last_cmd_stamp_s, stamp_s)

    def _stamp_clock_s(self) -> float:
        """Now on the time base of the published stamps (sim time or the ROS clock)."""
        if self.sim_stamps:
            return self.rig.time_s
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_disturbance(self, msg) -> None:
        """Apply at once, or at ``header.stamp`` when that is still in the future."""
        d_u, d_a = msg.d_u_nm, msg.d_a_v
        if not all(isinstance(v, float) and math.isfinite(v) for v in (d_u, d_a)):
            self.get_logger().warning(f"rejected disturbance: d_u = {d_u!r} N*m, d_a = {d_a!r} V "
                                      "must be finite; keeping d_u = "
                                      f"{self.rig.d_u_nm:g} N*m, d_a = {self.rig.d_a_v:g} V")
            return
        at = _seconds(msg.header.stamp)
        self._pending_dist.append((at, d_u, d_a))
        self._pending_dist.sort(key=lambda e: e[0])
        self._apply_due_disturbances()

    def _apply_due_disturbances(self) -> None:
        now = self._stamp_clock_s()
        while self._pending_dist and self._pending_dist[0][0] <= now + 1e-9:
            at, d_u, d_a = self._pending_dist.pop(0)
            self.rig.set_disturbance(d_u, d_a)
            self.get_logger().info(f"disturbance at t = {self.rig.time_s:.3f} s (stamped "
                                   f"{at:.3f} s): d_u = {d_u:g} N*m, d_a = {d_a:g} V")

    # ------------------------------------------------------------ services
    def _on_arm(self, _req, resp):
        resp.success, resp.message = self.rig.guard.arm(self.guard_now())
        if resp.success:
            self.get_logger().info(f"arm: {resp.message}")
        else:
            self.get_logger().warning(f"arm refused: {resp.message}")
        self._publish_status()
        return resp

    def _on_estop(self, _req, resp):
        resp.success, resp.message = self.rig.guard.estop()
        self.get_logger().warning(f"estop: {resp.message}")
        self._publish_status()
        return resp

    def _on_reset(self, _req, resp):
        resp.success, resp.message = self.rig.guard.reset()
        self.get_logger().info(f"reset: {resp.message}")
        self._publish_status()
        return resp

    # ------------------------------------------------------------ the tick
    def tick(self, advance: bool = True) -> None:
        """One sensor period: guard -> plant -> sensors -> publish (``advance=False``:
        only sample and publish the current state)."""
        if self._pending_dist:
            self._apply_due_disturbances()
        r = self.rig.tick(self.guard_now()) if advance else self.rig.sample()
        t = r.time_s
        # One message object per topic, refilled every tick (publish serialises at
        # once): saves building two messages and their headers 1000 times a second.
        m, g = self._meas_msg, self._truth_msg
        self._set_stamp(m.header.stamp, t)
        m.tip_m = float(r.reading.tip_m)
        m.tip_valid = r.reading.tip_valid
        m.voltage_v = float(r.reading.voltage_v)
        m.current_a = float(r.reading.current_a)
        m.current_valid = r.reading.current_valid
        self.pub_meas.publish(m)

        g.header.stamp.sec = g.measurement_stamp.sec = m.header.stamp.sec
        g.header.stamp.nanosec = g.measurement_stamp.nanosec = m.header.stamp.nanosec
        x = r.state
        g.theta_rad = x[self.sl["theta"]].tolist()
        g.l_p_m = x[self.sl["l_p"]].tolist()
        g.p_nms = x[self.sl["p"]].tolist()
        g.phi_wb = x[self.sl["phi"]].tolist()
        g.q_c = x[self.sl["Q"]].tolist()
        g.tip_m = float(r.tip_m)
        g.voltage_v = float(r.applied_voltage_v)
        self.pub_truth.publish(g)
        self._published += 1
        if self.pub_clock is not None:
            self._publish_clock(t)
        key = (self.rig.guard.armed, self.rig.guard.estop_latched, self.rig.guard.faulted)
        if t >= self._next_status_s or key != self._last_status_key:
            self._publish_status()
            self._next_status_s = t + 1.0 / self.p["status_rate_hz"]

    def _on_timer(self) -> None:
        # every tick due on the wall schedule t0 + k * period / rtf (a callback may come
        # a little early: 5 % of a period counts as on time)
        now = time.monotonic()
        if self._timer_t0 is None:
            self._timer_t0 = now - self._timer_period_s
        due = int((now - self._timer_t0) / self._timer_period_s + 0.05)
        behind = due - self._timer_ticks
        limit = int(self.p["max_catchup_ticks"])
        if behind > limit:
            skipped = behind - limit
            self._overruns += skipped
            self._timer_ticks += skipped
            self.get_logger().warning(
                f"{skipped} tick(s) late by more than {limit} periods skipped at t = "
                f"{self.rig.time_s:.3f} s sim (total {self._overruns}); sim time now lags "
                "wall time", throttle_duration_sec=1.0)
            behind = limit
        for _ in range(max(1, behind)):
            if self.finished.is_set():
                return
            if self.p["duration_s"] and self.rig.time_s >= self.p["duration_s"] - 1e-9:
                self.finished.set()   # main's spin loop returns: exit 0
                return
            self.tick()
            self._timer_ticks += 1

    def _publish_status(self) -> None:
        s = self.rig.guard.status()
        msg = OutputStatus()
        self._stamp_now(msg.header, self.rig.time_s)
        msg.level = s.level
        msg.armed = s.armed
        msg.estop_latched = s.estop_latched
        msg.fault = s.fault
        msg.fault_reason = s.fault_reason
        msg.requested_voltage_v = float(s.requested_voltage_v)
        msg.output_voltage_v = float(s.output_voltage_v)
        msg.voltage_limit_v = float(s.voltage_limit_v)
        msg.slew_limit_v_per_s = float(s.slew_limit_v_per_s)
        msg.command_publishers = int(self.count_publishers(COMMAND_TOPIC))
        msg.rejected_commands = int(s.rejected_commands)
        self.rig.guard.set_command_publishers(msg.command_publishers)
        self._last_status_key = (s.armed, s.estop_latched, s.fault)
        if s.fault and s.fault_reason and getattr(self, "_logged_fault", "") != s.fault_reason:
            self._logged_fault = s.fault_reason
            self.get_logger().warning(f"output fault at t = {self.rig.time_s:.3f} s: "
                                      f"{s.fault_reason}")
        self.pub_status.publish(msg)
        self._status_published += 1

    # ------------------------------------------------------------ lock-step
    def run_lockstep(self, executor) -> None:
        """Advance as fast as possible, one lock-step period at a time."""
        ticks = max(1, int(round(self.p["lockstep_period_s"] / self.period_s)))
        timeout = float(self.p["lockstep_timeout_s"])
        # keyed by the resolved (absolute) names, as the startup_subscribers entries are
        pubs = {p.topic_name: p for p in (self.pub_meas, self.pub_truth, self.pub_status,
                                          self.pub_clock) if p is not None}
        wanted = {}
        for entry in self.p["startup_subscribers"]:
            topic, _, count = entry.partition("=")
            if topic not in pubs or pubs[topic] is None or not count.strip().isdigit():
                raise ValueError(f"startup_subscribers entry {entry!r} must be 'topic=count' "
                                 f"with topic in {sorted(t for t in pubs if pubs[t])}")
            wanted[topic] = int(count)

        def missing():
            # matched to our subscription (not only seen in the graph): an answer to the
            # sample at t = 0 sent before the match would be lost
            out = ([f"{COMMAND_TOPIC} matched publisher"]
                   if self.sub_cmd.get_publisher_count() == 0 else [])
            out += [f"{t} subscribers {pubs[t].get_subscription_count()}/{n}"
                    for t, n in wanted.items() if pubs[t].get_subscription_count() < n]
            out += [f"{t} = {'nothing received' if v is None else v}"
                    for t, v in self.ready_flags.items() if v is not True]
            return out

        t_start = time.monotonic()
        deadline = t_start + self.p["startup_wait_s"]
        while missing() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if missing():
            self.get_logger().warning(f"after {self.p['startup_wait_s']:g} s still missing: "
                                      f"{', '.join(missing())}; starting anyway")
        else:
            self.get_logger().info(f"graph matched after {time.monotonic() - t_start:.2f} s")
        settle = time.monotonic() + self.p["startup_settle_s"]
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.02)
        self.get_logger().info(f"lock-step: {ticks} tick(s) of {self.period_s * 1e3:g} ms per "
                               f"wait, wait <= {timeout * 1e3:g} ms")
        waiting = True
        wall0 = time.monotonic()
        duration = self.p["duration_s"]
        first = True
        cmds_seen = self._cmd_count
        while rclpy.ok(context=self.context):
            if duration and self.rig.time_s >= duration - 1e-9:
                break
            if first:
                self.tick(advance=False)   # the sample at t = 0, before any command
                first = False
            else:
                for _ in range(ticks):
                    self.tick()
            t_end = self.rig.time_s
            limit = time.monotonic() + (timeout if waiting else 0.0)
            while self._last_cmd_stamp_s < t_end - 0.5 * self.period_s:
                left = limit - time.monotonic()
                if left <= 0:
                    break
                executor.spin_once(timeout_sec=left)
            executor.spin_once(timeout_sec=0.0)   # services, disturbances
            got = self._last_cmd_stamp_s >= t_end - 0.5 * self.period_s
            # running on: any new command means a command source is back (it cannot
            # answer the newest sample of a sim that does not wait): wait again
            back = got or self._cmd_count > cmds_seen
            cmds_seen = self._cmd_count
            if waiting and not got:
                self.get_logger().warning(
                    f"lock-step: no command for t = {t_end:.3f} s within {timeout * 1e3:g} ms; "
                    "running on without waiting until commands come back")
                waiting = False
            elif not waiting and back:
                self.get_logger().info(f"lock-step: commands back at t = {t_end:.3f} s; "
                                       "waiting for them again")
                waiting = True
        wall = time.monotonic() - wall0
        self.get_logger().info(f"lock-step done: {self.rig.time_s:.3f} s sim in {wall:.2f} s "
                               f"wall ({self.rig.time_s / max(wall, 1e-9):.2f} x real time)")


def _drop_realtime_scheduling() -> bool:
    """Put every thread of this process back on SCHED_OTHER if it runs under a real-time
    policy; True if it did."""
    if not hasattr(os, "sched_getscheduler") or \
            os.sched_getscheduler(0) not in (os.SCHED_FIFO, os.SCHED_RR):
        return False
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass   # a thread that just ended
    return True


def main(args=None) -> int:
    rclpy.init(args=args)
    node, executor = start_node(SimNode, "hasel_sim")
    if node is None:
        return 1
    rc = 0
    node.get_logger().info(f"executor: {executor_name(executor)}")
    if node.lockstep and _drop_realtime_scheduling():
        node.get_logger().warning("lock-step runs as fast as it can: SCHED_FIFO/RR dropped to "
                                  "normal scheduling (a busy real-time process starves its "
                                  "core); rt_priority is for the real-time graph")
    print("hasel_sim READY", flush=True)
    try:
        if node.lockstep:
            node.run_lockstep(executor)
        else:
            spin(executor, node.context, stop=node.finished)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        rc = int(exc.code or 0)
    finally:
        if node.rig.substep_retries:
            print(f"hasel_sim: {node.rig.substep_retries} period(s) needed smaller integrator "
                  "steps (implicit step did not converge at the full period)", flush=True)
        if node._overruns:
            print(f"hasel_sim: {node._overruns} tick(s) skipped (more than "
                  f"max_catchup_ticks late)", flush=True)
        print(f"hasel_sim: exit at t = {node.rig.time_s:.3f} s sim after "
              f"{node._published} measurements and {node._status_published} "
              "output status messages", flush=True)
        executor.shutdown(timeout_sec=0.1)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
