"""`colcon build` of this repository, as a ROS 2 user runs it, into a temporary
folder; then every package imports from that install and a node starts from
``lib/<pkg>`` (issue 19). colcon-core and colcon-ros come pinned from
requirements/python.txt; the ROS 2 CMake packages are the workspace venv's.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
PACKAGES = sorted(p.parent.name for p in ROOT.glob("hasel_*/package.xml"))

pytestmark = pytest.mark.slow


def _run(cmd, env, cwd, timeout):
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd[:3]} rc {r.returncode}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return r


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = VENV / "bin" / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv (requirements/python.txt; bash scripts/setup.sh)")
    ws = tmp_path_factory.mktemp("colcon_ws")
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV),
               PATH=f"{VENV / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
               COLCON_HOME=str(ws / "colcon_home"))
    env.pop("PYTHONPATH", None)
    _run([str(colcon), "--log-base", str(ws / "log"), "build", "--base-paths", str(ROOT),
          "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
          "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF", "-G", "Ninja"],
         env, ws, timeout=900)
    return ws / "install"


def _install_env(install: Path) -> dict:
    site = [str(p) for p in sorted(install.glob("*/lib/python3*/site-packages"))]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(site)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([*(str(install / p) for p in PACKAGES), str(VENV)])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def test_colcon_finds_every_package(install):
    # every package folder of the repo has a package.xml and was built
    folders = sorted(p.name for p in ROOT.glob("hasel_*") if p.is_dir())
    assert PACKAGES == folders
    for pkg in PACKAGES:
        assert (install / pkg / "share" / pkg / "package.xml").is_file(), pkg
        assert (install / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()


def test_every_package_imports_from_the_install(install):
    env = _install_env(install)
    code = ("import importlib, sys\n"
            "for name in sys.argv[1:]:\n"
            "    m = importlib.import_module(name)\n"
            "    print(name, m.__file__)\n")
    out = _run([sys.executable, "-c", code, *PACKAGES], env, install, timeout=120).stdout
    files = dict(line.split(" ", 1) for line in out.strip().splitlines())
    for pkg in PACKAGES:
        assert files[pkg].startswith(str(install)), f"{pkg} imported from {files[pkg]}, not the install"


def test_launch_and_config_files_are_real_files_in_share(install):
    share = install / "hasel_bringup" / "share" / "hasel_bringup"
    for f in ("launch/sim.launch.py", "launch/rig.launch.py", "launch/sim.launch.xml",
              "config/sim_graph.yaml"):
        assert (share / f).is_file() and not (share / f).is_symlink(), f
    assert not (share / "launch").is_symlink()


def test_a_node_starts_from_lib_pkg(install):
    exe = install / "hasel_sim" / "lib" / "hasel_sim" / "hasel_sim"
    assert exe.is_file() and os.access(exe, os.X_OK)
    env = _install_env(install)
    from ros_helpers import DomainLease
    with DomainLease() as lease:
        env["ROS_DOMAIN_ID"] = str(lease.domain_id)
        env["ROS_LOG_DIR"] = str(install.parent / "ros_log")
        proc = subprocess.Popen([str(exe), "--ros-args", "-p", "duration_s:=0.5"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out, _ = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, out
    assert "hasel_sim READY" in out, out
    assert shutil.which("hasel_sim", path=str(exe.parent)) == str(exe)


def test_command_line_tools_are_in_bin_and_hasel_batch_in_lib_too(install):
    """Tools go where a user's shell finds them (``bin/``, on PATH once the install is
    sourced); ``hasel-batch`` also to ``lib/hasel_batch/`` for ``ros2 run`` (issue 27).
    Nodes stay in ``lib/<pkg>/`` only."""
    for pkg, tool in (("hasel_batch", "hasel-batch"), ("hasel_identification", "hasel-identify"),
                      ("hasel_diagnosis", "hasel-diagnose")):
        exe = install / pkg / "bin" / tool
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    ros2_run = install / "hasel_batch" / "lib" / "hasel_batch" / "hasel-batch"
    assert ros2_run.is_file() and os.access(ros2_run, os.X_OK)
    assert ros2_run.read_text() == (install / "hasel_batch" / "bin" / "hasel-batch").read_text()
    assert not (install / "hasel_sim" / "bin" / "hasel_sim").exists()


def test_the_documented_install_step_sources_the_workspace(install):
    """docs/ros.md's install step: colcon-core writes ``setup.sh`` (``setup.bash`` comes
    from colcon-bash, part of colcon-common-extensions on a ROS installation); sourcing it
    in a plain shell puts the tools on PATH, the packages on AMENT_PREFIX_PATH and
    PYTHONPATH."""
    import importlib.util

    assert (install / "setup.sh").is_file() and (install / "local_setup.sh").is_file()
    assert (install / "setup.bash").is_file() == (importlib.util.find_spec("colcon_bash") is not None)
    docs = (ROOT / "docs" / "ros.md").read_text()
    assert "source install/setup.sh" in docs
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
    script = (f'. "{install}/setup.sh" && command -v hasel-batch && hasel-batch --help >/dev/null '
              '&& echo "AMENT=$AMENT_PREFIX_PATH" && echo "PYTHONPATH=$PYTHONPATH"')
    out = _run(["sh", "-c", script], env, install, timeout=120).stdout.splitlines()
    assert out[0] == str(install / "hasel_batch" / "bin" / "hasel-batch"), out
    ament = next(line for line in out if line.startswith("AMENT=")).split("=", 1)[1].split(":")
    assert str(install / "hasel_sim") in ament and str(install / "hasel_bringup") in ament
    assert str(install / "hasel_model") in next(line for line in out if line.startswith("PYTHONPATH="))


def test_documented_precompile_fills_numbas_cache_in_the_install(install):
    """docs/ros.md: after colcon build, one warm_up() compiles the fast path into the
    install (numba's in-tree cache), and the sim then starts without compiling."""
    env = _install_env(install)
    env.pop("NUMBA_CACHE_DIR", None)
    _run([sys.executable, "-c", "from hasel_model.fast import warm_up; warm_up()"], env, install,
         timeout=600)
    caches = list(install.glob("hasel_model/lib/python3*/site-packages/hasel_model/fast/__pycache__"))
    assert caches and any(caches[0].glob("kernel.*.nbi")), caches
    from ros_helpers import DomainLease

    from hasel_sim.fast_cache import COMPILING_TEXT
    exe = install / "hasel_sim" / "lib" / "hasel_sim" / "hasel_sim"
    with DomainLease() as lease:
        env["ROS_DOMAIN_ID"] = str(lease.domain_id)
        env["ROS_LOG_DIR"] = str(install.parent / "ros_log")
        r = _run([str(exe), "--ros-args", "-p", "duration_s:=0.2"], env, install, timeout=120)
    assert "hasel_sim READY" in r.stdout + r.stderr
    assert COMPILING_TEXT not in r.stdout + r.stderr
