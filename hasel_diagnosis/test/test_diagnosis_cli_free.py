"""hasel-diagnose --free: the base parameters it may fit are checked before any work."""
import pytest

from hasel_diagnosis.cli import main


@pytest.mark.parametrize("free, bad", [("b,K_x", "K_x"), (",", "nothing given")])
def test_free_names_are_checked_first(tmp_path, capsys, free, bad):
    csv = tmp_path / "never_read.csv"          # the check comes before the data is read
    with pytest.raises(SystemExit) as ei:
        main([str(csv), "--free", free])
    assert ei.value.code == 2
    err = capsys.readouterr().err
    assert bad in err and "allowed are K_b, b, L, gamma1, gamma2" in err
