"""hasel_sim node: the simulated rig behind the driver's topics (measurement, output
status, arm/estop/reset through :mod:`hasel_driver.nodes.output_stage`), plus the
sim-only ground truth and disturbance. When to tick: :mod:`hasel_sim.schedule` (real
time, paced with ``/clock``, lock-step; under ``use_sim_time`` the sim owns ``/clock``
and its timer runs on the steady clock); see ``docs/graph.md``.
``hasel_sim --ros-args --params-file hasel_sim/config/sim.yaml``"""
from __future__ import annotations

import math
import sys
import threading
import time

import rclpy.clock
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from hasel_driver.nodes.output_stage import OutputStageNode
from hasel_interfaces.msg import Disturbance, RigMeasurement, StateEstimate, VoltageCommand
from hasel_ros import names, qos
from hasel_ros.params import declare_table
from hasel_ros.spin import run, spin
from hasel_ros.stamps import msg_seconds, set_stamp, stamp_seconds
from hasel_ros.wire import read_voltage_command

from .. import schedule as sch
from ..disturbances import DisturbanceError
from ..fast_cache import COMPILING_TEXT, fast_path_cached
from ..sample_clock import SampleClock
from .sim_lockstep import run_lockstep
from .sim_messages import TickMessages
from .sim_params import PARAMETERS, build_rig, sensor_parameters


class SimNode(OutputStageNode):
    """The simulated plant node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("hasel_sim", **kwargs)
        p = declare_table(self, PARAMETERS)
        p.update(declare_table(self, sensor_parameters()))
        self.period_s = 1.0 / p["sensor_rate_hz"]
        tb = sch.TimeBase(p["real_time_factor"], p["publish_clock"],
                      bool(self.get_parameter("use_sim_time").value))
        self.sim_stamps, self.lockstep = tb.sim_stamps, tb.lockstep
        if p["publish_clock"] != self.sim_stamps:    # report the value in effect
            self.set_parameters([Parameter("publish_clock", value=self.sim_stamps)])
            p["publish_clock"] = self.sim_stamps
        self.rig = build_rig(p)
        model = self.rig.model
        self.init_output_stage(self.rig.guard, p, count_publishers_on_status=True)
        self.msgs = TickMessages(model.n, model.layout.slices, p["frame_id"])
        self._t0_mono = time.monotonic()
        self._due_s: float | None = None   # wall time the running timer tick was due
        self._sample_clock = SampleClock()
        self._last_cmd_stamp_s, self._cmd_count, self._published = -math.inf, 0, 0
        self._next_status_s = 0.0
        self.finished = threading.Event()   # duration_s reached (paced modes): stop spinning
        self.pub_meas = self.create_publisher(RigMeasurement, names.MEASUREMENT, qos.MEASUREMENT.pub)
        self.pub_truth = self.create_publisher(StateEstimate, names.GROUND_TRUTH,
                                               qos.GROUND_TRUTH.pub)
        self.pub_clock = (self.create_publisher(Clock, names.CLOCK, qos.CLOCK.pub)
                          if self.sim_stamps else None)
        self.sub_cmd = self.create_subscription(VoltageCommand, names.VOLTAGE_COMMAND,
                                                self._on_command, qos.VOLTAGE_COMMAND.sub, raw=True)
        self.create_subscription(Disturbance, names.DISTURBANCE, self._on_disturbance,
                                 qos.DISTURBANCE.sub)
        self.ready_flags = {}    # latest flag per startup_ready_topics entry (None: none yet)
        for topic in sch.validate_ready_topics(p["startup_ready_topics"]) if self.lockstep else ():
            self.ready_flags[topic] = None
            self.create_subscription(Bool, topic, lambda m, t=topic: self.ready_flags.__setitem__(
                t, bool(m.data)), qos.READY.sub)
        self.get_logger().info(f"simulated rig: {self.rig.describe()}; sensor "
                               f"{p['sensor_rate_hz']:g} Hz, {tb.describe()}")
        if self.pub_clock is not None:
            if shared := sch.shared_clock_warning(self.get_namespace(), self.pub_clock.topic_name):
                self.get_logger().warning(shared)   # two rigs would cross on /clock
            self._publish_clock(0.0)
        if self.rig.integrator == "fast":
            from hasel_model.fast import warm_up
            if not fast_path_cached():   # a fresh colcon install: ~40 s, once
                self.get_logger().info(COMPILING_TEXT)
            warm_up()   # load the compiled kernels now, not in the first tick (345 ms)
        if self.lockstep and sch.drop_realtime_scheduling():
            self.get_logger().warning("lock-step runs as fast as it can: SCHED_FIFO/RR dropped "
                                      "to normal scheduling; rt_priority is for real time")
        self.catchup = None if self.lockstep else sch.CatchUpTimer(
            self.period_s / tb.real_time_factor, p["max_catchup_ticks"])
        if self.catchup is not None:   # the steady clock: never a timer waiting on /clock
            self.create_timer(self.catchup.wall_period_s, self.quiet_on_shutdown(self._on_timer),
                              clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))

    def guard_now(self) -> float:
        """Monotonic wall time in plain real time (as the driver), sim time otherwise."""
        return self.rig.time_s if self.sim_stamps else time.monotonic() - self._t0_mono

    def stamp_header(self, header) -> None:
        self._set_stamp(header.stamp, self.rig.time_s)
        header.frame_id = self.p["frame_id"]

    def check_parameters(self, changes: dict) -> str | None:
        if changes.get("publish_clock", self.sim_stamps) != self.sim_stamps:
            return f"publish_clock is fixed at start (in effect: {self.sim_stamps})"
        return None

    def _set_stamp(self, stamp, t_sim: float) -> None:
        if self.sim_stamps:
            set_stamp(stamp, t_sim)
            return
        # a timer tick: when it was due (a DAQ's sample clock; hasel_sim.sample_clock)
        t_ns = self._sample_clock.stamp_ns(self.get_clock().now().nanoseconds,
                                           time.monotonic(), self._due_s)
        stamp.sec, stamp.nanosec = divmod(t_ns, 1_000_000_000)

    def _publish_clock(self, t_s: float) -> None:
        c = Clock()
        set_stamp(c.clock, t_s)
        self.pub_clock.publish(c)

    def _on_command(self, data: bytes) -> None:
        try:
            msg = read_voltage_command(data)
            value = msg.voltage_v
            # lock-step: the command answers sim time t if it reacts to the sample at t
            stamp_s = stamp_seconds(msg.measurement_stamp) or stamp_seconds(msg.stamp)
        except Exception as exc:
            value, stamp_s = exc, -math.inf
        self.submit_command(value, self.guard_now())
        self._cmd_count += 1
        self._last_cmd_stamp_s = max(self._last_cmd_stamp_s, stamp_s)

    def _on_disturbance(self, msg) -> None:
        try:
            self.rig.schedule_disturbance(msg_seconds(msg.header.stamp), msg.d_u_nm, msg.d_a_v)
        except DisturbanceError as exc:
            self.get_logger().warning(f"rejected disturbance: {exc}; keeping d_u = "
                                      f"{self.rig.d_u_nm:g} N*m, d_a = {self.rig.d_a_v:g} V")
        self._apply_due_disturbances()

    def _apply_due_disturbances(self) -> None:
        now = self.rig.time_s if self.sim_stamps else self.get_clock().now().nanoseconds * 1e-9
        for d in self.rig.apply_due_disturbances(now):
            self.get_logger().info(f"disturbance at t = {self.rig.time_s:.3f} s (stamped "
                                   f"{d.at_s:.3f} s): d_u = {d.d_u_nm:g} N*m, d_a = {d.d_a_v:g} V")

    def tick(self, advance: bool = True) -> None:
        """One sensor period: guard -> plant -> sensors -> publish (``advance=False``:
        only sample and publish the current state)."""
        if len(self.rig.disturbances):
            self._apply_due_disturbances()
        r = self.rig.tick(self.guard_now()) if advance else self.rig.sample()
        self.msgs.fill(r, self._set_stamp)
        self.publish_sample()
        self._published += 1
        if self.pub_clock is not None:
            self._publish_clock(r.time_s)
        if r.time_s >= self._next_status_s or self.status_changed():
            self.publish_status()
            self._next_status_s = r.time_s + 1.0 / self.p["status_rate_hz"]

    def publish_sample(self) -> None:
        """Publish the newest measurement and ground truth (a tick's, or again, unchanged:
        the lock-step re-send)."""
        self.pub_meas.publish(self.msgs.measurement)
        self.pub_truth.publish(self.msgs.truth)

    def _on_timer(self) -> None:
        run_now, skipped = self.catchup.due(time.monotonic())
        if skipped:
            self.get_logger().warning(self.catchup.skip_text(skipped, self.rig.time_s),
                                      throttle_duration_sec=1.0)
        try:
            for due_s in self.catchup.scheduled_s(run_now):
                if self.p["duration_s"] and self.rig.time_s >= self.p["duration_s"] - 1e-9:
                    self.finished.set()   # the spin loop returns: exit 0
                    return
                self._due_s = due_s
                self.tick()
        finally:
            self._due_s = None   # stamps outside a timer tick are "now"

    def on_exit(self) -> int:
        over = self.catchup.overruns if self.catchup is not None else 0
        for line in self.rig.exit_notes() + [f"{over} tick(s) skipped (more than "
                                             "max_catchup_ticks late)"] * bool(over) + [
                f"exit at t = {self.rig.time_s:.3f} s sim after {self._published} measurements "
                f"and {self.status_published} output status messages"]:
            print(f"hasel_sim: {line}", flush=True)
        return 0


def main(args=None) -> int:
    return run(SimNode, "hasel_sim", args, spin_with=lambda node, executor: (
        run_lockstep(node, executor) if node.lockstep
        else spin(executor, node.context, stop=node.finished)))


if __name__ == "__main__":
    sys.exit(main())
