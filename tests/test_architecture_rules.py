"""Issue 18's rules that can regress silently: node files stay small, and topic names
live in hasel_ros only (the graph contract's one home)."""
from __future__ import annotations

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
