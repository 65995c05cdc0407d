"""Runner: descriptions parse and validate, argv is built right, a dying child
ends the graph with its name, and stop() ends every child. Also: the nodes'
declared defaults equal their params files."""
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hasel_bringup.runner import GraphDescription, GraphError, GraphRunner, NodeSpec
from hasel_ros.names import DEFAULT_TOPICS as GRAPH_TOPICS
from hasel_ros.names import resolve_topics

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["sim_graph.yaml", "sim_graph_fast.yaml", "rig_graph.yaml"])
def test_shipped_descriptions_load(name):
    g = GraphDescription.load(REPO / "hasel_bringup" / "config" / name)
    names = [n.name for n in g.nodes]
    assert {"recorder", "estimator", "controller"} <= set(names)
    assert ("driver" in names) != ("sim" in names)
    assert [n.name for n in g.nodes if n.stop_last] == ["recorder"]


def test_overrides_and_argv():
    g = GraphDescription.from_dict(
        {"use_sim_time": True, "nodes": [{"name": "a", "exe": "python3", "clock_source": True},
                                         {"name": "b", "exe": "python3",
                                          "params": {"x": 1.0}}]},
        overrides=["b.y=[1, 2]", "b.s=abc", "a.flag=true"])
    a, b = g.nodes
    argv_b = b.argv(Path("."), g.use_sim_time)
    assert argv_b[1:] == ["--ros-args", "-p", "x:=1.0", "-p", "y:=[1, 2]", "-p", "s:=abc",
                          "-p", "use_sim_time:=true"]
    assert "use_sim_time:=true" not in a.argv(Path("."), g.use_sim_time)
    with pytest.raises(GraphError, match="node"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x"}]}, overrides=["c.p=1"])
    with pytest.raises(GraphError, match="unknown keys"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x", "paramz": {}}]})
    with pytest.raises(GraphError, match="unique"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x"}, {"name": "a", "exe": "x"}]})
    with pytest.raises(GraphError, match="not found"):
        NodeSpec(name="a", exe="no-such-exe-hasel").argv(Path("."), False)


def test_nice_prefixes_argv_and_is_validated():
    spec = NodeSpec(name="a", exe="python3", nice=-5)
    argv = spec.argv(Path("."), False)
    if shutil.which("nice"):
        assert argv[:3] == ["nice", "-n", "-5"] and argv[3].endswith("python3")
    assert spec.argv(Path("."), False, priorities=False)[0].endswith("python3")
    assert NodeSpec(name="a", exe="python3").argv(Path("."), False)[0].endswith("python3")
    for bad in (30, -21, 1.5, True):
        with pytest.raises(GraphError, match="nice"):
            NodeSpec(name="a", exe="python3", nice=bad).argv(Path("."), False)
    # CPU affinity: a valid list on this machine's CPUs goes through taskset
    cpu = min(os.sched_getaffinity(0))
    argv = NodeSpec(name="a", exe="python3", cpus=str(cpu)).argv(Path("."), False)
    if shutil.which("taskset"):
        assert argv[:3] == ["taskset", "-c", str(cpu)]
    far = NodeSpec(name="a", exe="python3", cpus="100000").argv(Path("."), False)
    assert far[0].endswith("python3")          # a CPU this machine lacks: ignored
    with pytest.raises(GraphError, match="cpus"):
        NodeSpec(name="a", exe="python3", cpus="zero").argv(Path("."), False)


def test_rt_priority_prefixes_chrt_only_where_permitted_and_is_validated(monkeypatch):
    from hasel_bringup import runner as runner_mod
    spec = NodeSpec(name="a", exe="python3", rt_priority=20)
    monkeypatch.setitem(runner_mod._RT_ALLOWED, 20, True)
    if shutil.which("chrt"):
        argv = spec.argv(Path("."), False)
        assert argv[0].endswith("chrt") and argv[1:3] == ["-f", "20"]
        assert argv[3].endswith("python3")
    monkeypatch.setitem(runner_mod._RT_ALLOWED, 20, False)   # no privilege: runs normally
    assert spec.argv(Path("."), False)[0].endswith("python3")
    assert spec.argv(Path("."), False, priorities=False)[0].endswith("python3")
    for bad in (-1, 99, 1.5, True, "10"):
        with pytest.raises(GraphError, match="rt_priority"):
            NodeSpec(name="a", exe="python3", rt_priority=bad).argv(Path("."), False)


@pytest.mark.skipif(not shutil.which("chrt"), reason="needs chrt")
def test_an_rt_node_really_runs_under_sched_fifo():
    from hasel_bringup.runner import rt_allowed
    if not rt_allowed(5):
        pytest.skip("SCHED_FIFO is not permitted on this machine")
    argv = NodeSpec(name="a", exe="python3", rt_priority=5,
                    args=["-c", "import os; print(os.sched_getscheduler(0), "
                          "os.sched_getparam(0).sched_priority)"]).argv(Path("."), False)
    argv = argv[:argv.index("--ros-args")]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=30, check=True).stdout
    assert out.split() == [str(os.SCHED_FIFO), "5"]


def _graph(tmp_path, nodes):
    for nd in nodes:
        nd.setdefault("exe", sys.executable)
    return GraphRunner(GraphDescription.from_dict({"nodes": nodes, "stop_timeout_s": 5}),
                       log_dir=tmp_path, echo=None)


def test_dead_child_ends_graph_and_stop_reaches_everyone(tmp_path):
    sleeper = ["-c", "import time, signal, sys; print('UP', flush=True); time.sleep(60)"]
    dies = ["-c", "import sys; print('bye', flush=True); sys.exit(3)"]
    r = _graph(tmp_path, [{"name": "s", "args": sleeper, "ready": "UP"},
                          {"name": "d", "args": dies}])
    r.start()
    why = r.wait(timeout_s=30)
    assert "'d' exited with code 3" in why
    codes = r.stop()
    assert codes["d"] == 3 and codes["s"] is not None and codes["s"] != 0   # SIGINT ended it
    assert (tmp_path / "d.log").read_text().strip().endswith("bye")


def test_ends_graph_node_is_a_normal_end(tmp_path):
    r = _graph(tmp_path, [{"name": "s", "args": ["-c", "import time; time.sleep(60)"]},
                          {"name": "f", "args": ["-c", "print('recorder: BAG /x/y')"],
                           "ends_graph": True}])
    r.start()
    assert r.wait(timeout_s=30) == "ok: f finished"
    r.stop()
    assert r.bag_path() == "/x/y"


def test_topics_resolve():
    assert resolve_topics(["/hasel/measurement"]) == {
        "/hasel/measurement": GRAPH_TOPICS["/hasel/measurement"]}
    assert resolve_topics(["/x=std_msgs/msg/Float64"]) == {"/x": "std_msgs/msg/Float64"}
    for bad in (["/unknown"], ["rel"], ["/x=Float64"], ["/hasel/measurement"] * 2, []):
        with pytest.raises(ValueError):
            resolve_topics(bad)


def _yaml_params(path, node):
    data = yaml.safe_load(Path(path).read_text())["/**"]["ros__parameters"]
    flat = {}
    for k, v in data.items():
        if isinstance(v, dict):
            flat.update({f"{k}.{k2}": v2 for k2, v2 in v.items()})
        else:
            flat[k] = v
    return flat


def _same(a, b):
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-12)
    return a == b


def test_sim_defaults_match_params_file():
    from hasel_sim.nodes.sim_node import PARAMETERS, sensor_parameters
    table = {**{k: v[0] for k, v in PARAMETERS.items() if v[0] is not list},
             **{k: v[0] for k, v in sensor_parameters().items()}}
    fileval = _yaml_params(REPO / "hasel_sim" / "config" / "sim.yaml", "hasel_sim")
    assert set(fileval) == set(table)
    assert all(_same(fileval[k], table[k]) for k in table), {
        k: (fileval[k], table[k]) for k in table if not _same(fileval[k], table[k])}


def test_controller_defaults_match_params_file():
    from hasel_control.nodes.controller_node import PARAMETERS
    table = {k: v[0] for k, v in PARAMETERS.items()}
    fileval = _yaml_params(REPO / "hasel_control" / "config" / "controller.yaml",
                           "hasel_controller")
    assert set(fileval) == set(table)
    for k in table:
        if isinstance(table[k], list):
            assert [float(x) for x in fileval[k]] == table[k]
        else:
            assert _same(fileval[k], table[k]), k


def test_executables_are_found_in_lib_pkg_first(tmp_path, monkeypatch):
    """As ``ros2 run`` does: <prefix>/lib/<pkg>/<exe> on AMENT_PREFIX_PATH, then PATH."""
    from hasel_bringup.runner import find_executable
    for pkg in ("pkg_a", "pkg_b"):
        exe = tmp_path / "lib" / pkg / "tool"
        exe.parent.mkdir(parents=True)
        exe.write_text("#!/bin/sh\n")
        exe.chmod(0o755)
    (tmp_path / "lib" / "pkg_c").mkdir()
    (tmp_path / "lib" / "pkg_c" / "not_exec").write_text("")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert find_executable("pkg_b/tool") == str(tmp_path / "lib" / "pkg_b" / "tool")
    assert find_executable("tool") == str(tmp_path / "lib" / "pkg_a" / "tool")
    assert find_executable("pkg_c/not_exec") is None
    assert find_executable("pkg_z/tool") is None
