"""The reader of paired single-column text files (the format of the measured Peano-HASEL
records, docs/real_data.md) on small files written here: one value per line in
'%.18e' style or short form, no header, no time column, position in mm, voltage in V.
The real files are never used (no licence, no network in CI)."""
import numpy as np
import pytest

from hasel_identification.errors import DataError, MissingChannelError
from hasel_identification.io.load import load


def _write(path, values, fmt="%.18e"):
    np.savetxt(path, np.asarray(values, float), fmt=fmt)
    return str(path)


@pytest.fixture
def pair(tmp_path):
    rng = np.random.default_rng(16)
    n = 500
    volts = np.where((np.arange(n) // 100) % 2 == 1, 5500.0, 0.0) + rng.normal(0, 3.0, n)
    pos_mm = 0.0405 + 5.3 * (volts > 2000) + rng.normal(0, 1e-4, n)
    return (_write(tmp_path / "Pos.txt", pos_mm), _write(tmp_path / "Volt.txt", volts, fmt="%.15g"),
            pos_mm, volts)


def test_paired_files_read_with_rate_and_scale(pair):
    pos, volt, pos_mm, volts = pair
    ds = load({"tip_m": pos, "voltage_v": volt}, rate_hz=100.0, scale={"tip_m": 1e-3})
    np.testing.assert_allclose(ds.tip_m, pos_mm * 1e-3, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ds.voltage_v, volts, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ds.t_s, np.arange(pos_mm.size) / 100.0, rtol=0, atol=1e-12)
    said = " | ".join(ds.meta["assumed"])
    assert "100 Hz" in said and "0.001" in said      # the CLI can say what it assumed


def test_paired_files_as_command_line_text(pair):
    pos, volt, pos_mm, _ = pair
    ds = load(f"tip_m={pos},voltage_v={volt}", rate_hz=100.0, scale={"tip_m": 1e-3})
    assert ds.tip_m.size == pos_mm.size


def test_paired_files_need_a_rate(pair):
    pos, volt, *_ = pair
    with pytest.raises(MissingChannelError, match="rate"):
        load({"tip_m": pos, "voltage_v": volt}, rate_hz=None, scale={"tip_m": 1e-3})


def test_paired_files_of_different_length_are_refused(tmp_path, pair):
    pos, _volt, _pos_mm, volts = pair
    short = _write(tmp_path / "short.txt", volts[:-3])
    with pytest.raises(DataError, match="length"):
        load({"tip_m": pos, "voltage_v": short}, rate_hz=100.0, scale={"tip_m": 1e-3})


def test_a_two_column_file_is_not_a_paired_file(tmp_path, pair):
    pos, _volt, pos_mm, volts = pair
    two = tmp_path / "two.txt"
    np.savetxt(two, np.column_stack([volts, volts]))
    with pytest.raises(DataError, match="column"):
        load({"tip_m": pos, "voltage_v": str(two)}, rate_hz=100.0, scale={"tip_m": 1e-3})


def test_positions_left_in_mm_are_caught(pair):
    """Without the mm scale the 'metres' are 5.3 m of stroke: the unit check says so."""
    pos, volt, *_ = pair
    ds = load({"tip_m": pos, "voltage_v": volt}, rate_hz=100.0)
    with pytest.raises(DataError):
        ds.check_units()
