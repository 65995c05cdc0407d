"""The ``hasel-diagnose`` arguments a test adds for the machine it runs on (issue 28).

Under pytest-xdist (scripts/test.sh runs the non-graph tests on 2 workers) two diagnoses
can run at once; each would start its own pool of two candidate-fit processes, four
CPU-bound processes on the 2 cores. Measured on the shared machine, two 40-45 s
diagnoses of the slow tier: at once with ``--workers 2`` each 97 and 153 s of wall time
against 62 and 91 s in a row (load 5-12; 54-71 s of CPU either way); at once with
``--workers 1`` each 47.1 s against 75.1 s in a row with ``--workers 2`` (load 2.5-5;
68.6 and 66.5 s of CPU). So under xdist each diagnosis runs its candidate fits on one
worker: the two xdist workers already keep both cores busy. The results do not depend on the number of workers
(the same fits, in the same order, only in other processes).
"""
from __future__ import annotations

import os


def worker_args() -> list[str]:
    """``["--workers", "1"]`` inside an xdist worker, else nothing (the CLI's default, 2)."""
    return ["--workers", "1"] if os.environ.get("PYTEST_XDIST_WORKER") else []
