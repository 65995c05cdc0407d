"""The driver node's parameter table (hasel_ros's table format). Imports no rclpy.

A table maps ``name -> (default, description, (min, max) or None, read_only)``;
``hasel_driver/config/driver.yaml`` lists the same defaults (a test checks that).
"""
from __future__ import annotations

from .output_params import GUARD_PARAMETERS

__all__ = ["PARAMETERS"]

PARAMETERS = {
    "backend": ("modbus", "hardware backend (hasel_driver.backends): 'modbus' (the networked "
                "DAQ), 'mock' (in-process, no hardware) or 'package.module:factory'", None, True),
    "rate_hz": (500.0, "I/O loop rate: DAC write + sample + measurement publish, Hz",
                (1.0, 2000.0), True),
    "status_rate_hz": (20.0, "OutputStatus publish rate, Hz (also published on every change)",
                       (0.1, 1000.0), True),
    **GUARD_PARAMETERS,   # the output guard's (shared with the sim: output_params.py)
    "drop_commands_stamped_before_arm": (True, "ignore commands whose header stamp is older "
                                         "than the last arm (queued before arming); needs the "
                                         "command source on the same clock", None, False),
    "publisher_check_period_s": (0.5, "how often the command topic's publishers are counted, s",
                                 (0.05, 60.0), True),
    "daq_config_file": ("", "DAQ register map YAML; empty = packaged config/labjack_t7.yaml",
                        None, True),
    "daq_host": ("", "DAQ address; empty = host from the DAQ YAML", None, True),
    "daq_port": (0, "DAQ Modbus TCP port; 0 = port from the DAQ YAML", (0, 65535), True),
    "daq_timeout_s": (0.0, "per-request timeout, s (a timeout counts as link loss); 0 = "
                      "timeout_s from the DAQ YAML", (0.0, 10.0), True),
    "link_ride_through_s": (0.15, "a DAQ request not answered in time is sent again at once "
                            "on a fresh connection while the last answered one was sent "
                            "less than this long ago, s; keep it below the DAQ's device "
                            "watchdog (0.2 s) minus the network's transit time; 0 = every "
                            "miss is a lost link (hasel_driver.link)", (0.0, 0.99), True),
    "reconnect_period_s": (0.5, "retry period after the DAQ link is lost, s", (0.01, 60.0),
                           False),
    "exit_hold_s": (0.2, "on exit, keep writing 0 V for this long before closing the link, s",
                    (0.0, 10.0), True),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
}
