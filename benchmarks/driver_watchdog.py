"""Benchmark: time from the last valid voltage command to 0 V at the DAC.

Runs the DAQ emulator (Modbus TCP on loopback) in this process and the
hasel_driver node as a separate process, with the default parameters
(watchdog 50 ms, effective slew 100 kV/s). Each trial: reset, arm, command
``--volts`` for 0.2 s at 200 Hz, stop commanding, and measure on the
emulator's record of DAC writes when the first 0 V value arrives.

The in-run baseline is the time the rules allow: the watchdog timeout plus
the discharge ramp (volts / effective slew rate). Prints min/median/max, the
ratio of the worst case to that baseline, and ends with
``watchdog_to_zero_ms_max: X``.

    .venv/bin/python benchmarks/driver_watchdog.py [--trials 20] [--volts 1000]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from ros_helpers import DomainLease, launch_executable, ros_context, ros_env  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--volts", type=float, default=1000.0)
    args = ap.parse_args()
    if args.trials < 1:
        ap.error("--trials must be >= 1")

    os.environ.setdefault("ROS_LOG_DIR", "/tmp/hasel-ros-log")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from hasel_driver.emulator import DaqEmulator, FirstOrderPlant
    from hasel_driver.modbus_daq import DaqConfig
    from hasel_driver.nodes.driver_params import PARAMETERS
    from hasel_driver.nodes.output_params import guard_config_from
    from hasel_interfaces.msg import VoltageCommand
    from hasel_ros.names import OUTPUT_ARM as ARM_SERVICE
    from hasel_ros.names import OUTPUT_RESET as RESET_SERVICE
    from hasel_ros.names import VOLTAGE_COMMAND as COMMAND_TOPIC

    cfg = guard_config_from({k: v[0] for k, v in PARAMETERS.items()})
    allowed_ms = (cfg.watchdog_timeout_s + args.volts / cfg.effective_discharge_v_per_s) * 1e3

    emu = DaqEmulator(DaqConfig.from_yaml(ROOT / "hasel_driver" / "config" / "labjack_t7.yaml"),
                      FirstOrderPlant(), port=0).start()
    lease = DomainLease()
    env = ros_env(lease.domain_id)
    proc = launch_executable(env, "hasel_driver", name="hasel_driver", args=[
        "--ros-args", "--params-file", str(ROOT / "hasel_driver" / "config" / "driver.yaml"),
        "-p", f"daq_port:={emu.port}"])
    delays_ms: list[float] = []
    try:
        proc.wait_for_line(r"DAQ link up", timeout=30)
        with ros_context(lease.domain_id) as ctx:
            import rclpy

            node = rclpy.create_node("watchdog_bench", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            pub = node.create_publisher(VoltageCommand, COMMAND_TOPIC, 10)
            arm = node.create_client(Trigger, ARM_SERVICE)
            reset = node.create_client(Trigger, RESET_SERVICE)

            def spin_until(pred, timeout, what):
                deadline = time.monotonic() + timeout
                while not pred():
                    if time.monotonic() > deadline:
                        raise RuntimeError(f"timed out waiting for {what}")
                    ex.spin_once(timeout_sec=0.01)

            def call(cli):
                fut = cli.call_async(Trigger.Request())
                spin_until(fut.done, 5, "service")
                return fut.result()

            spin_until(lambda: pub.get_subscription_count() > 0 and arm.service_is_ready()
                       and reset.service_is_ready(), 20, "driver discovery")
            for trial in range(args.trials):
                call(reset)
                if not call(arm).success:
                    raise RuntimeError("arm refused")
                t_end = time.monotonic() + 0.2
                nxt = time.monotonic()
                t_last = None
                while time.monotonic() < t_end:
                    if time.monotonic() >= nxt:
                        m = VoltageCommand()
                        m.voltage_v = args.volts
                        pub.publish(m)
                        t_last = time.monotonic()
                        nxt += 0.005
                    ex.spin_once(timeout_sec=0.001)
                reached = emu.writes()[-1].voltage_v
                if abs(reached - args.volts) > 1e-3:
                    raise RuntimeError(f"trial {trial}: output {reached} V never reached "
                                       f"{args.volts} V")

                def zero_after(t_last=t_last):
                    return next((w for w in emu.writes() if w.t_s > t_last and w.voltage_v == 0.0),
                                None)
                spin_until(lambda: zero_after() is not None, 2.0, "0 V at the DAC")
                delays_ms.append((zero_after().t_s - t_last) * 1e3)
                emu.clear_writes()
            node.destroy_node()
    finally:
        proc.stop()
        emu.stop()
        lease.release()

    worst = max(delays_ms)
    print(f"trials: {len(delays_ms)}  command: {args.volts:g} V  watchdog: "
          f"{cfg.watchdog_timeout_s * 1e3:g} ms  ramp: {args.volts:g} V at "
          f"{cfg.effective_discharge_v_per_s:g} V/s")
    print(f"last valid command -> 0 V at the DAC: min {min(delays_ms):.1f} ms, "
          f"median {statistics.median(delays_ms):.1f} ms, max {worst:.1f} ms")
    print(f"baseline (timeout + ramp allowed by the rules): {allowed_ms:.1f} ms; "
          f"max / baseline = {worst / allowed_ms:.2f}")
    print(f"watchdog_to_zero_ms_max: {worst:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
