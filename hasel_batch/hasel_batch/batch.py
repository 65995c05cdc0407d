"""The batch: an archive's records as tasks on the executor, one table of results, skips on re-run.

>>> from hasel_batch.batch import run_batch
>>> from hasel_batch.tasks import Settings
>>> table = run_batch("archive/", "out/", Settings(mode="diagnose"), n_workers=2)

Output folder::

    out/results.csv      one row per record (docs/batch.md lists the columns)
    out/results.json     the same rows, typed (read back by the next run to skip)
    out/records/*.json   the identification and diagnosis summaries of each record

Skipping: a record's key is sha256 of its files' bytes (and its validation
records') plus the settings' digest. A re-run reuses the row of a record whose
key is unchanged and whose earlier run succeeded or failed on its data or fit
(it would fail the same way); rows of crashed tasks are run again.
Duplicates: a record whose files have the same bytes as an earlier record of
the archive is not run again; its row says ``status=duplicate`` and
``duplicate_of``, and the report leaves it out.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

from .archive import RecordEntry, content_hash, load_archive
from .executor import iter_tasks
from .tasks import Settings, run_record

META_COLUMNS = ["record", "path", "actuator", "date", "family", "status", "error_kind", "error", "cut",
                "duplicate_of", "reused", "wall_s", "worker", "inner_workers", "input_hash", "settings_hash"]
KEEP_STATUS = ("ok", "failed")      # failed: only with error_kind data or fit (see module docstring)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _previous_rows(out_dir: Path) -> dict:
    f = out_dir / "results.json"
    if not f.is_file():
        return {}
    try:
        rows = json.loads(f.read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return {r.get("record"): r for r in rows if isinstance(r, dict)}


def _reusable(prev: dict | None, input_hash: str, settings_hash: str) -> bool:
    if not prev or prev.get("input_hash") != input_hash or prev.get("settings_hash") != settings_hash:
        return False
    if prev.get("status") == "ok":
        return True
    return prev.get("status") == "failed" and prev.get("error_kind") in ("data", "fit")


def _task(path, validate, settings, inner_workers=1):
    return run_record(path, validate, settings, inner_workers=inner_workers)


def run_batch(archive, out_dir, settings: Settings | None = None, scheduler: str | None = None,
              n_workers: int | None = None, progress=True, force: bool = False, client=None,
              report: bool = True, inner_workers: int | None = None) -> list[dict]:
    """Run every record of ``archive`` (folder or manifest); returns the table's rows.

    Parameters
    ----------
    archive : path or list of RecordEntry
    out_dir : path
        Results folder (created); its results.json from an earlier run is the skip cache.
    settings : Settings
    scheduler, n_workers, client, progress
        As :func:`hasel_batch.executor.iter_tasks`.
    force : bool
        Run every record again (no skips).
    report : bool
        Also write report.md and its plots (:mod:`hasel_batch.report`).
    inner_workers : int, optional
        Worker processes of each record's fits (default: the executor's rule, docs/batch.md).
    """
    settings = (Settings() if settings is None else settings).check()
    entries = archive if isinstance(archive, list) else load_archive(archive)
    out_dir = Path(out_dir)
    (out_dir / "records").mkdir(parents=True, exist_ok=True)
    s_hash = settings.digest()
    prev = {} if force else _previous_rows(out_dir)
    rows: dict[str, dict] = {}
    first_by_hash: dict[str, str] = {}
    todo: list[RecordEntry] = []
    for e in entries:
        i_hash = content_hash(e.files)
        base = {"record": e.name, "path": str(e.path), "actuator": e.actuator, "date": e.date,
                "family": e.family, "input_hash": i_hash, "settings_hash": s_hash, "duplicate_of": "",
                "reused": False}
        if i_hash in first_by_hash:
            rows[e.name] = {**base, "status": "duplicate", "duplicate_of": first_by_hash[i_hash],
                            "error_kind": "", "error": ""}
            continue
        first_by_hash[i_hash] = e.name
        old = prev.get(e.name)
        if old is not None and _reusable(old, i_hash, s_hash):
            rows[e.name] = {**old, **base, "reused": True}
        else:
            rows[e.name] = base
            todo.append(e)
    if progress is True:
        import sys

        n_skip = sum(1 for r in rows.values() if r.get("reused"))
        n_dup = sum(1 for r in rows.values() if r["status"] == "duplicate")
        print(f"[hasel-batch] {len(entries)} records: {len(todo)} to run, {n_skip} unchanged "
              f"(skipped), {n_dup} duplicate(s)", file=sys.stderr, flush=True)
    items = [(str(e.path), tuple(str(v) for v in e.validate), settings) for e in todo]
    for o in iter_tasks(_task, items, scheduler=scheduler, n_workers=n_workers, progress=progress,
                        star=True, pass_inner_workers=True, client=client,
                        labels=[_safe(e.name) for e in todo], inner_workers=inner_workers):
        e = todo[o.index]
        r = rows[e.name]
        r.update(wall_s=o.wall_s if math.isfinite(o.wall_s) else None, worker=o.worker,
                 inner_workers=o.inner_workers)
        if o.ok:
            r.update(o.value["row"])
            detail = {"record": e.name, "path": str(e.path), **o.value["detail"]}
            (out_dir / "records" / f"{_safe(e.name)}.json").write_text(
                json.dumps(detail, indent=1, default=_json_default))
        else:
            r.update(status="failed", error_kind="crash", error=o.error)
        _write(out_dir, entries, rows)      # after every task: nothing is lost if the batch stops
    for r in rows.values():   # duplicates carry the results of the record they duplicate
        if r["status"] == "duplicate":
            src = rows[r["duplicate_of"]]
            r.update({k: v for k, v in src.items() if k not in META_COLUMNS})
    table = _write(out_dir, entries, rows)
    if report:
        from .report import write_report

        write_report(table, out_dir)
    return table


def _json_default(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def columns_of(rows) -> list[str]:
    extra = []
    for r in rows:
        for k in r:
            if k not in META_COLUMNS and k not in extra:
                extra.append(k)
    return META_COLUMNS + sorted(extra, key=lambda k: (not k.startswith("id_"), k))


def _write(out_dir: Path, entries, rows) -> list[dict]:
    import csv

    table = [rows[e.name] for e in entries]
    (out_dir / "results.json").write_text(json.dumps(table, indent=1, default=_json_default))
    cols = columns_of(table)
    tmp = out_dir / "results.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in table:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    tmp.replace(out_dir / "results.csv")
    return table
