"""Loaders: rosbag2 MCAP bags in the graph's format, CSV and .mat, and their errors."""
import numpy as np
import pytest

from hasel_identification import (
    CorruptDataError,
    Dataset,
    EmptyDataError,
    MissingChannelError,
    NonMonotonicTimeError,
    io,
)


def _data(n=300, dt=1e-3, current=True):
    t = np.arange(n) * dt
    v = 9000.0 * (t > 0.05) - 4000.0 * (t > 0.2)
    tip = 0.015 * (1 - np.exp(-np.maximum(t - 0.05, 0) / 0.03))
    return Dataset(t_s=t, voltage_v=v, tip_m=tip, current_a=1e-3 * np.sin(t) if current else None, name="x")


def test_bag_round_trip_graph_format(tmp_path):
    d = _data()
    cmds = [(0.0, 0.0), (0.05, 9000.0), (0.2, 5000.0)]
    bag = io.write_bag(tmp_path / "run", d, t0_stamp_s=1700000000.25, commands=cmds)
    # the graph's layout: a folder with metadata.yaml and an .mcap file
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    meta = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and "hasel_interfaces/msg/RigMeasurement" in meta
    r = io.load(bag)
    assert r.n_samples == d.n_samples
    np.testing.assert_allclose(r.t_s, d.t_s, atol=2e-9)  # stamps rebased to 0, ns resolution
    np.testing.assert_array_equal(r.tip_m, d.tip_m)
    np.testing.assert_array_equal(r.voltage_v, d.voltage_v)
    np.testing.assert_array_equal(r.current_a, d.current_a)
    assert r.meta["t0_stamp_s"] == pytest.approx(1700000000.25)
    # the commanded voltage, held between commands
    rc = io.read_bag(bag, voltage_source="command")
    assert rc.voltage_v[0] == 0.0 and rc.voltage_v[100] == 9000.0 and rc.voltage_v[-1] == 5000.0
    # a single .mcap file reads too
    r2 = io.load(next(bag.glob("*.mcap")))
    np.testing.assert_array_equal(r2.tip_m, d.tip_m)


def test_bag_missing_topic_lists_topics(tmp_path):
    bag = io.write_bag(tmp_path / "b", _data(), measurement_topic="/other/measurement")
    with pytest.raises(MissingChannelError,
                       match=r"no topic '/hasel/measurement'.*'/other/measurement'") as ei:
        io.load(bag)
    assert ei.value.available == ["/other/measurement"]
    bag2 = io.write_bag(tmp_path / "c", _data())
    with pytest.raises(MissingChannelError, match="voltage_command"):
        io.read_bag(bag2, voltage_source="command")


def test_bag_empty_and_corrupt(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    from hasel_identification.io.bag import MEASUREMENT_TYPE, typestore

    empty = tmp_path / "empty"
    with Writer(empty, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/hasel/measurement", MEASUREMENT_TYPE, typestore=typestore())
    with pytest.raises(EmptyDataError, match="no messages"):
        io.load(empty)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("this: [is not a bag")
    with pytest.raises(CorruptDataError, match="cannot be opened"):
        io.load(bad)
    good = io.write_bag(tmp_path / "trunc", _data())
    mcap = next(good.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: len(mcap.read_bytes()) // 2])
    with pytest.raises(CorruptDataError):
        io.load(mcap)


def test_bag_non_monotonic_header_stamps(tmp_path):
    """Messages logged in order whose header stamps go back in time (a DAQ clock jump)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from hasel_identification.io.bag import MEASUREMENT_TYPE, typestore

    store = typestore()
    Meas, Header, Time = (store.types[k] for k in (MEASUREMENT_TYPE, "std_msgs/msg/Header",
                                                    "builtin_interfaces/msg/Time"))
    stamps_ms = [0, 1, 2, 3, 2, 5, 6]
    path = tmp_path / "nm"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/hasel/measurement", MEASUREMENT_TYPE, typestore=store)
        for k, ms in enumerate(stamps_ms):
            msg = Meas(header=Header(stamp=Time(sec=0, nanosec=ms * 1_000_000), frame_id=""),
                       tip_m=0.001 * k, tip_valid=True, voltage_v=5000.0, current_a=0.0,
                       current_valid=False)
            w.write(c, (k + 1) * 1_000_000, store.serialize_cdr(msg, MEASUREMENT_TYPE))
    with pytest.raises(NonMonotonicTimeError, match=r"sample #4 \(t=0\.002 s\).*sample #3"):
        io.load(path)
    # by receive (log) time the same bag is in order
    assert io.read_bag(path, time_source="receive").n_samples == len(stamps_ms)


def test_csv_mapping_scale_and_errors(tmp_path):
    d = _data(current=False)
    f = tmp_path / "rec.csv"
    lines = ["time;U_kV;x_mm"] + [f"{t};{v / 1e3};{x * 1e3}"
                                  for t, v, x in zip(d.t_s, d.voltage_v, d.tip_m, strict=True)]
    f.write_text("\n".join(lines))
    r = io.load(f, columns={"t_s": "time", "voltage_v": "U_kV", "tip_m": "x_mm"},
                scale={"voltage_v": 1e3, "tip_m": 1e-3})
    np.testing.assert_allclose(r.tip_m, d.tip_m, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(r.voltage_v, d.voltage_v, rtol=1e-12)
    assert r.current_a is None
    with pytest.raises(MissingChannelError, match=r"no column 't_s'.*\['time', 'U_kV', 'x_mm'\]"):
        io.load(f)
    g = tmp_path / "nan.csv"
    g.write_text("t_s,voltage_v,tip_m\n0,0,0\n0.001,100,nan\n0.002,100,0.001\n")
    with pytest.raises(Exception, match=r"tip_m has 1 NaN.*#1 \(t=0\.001 s\)"):
        io.load(g)
    h = tmp_path / "txt.csv"
    h.write_text("t_s,voltage_v,tip_m\n0,0,abc\n")
    with pytest.raises(CorruptDataError, match="'abc' is not a number"):
        io.load(h)
    with pytest.raises(EmptyDataError):
        (tmp_path / "e.csv").write_text("")
        io.load(tmp_path / "e.csv")
    # write/read round trip with default names
    io.write_csv(tmp_path / "rt.csv", _data())
    np.testing.assert_allclose(io.load(tmp_path / "rt.csv").current_a, _data().current_a, rtol=1e-9)


def test_mat_variables_struct_and_missing(tmp_path):
    import scipy.io

    d = _data()
    f = tmp_path / "rec.mat"
    scipy.io.savemat(str(f), {"rec": {"t": d.t_s, "u": d.voltage_v, "x": d.tip_m}})
    r = io.load(f, columns={"t_s": "rec.t", "voltage_v": "rec.u", "tip_m": "rec.x"})
    np.testing.assert_allclose(r.tip_m, d.tip_m)
    with pytest.raises(MissingChannelError, match=r"no variable 't_s'.*rec\{t, u, x\}"):
        io.load(f)
    io.write_mat(tmp_path / "rt.mat", d)
    np.testing.assert_allclose(io.load(tmp_path / "rt.mat").voltage_v, d.voltage_v)
    with pytest.raises(CorruptDataError):
        (tmp_path / "junk.mat").write_bytes(b"not a mat file at all")
        io.load(tmp_path / "junk.mat")
    with pytest.raises(CorruptDataError, match="unknown type"):
        (tmp_path / "x.parquet").write_bytes(b"")
        io.load(tmp_path / "x.parquet")
