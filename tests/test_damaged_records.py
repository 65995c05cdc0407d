"""Cut and damaged records through the command lines: a note or a clear error, never a traceback.

Each case runs ``hasel-identify`` and ``hasel-diagnose`` (in-process, their ``run``/``main``) on
a short synthetic record (3 s at 5 ms, the paper's unit, K_b free) and asserts the exit code
and the message (docs/identification.md, "Cut and damaged records"):

========================================== ====== ==========================================
record                                     exit   message
========================================== ====== ==========================================
CSV whose last line was cut mid-number     0      "cut: its last line ... not read"
bag cut mid-chunk (no footer, no metadata) 0      "bag cut: ... read up to its last complete chunk"
bag with bytes flipped inside a chunk      2      file, "chunk 3", "damaged", "Allowed"
measurement topic with a wrong type hash   2      file, topic, "recorded with type hash", "Allowed"
wrong type hash on controller status only  0      (a topic the tools do not read)
definition without tip_m                   2      "no field(s) ['tip_m']"
definition with an extra field             0      "recorded with another definition"
CSV with NaN rows                          2      file, "voltage_v has 2 NaN", "--mask-nan"
  ... with --mask-nan                      0      "row(s) without a time or a voltage (NaN) dropped"
bag with NaN samples                       0      masked tip / dropped voltage, noted
========================================== ====== ==========================================

``hasel-batch`` on an archive of a good CSV, the cut bag and the damaged bag: the two are
done (the cut one with its ``cut`` column), the damaged one is failed with the reason, rc 1.
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml
from bag_cut_helpers import MEAS, MEAS_TYPE, STATUS, chunk_ends, measurement_cdr, write_recorder_bag

from hasel_diagnosis import cli as diagnose_cli
from hasel_identification import cli as identify_cli
from hasel_identification import io
from hasel_identification.errors import TypeMismatchError
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

DT = 0.01


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("damaged")
    P = HaselParameters.default(1)
    init = d / "init.yaml"
    P.save_yaml(init)
    t, v = excitation(3.0, 5e-3, seed=3, chirp_share=0.2, f1_hz=1.0)
    ds = synthetic_dataset(P, t, v, noise_m=10e-6, seed=3, dt_sim_s=DT, name="r")
    out = {"init": init, "ds": ds, "dir": d}
    good = io.write_csv(d / "good.csv", ds)
    out["good_csv"] = good
    text = good.read_text()
    out["cut_csv"] = d / "cut.csv"
    out["cut_csv"].write_text(text.rstrip("\n")[:-4])              # the last line cut mid-number
    lines = text.splitlines()
    for k in (200, 201):
        lines[k] = f"{lines[k].split(',')[0]},nan,nan"
    out["nan_csv"] = d / "nan.csv"
    out["nan_csv"].write_text("\n".join(lines) + "\n")
    full = write_recorder_bag(d / "full", ds, chunk_samples=100)
    mcap = next(full.glob("*.mcap"))
    ends = chunk_ends(mcap)
    data = mcap.read_bytes()
    cut = d / "cutbag"
    cut.mkdir()
    (cut / "cutbag.mcap").write_bytes(data[:(ends[3][0] + ends[4][0]) // 2])   # inside chunk 5
    out["cut_bag"], out["cut_bag_samples"] = cut, ends[3][1]
    bad = d / "flipped"
    shutil.copytree(full, bad)
    (bad / "full.mcap").rename(bad / "flipped.mcap")
    meta = (bad / "metadata.yaml").read_text().replace("full.mcap", "flipped.mcap")
    (bad / "metadata.yaml").write_text(meta)
    raw = bytearray(data)
    mid = (ends[1][0] + ends[2][0]) // 2                            # inside chunk 3
    raw[mid:mid + 4] = bytes(b ^ 0xFF for b in raw[mid:mid + 4])
    (bad / "flipped.mcap").write_bytes(bytes(raw))
    out["flipped_bag"] = bad
    out["wrong_hash_bag"] = _rehash(full, d / "wrong_hash", MEAS)
    out["status_hash_bag"] = _rehash(full, d / "status_hash", STATUS)
    return out


def _rehash(src, dst, topic):
    """A copy of the bag whose metadata.yaml records another type hash for ``topic``."""
    shutil.copytree(src, dst)
    (dst / f"{src.name}.mcap").rename(dst / f"{dst.name}.mcap")
    meta = yaml.safe_load((dst / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [f"{dst.name}.mcap"]
    info["files"][0]["path"] = f"{dst.name}.mcap"
    for t in info["topics_with_message_count"]:
        if t["topic_metadata"]["name"] == topic:
            t["topic_metadata"]["type_description_hash"] = "RIHS01_" + "ab" * 32
    (dst / "metadata.yaml").write_text(yaml.safe_dump(meta))
    return dst


def _identify(rec, records, tmp_path, *extra):
    return identify_cli.run([str(rec), "--init", str(records["init"]), "--free", "K_b", "--dt", str(DT),
                             "--out", str(tmp_path / "p.yaml"), *extra])


def _diagnose(rec, records):
    return diagnose_cli.main([str(rec), "--baseline", str(records["init"]), "--candidates", "creep",
                              "--workers", "1", "--free", "K_b"])


def _both(rec, records, tmp_path, capsys):
    rc_i = _identify(rec, records, tmp_path)
    err_i = capsys.readouterr().err
    rc_d = _diagnose(rec, records)
    err_d = capsys.readouterr().err
    for err in (err_i, err_d):
        assert "Traceback" not in err
    return (rc_i, err_i), (rc_d, err_d)


def test_cut_csv_is_read_without_its_cut_line(records, tmp_path, capsys):
    ds = io.load(records["cut_csv"])
    assert ds.n_samples == records["ds"].n_samples - 1
    np.testing.assert_allclose(ds.tip_m, records["ds"].tip_m[:-1], rtol=1e-8, atol=1e-14)
    (rc_i, err_i), (rc_d, err_d) = _both(records["cut_csv"], records, tmp_path, capsys)
    assert rc_i == 0 and rc_d == 0, (err_i, err_d)
    for err in (err_i, err_d):
        assert "cut.csv: cut: its last line" in err and "it was not read" in err


def test_cut_bag_is_read_up_to_its_last_complete_chunk(records, tmp_path, capsys):
    ds = io.load(records["cut_bag"])
    n = records["cut_bag_samples"]
    assert ds.n_samples == n
    np.testing.assert_allclose(ds.tip_m, records["ds"].tip_m[:n], rtol=1e-12, atol=1e-15)
    (rc_i, err_i), (rc_d, err_d) = _both(records["cut_bag"], records, tmp_path, capsys)
    assert rc_i == 0 and rc_d == 0, (err_i, err_d)
    for err in (err_i, err_d):
        assert "bag cut: cutbag.mcap: cut off (no MCAP footer" in err
        assert "read up to its last complete chunk (4 chunks" in err and "no metadata.yaml" in err


def test_flipped_bytes_in_a_chunk_exit_2_naming_the_chunk(records, tmp_path, capsys):
    (rc_i, err_i), (rc_d, err_d) = _both(records["flipped_bag"], records, tmp_path, capsys)
    assert rc_i == 2 and rc_d == 2
    for err in (err_i, err_d):
        assert "flipped.mcap" in err and "chunk 3" in err and "is damaged" in err
        assert "checksum" in err.lower() and "Allowed" in err


def test_wrong_type_hash_on_the_measurement_exit_2(records, tmp_path, capsys):
    with pytest.raises(TypeMismatchError) as info:
        io.load(records["wrong_hash_bag"])
    assert info.value.topic == MEAS and info.value.recorded_hash == "RIHS01_" + "ab" * 32
    (rc_i, err_i), (rc_d, err_d) = _both(records["wrong_hash_bag"], records, tmp_path, capsys)
    assert rc_i == 2 and rc_d == 2
    for err in (err_i, err_d):
        assert "wrong_hash" in err and "'/hasel/measurement'" in err
        assert "recorded with type hash RIHS01_abab" in err and "Allowed" in err


def test_wrong_type_hash_on_a_topic_not_read_does_not_stop_identification(records, tmp_path, capsys):
    ds = io.load(records["status_hash_bag"])
    assert ds.n_samples == records["ds"].n_samples and ds.meta["assumed"] == []
    assert _identify(records["status_hash_bag"], records, tmp_path, "--quiet") == 0
    assert "Traceback" not in capsys.readouterr().err


def _bag_with_definition(path, definition, fields):
    """A bag whose RigMeasurement was recorded with ``definition`` (stored, hash consistent)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(definition, MEAS_TYPE))
    T = store.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection(MEAS, MEAS_TYPE, typestore=store)
        for k in range(50):
            st = T["builtin_interfaces/msg/Time"](sec=0, nanosec=k * 5_000_000)
            msg = T[MEAS_TYPE](header=T["std_msgs/msg/Header"](stamp=st, frame_id=""),
                               **fields(k))
            w.write(c, k * 5_000_000 + 1, store.serialize_cdr(msg, MEAS_TYPE))
    return path


def test_another_definition_of_the_type_decodes_or_says_what_is_missing(tmp_path, capsys, records):
    extended = ("std_msgs/Header header\nfloat64 tip_m\nbool tip_valid\nfloat64 voltage_v\n"
                "float64 current_a\nbool current_valid\nfloat64 temperature_c\n")
    bag = _bag_with_definition(tmp_path / "extended", extended, lambda k: dict(
        tip_m=1e-5 * k, tip_valid=True, voltage_v=100.0 * k, current_a=0.0, current_valid=False,
        temperature_c=25.0))
    ds = io.load(bag)
    np.testing.assert_allclose(ds.voltage_v, 100.0 * np.arange(50))
    assert any("recorded with another definition of RigMeasurement" in a for a in ds.meta["assumed"])
    renamed = ("std_msgs/Header header\nfloat64 tip_mm\nbool tip_valid\nfloat64 voltage_v\n"
               "float64 current_a\nbool current_valid\n")
    bag = _bag_with_definition(tmp_path / "renamed", renamed, lambda k: dict(
        tip_mm=1e-2 * k, tip_valid=True, voltage_v=100.0 * k, current_a=0.0, current_valid=False))
    assert _identify(bag, records, tmp_path) == 2
    err = capsys.readouterr().err
    assert "renamed" in err and "no field(s) ['tip_m']" in err and "Traceback" not in err


def test_nan_rows_exit_2_naming_mask_nan_or_are_dropped_with_it(records, tmp_path, capsys):
    (rc_i, err_i), (rc_d, err_d) = _both(records["nan_csv"], records, tmp_path, capsys)
    assert rc_i == 2 and rc_d == 2
    for err in (err_i, err_d):
        assert "nan.csv" in err and "voltage_v has 2 NaN/empty sample(s) at #199" in err
        assert "--mask-nan" in err
    assert _identify(records["nan_csv"], records, tmp_path, "--mask-nan") == 0
    err = capsys.readouterr().err
    assert "2 row(s) without a time or a voltage (NaN) dropped" in err
    ds = io.load(records["nan_csv"], nan_tip="mask")
    assert ds.n_samples == records["ds"].n_samples - 2


def test_nan_samples_in_a_bag_are_masked_or_dropped_and_said(tmp_path):
    from hasel_bringup.bag_writer import BagWriter

    w = BagWriter(tmp_path / "nanbag", {MEAS: MEAS_TYPE}, chunk_period_s=0.0, fsync=False)
    for k in range(100):
        tip = float("nan") if k in (10, 11) else 1e-5 * k
        u = float("nan") if k == 50 else 100.0
        w.put(MEAS, k + 1, measurement_cdr(w.typestore, k * 5_000_000, tip, u))
    w.close()
    ds = io.load(tmp_path / "nanbag")
    assert ds.n_samples == 99 and int(np.sum(~ds.valid)) == 2
    notes = " ".join(ds.meta["assumed"])
    assert "1 measurement(s) with a non-finite voltage dropped" in notes
    assert "2 measurement(s) flagged tip_valid with a non-finite tip masked as invalid" in notes


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_batch_does_the_others_and_reports_the_damaged_one(records, tmp_path, capsys):
    from hasel_batch import cli as batch_cli

    arch = tmp_path / "archive"
    arch.mkdir()
    shutil.copy(records["good_csv"], arch / "good.csv")
    shutil.copytree(records["cut_bag"], arch / "cutbag")
    shutil.copytree(records["flipped_bag"], arch / "flipped")
    out = tmp_path / "out"
    rc = batch_cli.run([str(arch), "--out", str(out), "--mode", "identify", "--free", "K_b",
                        "--init", str(records["init"]), "--dt", str(DT), "--workers", "1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    rows = {r["record"]: r for r in json.loads((out / "results.json").read_text())}
    assert set(rows) == {"good", "cutbag", "flipped"}
    assert rows["good"]["status"] == "ok" and rows["good"]["cut"] == ""
    assert rows["cutbag"]["status"] == "ok" and rows["cutbag"]["id_K_b"] is not None
    assert "read up to its last complete chunk" in rows["cutbag"]["cut"]
    assert rows["flipped"]["status"] == "failed" and rows["flipped"]["error_kind"] == "data"
    assert "chunk 3" in rows["flipped"]["error"] and "is damaged" in rows["flipped"]["error"]
    assert "failed: flipped (data)" in err and "cut: cutbag: done on what was complete" in err
    report = (out / "report.md").read_text()
    assert "## Cut records" in report and "| cutbag | ok |" in report
    assert "## Failed records" in report and "| flipped | data |" in report
