"""Test tiers for every test folder (pytest's rootdir is the repository root).

Two markers sort the suite (pytest.ini declares them):

- ``graph``: the test starts ROS 2 processes or an rclpy context. It is given
  to every test that uses the ``ros_domain``/``ros_env``/``launch`` fixtures of
  tests/conftest.py and to every test in a module that imports rclpy (the
  module's source names it), so a new graph test is sorted without anyone
  remembering a decorator.
- ``slow``: a core test that takes more than about 10 s on the 2-core CI machine.
  Marked in the test file itself with ``@pytest.mark.slow`` (or ``pytestmark``).

``bash scripts/test.sh --fast`` runs ``-m "not graph and not slow"``; the full
suite (CI) runs everything.
"""
from __future__ import annotations

import functools
from pathlib import Path

import pytest

GRAPH_FIXTURES = frozenset({"ros_domain", "ros_env", "launch"})


@functools.cache
def _module_uses_rclpy(path: str) -> bool:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return False
    return "import rclpy" in text or "from rclpy" in text


def pytest_collection_modifyitems(config, items):
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())) or _module_uses_rclpy(str(item.path)):
            item.add_marker(pytest.mark.graph)
