"""Real-rig driver for HASEL actuators: output safety core, hardware backends
(a registry: Modbus TCP DAQ, an in-process mock), the link to the DAC and the way
out, a DAQ emulator, and the rclpy driver node on the output-stage base it shares
with the sim.

Only ``hasel_driver.nodes`` imports rclpy (its ``output_params`` and
``driver_params`` tables do not); ``safety``, ``backend``, ``backends``,
``mock_backend``, ``link``, ``modbus_daq`` and ``emulator`` are pure Python.
"""
