"""Fixtures shared by the system tests in tests/ (helpers live in ros_helpers.py).

- ``ros_domain``: a ROS_DOMAIN_ID (1..101) exclusive to this test, exported to
  ``os.environ`` together with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
- ``ros_env``: the environment dict to give child processes.
- ``launch``: starts Python snippets/modules/executables as separate processes
  with that environment; every process is stopped at teardown, and its
  output is printed if the test failed.

Generated records are cached on disk by tests/record_cache.py (``pytest_configure`` below
names the folder); graph tiers are the root conftest.py's.
"""
from __future__ import annotations

import os

import pytest
from record_cache import ENV as RECORD_CACHE_ENV
from ros_helpers import DomainLease, launch_executable, launch_python
from ros_helpers import ros_env as _ros_env


def pytest_configure(config):
    """Generated records (tests/record_cache.py) are kept in pytest's cache folder, shared by
    the xdist workers and reused by later runs (keyed by arguments and generator source)."""
    cache = getattr(config, "cache", None)          # None with -p no:cacheprovider
    if cache is not None and RECORD_CACHE_ENV not in os.environ:
        os.environ[RECORD_CACHE_ENV] = str(cache.mkdir("hasel_records"))


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    with DomainLease() as lease:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
        yield lease.domain_id


@pytest.fixture
def ros_env(ros_domain) -> dict:
    return _ros_env(ros_domain)


@pytest.fixture
def launch(ros_env, request):
    """``launch(code=... | module=... | exe=..., args=[...], env_extra={...}, name=...)``."""
    procs = []

    def _launch(code=None, module=None, exe=None, args=(), env_extra=None, name=None, cwd=None):
        env = dict(ros_env)
        if env_extra:
            env.update({k: str(v) for k, v in env_extra.items()})
        if exe is not None:
            proc = launch_executable(env, exe, args=args, name=name, cwd=cwd)
        else:
            proc = launch_python(env, code=code, module=module, args=args, name=name, cwd=cwd)
        procs.append(proc)
        return proc

    yield _launch

    failed = getattr(request.node, "rep_call", None) is not None and request.node.rep_call.failed
    for proc in procs:
        rc = proc.stop()
        if failed:
            print(f"----- output of {proc.name} (pid {proc.pid}, exit {rc}) -----\n{proc.output()}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Store each phase's report on the item (used by ``launch`` to dump output on failure)."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
