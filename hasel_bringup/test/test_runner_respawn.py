"""Runner: a node with ``respawn: true`` is started again after ``respawn_delay_s`` and
the graph goes on; without it, a dying node still ends the graph."""
import sys

import pytest

from hasel_bringup.runner import GraphDescription, GraphError, GraphRunner


def _graph(tmp_path, nodes):
    g = GraphDescription.from_dict({"nodes": [dict(exe=sys.executable, **n) for n in nodes]})
    return GraphRunner(g, log_dir=tmp_path, echo=None, priorities=False)


def test_respawned_node_comes_back_and_the_graph_goes_on(tmp_path):
    sleeper = ["-c", "import time; print('UP', flush=True); time.sleep(60)"]
    # dies twice, then stays up: a marker file counts its starts
    marker = tmp_path / "starts"
    flaky = ["-c", f"import pathlib, sys, time; p = pathlib.Path({str(marker)!r}); "
                   "n = len(p.read_text()) if p.exists() else 0; p.write_text('x' * (n + 1)); "
                   "print('start', n + 1, flush=True); time.sleep(60 if n >= 2 else 0); "
                   "sys.exit(0 if n >= 2 else 9)"]
    r = _graph(tmp_path, [{"name": "s", "args": sleeper, "ready": "UP"},
                          {"name": "f", "args": flaky, "respawn": True, "respawn_delay_s": 0.2}])
    try:
        r.start()
        assert r.wait(timeout_s=8.0) == "ok: time limit reached"   # never ended by f's deaths
        assert r.respawns == {"f": 2}
        assert marker.read_text() == "xxx"
        log = (tmp_path / "f.log").read_text()                     # one log, every start
        assert "start 1" in log and "start 3" in log
    finally:
        codes = r.stop()
    assert set(codes) == {"s", "f"}


def test_respawn_is_validated():
    with pytest.raises(GraphError, match="respawn must be"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x", "respawn": "yes"}]})
    with pytest.raises(GraphError, match="respawn_delay_s"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x", "respawn": True,
                                               "respawn_delay_s": -1}]})
    with pytest.raises(GraphError, match="exclude"):
        GraphDescription.from_dict({"nodes": [{"name": "a", "exe": "x", "respawn": True,
                                               "ends_graph": True}]})
