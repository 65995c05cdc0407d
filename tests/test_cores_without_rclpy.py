"""The pure-Python cores import, module by module, with rclpy made unimportable.

Each check runs in a fresh interpreter whose ``sys.meta_path`` refuses
``rclpy`` (and the ROS message packages), then imports the package and walks
every submodule with pkgutil, so modules added later are covered too.

Covered: ``hasel_model``, ``hasel_identification``, ``hasel_diagnosis``
entirely; ``hasel_control`` and ``hasel_estimation`` except their ``nodes``
subpackage (docs/architecture.md: the cores never import rclpy, only the
thin nodes do); ``hasel_ros`` except its rclpy modules (qos, params, spin, diagnostics).
"""
import importlib.util
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent(
    """
    import importlib, pkgutil, sys

    BLOCKED = ("rclpy", "rosidl_runtime_py", "hasel_interfaces", "std_msgs", "std_srvs")

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked: this core must not import ROS")
            return None

    sys.meta_path.insert(0, Block())
    pkg, skip = sys.argv[1], sys.argv[2:]
    top = importlib.import_module(pkg)
    names, errors = [pkg], []

    def onerror(name):
        errors.append((name, repr(sys.exc_info()[1])))

    for info in pkgutil.walk_packages(top.__path__, pkg + ".", onerror=onerror):
        if any(info.name == s or info.name.startswith(s + ".") for s in skip):
            continue
        try:
            importlib.import_module(info.name)
            names.append(info.name)
        except BaseException as exc:
            errors.append((info.name, repr(exc)))
    leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    for n in names:
        print("imported", n)
    for n, e in errors:
        print("FAILED", n, e)
    if leaked:
        print("LEAKED", leaked)
    sys.exit(1 if errors or leaked else 0)
    """
)

CORES = [
    ("hasel_model", []),
    ("hasel_identification", []),
    ("hasel_diagnosis", []),
    ("hasel_control", ["hasel_control.nodes"]),
    ("hasel_estimation", ["hasel_estimation.nodes"]),
    # the graph contract's ROS-free half (names, stamps, wire, model_params): the bag
    # readers of hasel_identification use the names without ROS
    ("hasel_ros", ["hasel_ros.qos", "hasel_ros.params", "hasel_ros.spin",
                   "hasel_ros.diagnostics"]),
]


def _probe(pkg, skip):
    return subprocess.run([sys.executable, "-c", PROBE, pkg, *skip], capture_output=True,
                          text=True, timeout=120)


def test_blocker_really_blocks_rclpy():
    """Sanity check of the probe: a module importing rclpy must fail under it."""
    probe = PROBE.replace("top = importlib", "import rclpy\ntop = importlib")
    r = subprocess.run([sys.executable, "-c", probe,
                        "json"], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "blocked" in r.stderr, r.stdout + r.stderr


def test_hasel_model_imports_without_rclpy():
    r = _probe("hasel_model", [])
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert "imported hasel_model" in r.stdout


@pytest.mark.parametrize("pkg,skip", CORES[1:], ids=[c[0] for c in CORES[1:]])
def test_core_imports_without_rclpy(pkg, skip):
    if importlib.util.find_spec(pkg) is None:
        pytest.skip(f"{pkg} is not installed (run scripts/setup.sh)")
    r = _probe(pkg, skip)
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
