"""Test tiers for every test folder (pytest's rootdir is the repository root).

Two markers sort the suite (pytest.ini declares them). The rule, for anyone adding a
test file:

- ``graph``: the test starts ROS 2 processes or an rclpy context; such tests run
  serially (they are timing-sensitive on 2 cores). It is given in two ways:

  * by usage, here: every test that uses the ``ros_domain``/``ros_env``/``launch``
    fixtures of tests/conftest.py is marked ``graph`` (nothing to write);
  * explicitly, in the test file: a module that imports rclpy (``import rclpy``,
    ``from rclpy...``, at module level or inside a test) sets
    ``pytestmark = pytest.mark.graph``. A guard test
    (tests/test_architecture_rules.py) parses every test module (AST, so a
    docstring or string that names rclpy does not count) and fails when one
    imports rclpy without that mark.

  Tiers are never set by reading a module's text.
- ``slow``: a core test that takes more than about 10 s on the 2-core CI machine.
  Marked in the test file itself with ``@pytest.mark.slow`` (or ``pytestmark``).

``bash scripts/test.sh --fast`` runs ``-m "not graph and not slow"``; the full
suite (CI) runs everything: the non-graph tests on two xdist workers, then the
graph tests serially (scripts/test.sh).
"""
from __future__ import annotations

import pytest

GRAPH_FIXTURES = frozenset({"ros_domain", "ros_env", "launch"})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)


@pytest.fixture(autouse=True)
def _fastdds_stale_shm_removed(request):
    """Before each graph test: remove the Fast DDS shared-memory files that killed
    processes left (hasel_ros.shm_clean: a new participant can hang on one)."""
    if request.node.get_closest_marker("graph") is not None:
        from hasel_ros.shm_clean import clean
        clean()
    yield
