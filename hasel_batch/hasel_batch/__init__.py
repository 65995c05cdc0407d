"""Batch identification and diagnosis of an archive of HASEL records on Dask; pure Python, no rclpy.

>>> from hasel_batch import map_tasks, run_batch, Settings
>>> run_batch("archive/", "out/", Settings(mode="diagnose"))          # LocalCluster
>>> map_tasks(fn, items, scheduler="tcp://10.0.0.5:8786")            # an existing cluster

See docs/batch.md.
"""
from .archive import ArchiveError, RecordEntry, content_hash, load_archive
from .batch import run_batch
from .executor import ExecutorError, TaskOutcome, inner_workers_for, iter_tasks, map_tasks, open_client
from .tasks import Settings, run_record

__all__ = ["ArchiveError", "ExecutorError", "RecordEntry", "Settings", "TaskOutcome", "content_hash",
           "inner_workers_for", "iter_tasks", "load_archive", "map_tasks", "open_client", "run_batch",
           "run_record"]
