"""The launch files of hasel_bringup start the graphs of its YAML descriptions.

`launch` and `launch_ros` are not on the package index here, so the launch files
are executed against a recording stand-in of the few classes they use: each
constructor's arguments are kept, and the test checks what a ROS installation
would start (packages, executables, names, parameter files, conditions, arguments).
The XML file is parsed and compared with the Python one.
"""
from __future__ import annotations

import ast
import importlib.util
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "hasel_bringup" / "launch"
ARGS = {"namespace", "use_sim_time", "record", "bag_dir"}
# rclpy's TimeSource subscribes to the absolute /clock; every node of a rig reads the
# relative clock instead (the rig's own, tests/test_graph_two_namespaces.py)
CLOCK_REMAP = ("/clock", "clock")


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_modules() -> dict:
    names = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument"],
        "launch.conditions": ["IfCondition"],
        "launch.substitutions": ["EqualsSubstitution", "LaunchConfiguration", "PathJoinSubstitution"],
        "launch_ros.actions": ["Node"],
        "launch_ros.parameter_descriptions": ["ParameterValue"],
        "launch_ros.substitutions": ["FindPackageShare"],
    }
    mods = {"launch_ros": types.ModuleType("launch_ros")}
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (_Recorded,), {}))
        mods[mod] = m
    return mods


def _run(path: Path):
    mods = _stub_modules()
    saved = {k: sys.modules.get(k) for k in mods}
    sys.modules.update(mods)
    try:
        spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def _console_scripts(pkg: str) -> set:
    tree = ast.parse((ROOT / pkg / "setup.py").read_text())
    return {node.value.split("=")[0].strip() for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and "=" in node.value and ":main" in node.value}


def _parts(ld):
    actions = ld.args[0]
    args = {a.args[0]: a.kwargs for a in actions if type(a).__name__ == "DeclareLaunchArgument"}
    nodes = [a.kwargs for a in actions if type(a).__name__ == "Node"]
    return args, nodes


def _config_files(node):
    out = []
    for p in node.get("parameters", []):
        if type(p).__name__ == "PathJoinSubstitution":
            share, sub, name = p.args[0]
            out.append((share.args[0], sub, name))
    return out


@pytest.mark.parametrize("name, extra_args, expected", [
    ("sim.launch.py", {"estimator"},
     {"hasel_recorder", "hasel_sim", "truth_estimator", "hasel_estimator", "hasel_controller"}),
    ("rig.launch.py", {"daq_host", "daq_port"},
     {"hasel_recorder", "hasel_driver", "hasel_estimator", "hasel_controller"}),
])
def test_launch_file_starts_the_graph(name, extra_args, expected):
    args, nodes = _parts(_run(LAUNCH / name))
    assert set(args) == ARGS | extra_args
    assert {n["executable"] for n in nodes} == expected
    for n in nodes:
        # the executable exists in that package; one node name per process, under the namespace
        assert n["executable"] in _console_scripts(n["package"]), n
        assert n["name"] == n["executable"]
        assert type(n["namespace"]).__name__ == "LaunchConfiguration"
        assert n["namespace"].args == ("namespace",)
        # every node gets use_sim_time, typed as a bool
        flags = [p for p in n["parameters"] if isinstance(p, dict) and "use_sim_time" in p]
        assert flags and flags[0]["use_sim_time"].kwargs == {"value_type": bool}
        # one clock per rig: /clock remapped to the rig's own <namespace>/clock
        assert [tuple(r) for r in n.get("remappings", [])] == [CLOCK_REMAP], n
        # params files come from share/<pkg>/config and exist in the package
        for pkg, sub, fname in _config_files(n):
            assert sub == "config" and (ROOT / pkg / "config" / fname).is_file(), (pkg, fname)
    if "estimator" in args:
        assert args["estimator"]["choices"] == ["truth", "ekf"]
        chosen = {n["executable"]: n["condition"].args[0].args for n in nodes
                  if n["executable"] in ("truth_estimator", "hasel_estimator")}
        assert chosen["truth_estimator"][1] == "truth" and chosen["hasel_estimator"][1] == "ekf"


def test_xml_launch_file_matches_the_python_one():
    _, py_nodes = _parts(_run(LAUNCH / "sim.launch.py"))
    root = ET.parse(LAUNCH / "sim.launch.xml").getroot()
    assert {a.get("name") for a in root.iter("arg")} == ARGS | {"estimator"}
    xml_nodes = {(n.get("pkg"), n.get("exec"), n.get("name")) for n in root.iter("node")}
    assert xml_nodes == {(n["package"], n["executable"], n["name"]) for n in py_nodes}
    for n in root.iter("node"):
        assert n.get("namespace") == "$(var namespace)"
        names = {p.get("name") for p in n.iter("param")}
        assert "use_sim_time" in names
        assert [(r.get("from"), r.get("to")) for r in n.iter("remap")] == [CLOCK_REMAP]
        for p in n.iter("param"):
            if p.get("from"):
                pkg = p.get("from").split("find-pkg-share ")[1].split(")")[0]
                fname = p.get("from").rsplit("/", 1)[1]
                assert (ROOT / pkg / "config" / fname).is_file()


def test_workspace_share_holds_real_directories():
    """ros2launch's search of share/<pkg> does not follow directory symlinks: the
    workspace layout (scripts/ament_link.py) links file by file."""
    share = Path(sys.prefix) / "share" / "hasel_bringup"
    if not (share / "package.xml").exists():
        pytest.skip("not the workspace venv of scripts/setup.sh")
    for sub in ("config", "launch"):
        assert (share / sub).is_dir() and not (share / sub).is_symlink()
    assert sorted(p.name for p in (share / "launch").iterdir()) == sorted(p.name for p in LAUNCH.iterdir())
    assert (share / "launch" / "sim.launch.py").resolve() == (LAUNCH / "sim.launch.py").resolve()


def test_params_files_apply_under_any_node_name_and_namespace():
    """A params file keyed by the node's name stops applying once launch renames the node
    or puts it in a namespace; the packaged ones use the ``/**`` wildcard."""
    import yaml

    for f in sorted(ROOT.glob("hasel_*/config/*.yaml")):
        data = yaml.safe_load(f.read_text())
        if not isinstance(data, dict) or not any(
                isinstance(v, dict) and "ros__parameters" in v for v in data.values()):
            continue          # a graph description or a DAQ map, not a params file
        assert list(data) == ["/**"], f"{f.relative_to(ROOT)}: keys {list(data)}"


def test_launch_files_say_what_sim_time_gives():
    """They once claimed ``use_sim_time:=true`` gave lock-step; the sim runs at 1 x real
    time on it (lock-step is ``real_time_factor: 0``). The argument's description says so."""
    for name in ("sim.launch.py", "rig.launch.py"):
        args, _ = _parts(_run(LAUNCH / name))
        text = args["use_sim_time"]["description"]
        assert "clock" in text and "lock-step" not in text.replace("not lock-step", ""), text
    xml = {a.get("name"): a.get("description")
           for a in ET.parse(LAUNCH / "sim.launch.xml").getroot().iter("arg")}
    assert "not lock-step" in xml["use_sim_time"]


@pytest.mark.parametrize("name", ["sim_graph.yaml", "sim_graph_fast.yaml", "rig_graph.yaml"])
def test_graph_descriptions_remap_the_clock_as_the_launch_files(name):
    """``hasel_run`` starts every node of a graph YAML with the launch files' clock remap,
    inside a ``--ros-args`` section of the command line it builds."""
    from hasel_bringup.runner import GraphDescription

    g = GraphDescription.load(ROOT / "hasel_bringup" / "config" / name)
    rule = "{}:={}".format(*CLOCK_REMAP)
    for n in g.nodes:
        argv = n.argv(g.base_dir, g.use_sim_time, priorities=False)
        assert rule in argv, (n.name, argv)
        i = argv.index(rule)
        assert argv[i - 1] == "-r" and "--ros-args" in argv[:i - 1], (n.name, argv)
