"""A batch over a small archive on a LocalCluster of 2 workers: the table, the failure row,
the duplicate and the skip on re-run."""
import csv
import json

import numpy as np
import pytest

from hasel_batch.archive import ArchiveError, load_archive
from hasel_batch.batch import run_batch
from hasel_batch.cli import run as cli_run
from hasel_batch.tasks import Settings

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

FREE = ("K_b", "gamma1")
SETTINGS = Settings(mode="identify", free=FREE, max_nfev=30)


def _by_name(rows):
    return {r["record"]: r for r in rows}


def check_table(rows, truths, out):
    t = _by_name(rows)
    assert set(t) == {"A/2026-03-01_steps", "A/2026-03-08_steps", "B/2026-03-02_steps",
                      "B/2026-03-05_bad", "A/copy_of_first"}
    for name, truth in truths.items():
        r = t[name]
        assert r["status"] == "ok", r["error"]
        assert r["actuator"] == name.split("/")[0]
        assert r["date"] == name.split("/")[1][:10]
        for k in FREE:       # drawn truths, recovered from 6 s of noisy data
            assert r[f"id_{k}"] == pytest.approx(float(truth.values[k][0]), rel=0.03)
            assert 0 < r[f"id_{k}_std"] < 0.05 * r[f"id_{k}"]
        assert r["id_fit_estimation_pct"] > 90.0
        assert r["wall_s"] > 0 and r["worker"]
    bad = t["B/2026-03-05_bad"]
    assert bad["status"] == "failed" and bad["error_kind"] == "data"
    assert "2026-03-05_bad.mcap" in bad["error"]
    dup = t["A/copy_of_first"]
    assert dup["status"] == "duplicate" and dup["duplicate_of"] == "A/2026-03-01_steps"
    assert dup["id_K_b"] == t["A/2026-03-01_steps"]["id_K_b"]
    # the CSV holds the same table
    with open(out / "results.csv") as fh:
        csv_rows = _by_name(list(csv.DictReader(fh)))
    assert set(csv_rows) == set(t)
    assert float(csv_rows["B/2026-03-02_steps"]["id_K_b"]) == pytest.approx(t["B/2026-03-02_steps"]["id_K_b"])
    assert csv_rows["B/2026-03-05_bad"]["status"] == "failed"
    report = (out / "report.md").read_text()
    assert "B/2026-03-05_bad" in report and "3 ok, 1 failed, 1 duplicate" in report
    for png in ("params_by_actuator.png", "params_over_time.png"):
        assert (out / png).stat().st_size > 1000


def test_batch_on_a_local_cluster_then_skips_unchanged_records(archive, tmp_path, capsys):
    root, truths = archive
    out = tmp_path / "out"
    rows = run_batch(root, out, SETTINGS, n_workers=2, progress=False)
    check_table(rows, truths, out)
    t1 = _by_name(rows)
    assert len({t1[n]["worker"] for n in truths}) == 2          # both workers had records
    detail = json.loads((out / "records" / "A_2026-03-01_steps.json").read_text())
    assert set(detail["identification"]["parameters"]) == set(FREE)

    # unchanged inputs and settings (here through the CLI): nothing runs again, the same values
    # come back; exit code 1 because a record failed
    rc = cli_run([str(root), "--out", str(out), "--mode", "identify", "--free", ",".join(FREE),
                  "--max-nfev", "30", "--workers", "2", "--quiet"])
    assert rc == 1
    printed = capsys.readouterr()
    assert "5 records: 3 ok, 1 failed, 1 duplicate, 4 skipped as unchanged" in printed.out
    assert "failed: B/2026-03-05_bad (data)" in printed.err
    again = _by_name(json.loads((out / "results.json").read_text()))
    assert all(again[n]["reused"] for n in (*truths, "B/2026-03-05_bad"))
    assert all(again[n]["id_K_b"] == t1[n]["id_K_b"] for n in truths)

    # one record changes (new noise): only it runs
    from hasel_identification.io import load, write_csv

    p = root / "B" / "2026-03-02_steps.csv"
    ds = load(p)
    write_csv(p, ds.replace(tip_m=ds.tip_m + 5e-6 * np.random.default_rng(5).standard_normal(ds.tip_m.size)))
    third = _by_name(run_batch(root, out, SETTINGS, n_workers=2, progress=False))
    assert not third["B/2026-03-02_steps"]["reused"]
    assert third["B/2026-03-02_steps"]["input_hash"] != t1["B/2026-03-02_steps"]["input_hash"]
    assert all(third[n]["reused"] for n in ("A/2026-03-01_steps", "A/2026-03-08_steps"))

    # other settings: a different key, everything runs (here: diagnose one record, one candidate)
    s2 = Settings(mode="diagnose", candidates=("leakage",))
    one = [e for e in load_archive(root) if e.name == "A/2026-03-08_steps"]
    diag = run_batch(one, out / "diag", s2, n_workers=2, progress=False)[0]
    assert diag["status"] == "ok", diag["error"]
    assert not diag["reused"] and diag["settings_hash"] != t1["A/2026-03-08_steps"]["settings_hash"]
    assert diag["diag_cause"] in ("", "leakage") and diag["diag_fit_baseline_pct"] > 80.0
    assert (out / "diag" / "causes_by_actuator.png").is_file()


def test_manifest_gives_metadata_and_validation(archive, tmp_path):
    root, _truths = archive
    man = tmp_path / "manifest.yaml"
    man.write_text(
        "defaults:\n  family: curling\n"
        "records:\n"
        f"  - path: {root}/A/2026-03-01_steps.csv\n    actuator: unit-7\n    date: 2026-04-01\n"
        f"    name: first\n    validate: [{root}/A/2026-03-08_steps.csv]\n"
        f"  - path: {root}/B/2026-03-02_steps.csv\n    actuator: unit-9\n")
    entries = load_archive(man)
    assert [(e.name, e.actuator, e.date, e.family) for e in entries] == [
        ("first", "unit-7", "2026-04-01", "curling"), ("2026-03-02_steps", "unit-9", "", "curling")]
    assert entries[0].validate == ((root / "A" / "2026-03-08_steps.csv").resolve(),)
    bad = tmp_path / "bad.yaml"
    bad.write_text("records:\n  - path: x.csv\n    actuatr: A\n")
    with pytest.raises(ArchiveError, match="actuatr"):
        load_archive(bad)
    with pytest.raises(ArchiveError, match="neither"):
        load_archive(tmp_path / "nothing-here")


def test_cli_exit_codes(archive, tmp_path, capsys):
    root, _truths = archive
    assert cli_run([str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "neither a folder nor a manifest" in capsys.readouterr().err
    assert cli_run([str(root), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:1",
                    "--workers", "2"]) == 2
    assert "--workers sizes the LocalCluster" in capsys.readouterr().err
    # names are checked before any task runs (not one failure per record)
    assert cli_run([str(root), "--out", str(tmp_path / "o"), "--mode", "diagnose",
                    "--candidates", "leakage", "gremlins"]) == 2
    assert "unknown diagnosis candidate(s) ['gremlins']" in capsys.readouterr().err
    assert cli_run([str(root), "--out", str(tmp_path / "o"), "--free", "K_b,flux"]) == 2
    assert "flux" in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.csv").exists()
