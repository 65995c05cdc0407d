"""The sim uses the driver's safety core and output-stage base, never its hardware side."""
import subprocess
import sys


def test_sim_node_does_not_import_pymodbus_or_the_modbus_backend():
    code = ("import sys; import hasel_sim.nodes.sim_node; "
            "print(sorted(m for m in sys.modules if m.startswith('pymodbus') "
            "or m in ('hasel_driver.modbus_daq', 'hasel_driver.emulator', 'hasel_driver.backends')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
