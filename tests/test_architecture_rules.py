"""Issue 18's rules that can regress silently: node files stay small, and topic names
live in hasel_ros only (the graph contract's one home); and issue 28's: a test module that
imports rclpy carries the `graph` mark in its own file (conftest.py, tiers)."""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_NODE_LINES = 200


def _sources():
    for path in sorted(ROOT.glob("hasel_*/**/*.py")):
        if ".venv" not in path.parts and "build" not in path.parts:
            yield path


def test_no_node_file_exceeds_200_lines():
    nodes = [p for p in _sources() if "nodes" in p.parts and p.name != "__init__.py"]
    assert len(nodes) >= 8, nodes          # the graph's node modules are where we look
    long = {str(p.relative_to(ROOT)): n for p in nodes
            if (n := len(p.read_text().splitlines())) > MAX_NODE_LINES}
    assert not long, f"node files over {MAX_NODE_LINES} lines: {long}"


def test_topic_names_only_in_hasel_ros():
    pattern = re.compile(r'"/hasel/')
    hits = [f"{p.relative_to(ROOT)}:{k + 1}" for p in _sources()
            if "hasel_ros" not in p.parts[:1] and "test" not in p.parts
            for k, line in enumerate(p.read_text().splitlines()) if pattern.search(line)]
    assert not hits, f'"/hasel/... literals outside hasel_ros: {hits}'


def _test_modules():
    for folder in [ROOT / "tests", *sorted(ROOT.glob("hasel_*/test"))]:
        yield from sorted(folder.glob("test_*.py"))


def imports_rclpy(source: str) -> bool:
    """The module imports rclpy at runtime: an ``import rclpy[.x]`` or ``from rclpy[.x] import``
    statement anywhere in it (module level or inside a function). Strings and docstrings that
    name the words do not count (the AST has no import there)."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "rclpy" for a in node.names):
            return True
        if (isinstance(node, ast.ImportFrom) and node.level == 0
                and (node.module or "").split(".")[0] == "rclpy"):
            return True
    return False


def marks_graph(source: str) -> bool:
    """A module-level ``pytestmark`` that is, or lists, ``pytest.mark.graph``."""
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "pytestmark"
                                                for t in node.targets):
            values = node.value.elts if isinstance(node.value, ast.List | ast.Tuple) else [node.value]
            if any(ast.unparse(v) == "pytest.mark.graph" for v in values):
                return True
    return False


def test_tier_detector_reads_imports_not_words():
    doc = '"""This core never does import rclpy, nor from rclpy import x."""\nX = "import rclpy"\n'
    assert not imports_rclpy(doc)
    assert imports_rclpy("def f():\n    import rclpy.node\n")
    assert imports_rclpy("from rclpy.executors import SingleThreadedExecutor\n")
    assert marks_graph("import pytest\npytestmark = [pytest.mark.slow, pytest.mark.graph]\n")
    assert not marks_graph("import pytest\npytestmark = pytest.mark.slow\n")


def test_every_module_importing_rclpy_is_marked_graph():
    modules = list(_test_modules())
    assert len(modules) >= 40, modules          # both kinds of test folder were searched
    rclpy_users = [p for p in modules if imports_rclpy(p.read_text())]
    assert len(rclpy_users) >= 8, rclpy_users   # the graph tests are where we look
    unmarked = [str(p.relative_to(ROOT)) for p in rclpy_users if not marks_graph(p.read_text())]
    assert not unmarked, ("these test modules import rclpy but lack "
                          f"`pytestmark = pytest.mark.graph` (conftest.py, tiers): {unmarked}")
