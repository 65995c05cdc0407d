"""hasel-identify --init/--out with model files (curling): a PH element of the file is part of
the fitted model and is written back; signal-chain stages are refused by name."""
import pytest

from hasel_identification import cli, io
from hasel_identification.model_file import ModelFile, read_model_file, write_model_file
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

DT = 0.01


@pytest.fixture(scope="module")
def csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_model")
    P = HaselParameters.default(1)
    t, v = excitation(1.0, 5e-3, seed=3, chirp_share=0.2, f1_hz=1.0)
    ds = synthetic_dataset(P.replace(K_b=0.22), t, v, noise_m=10e-6, seed=3, dt_sim_s=DT)
    path = d / "r.csv"
    io.write_csv(path, ds)
    return d, path, P


def test_a_ph_element_of_init_is_fitted_with_and_written_back(csv, tmp_path):
    _d, path, P = csv
    init, out = tmp_path / "init.yaml", tmp_path / "out.yaml"
    write_model_file(init, ModelFile("curling", P, {"retention": {"C_r": 2e-10, "R_r": 1e10}}))
    rc = cli.run([str(path), "--init", str(init), "--free", "K_b,retention.C_r", "--dt", str(DT),
                  "--max-nfev", "4", "--workers", "1", "--quiet", "--out", str(out)])
    assert rc in (0, 1)               # a 4-evaluation fit may not converge; the file is written
    m = read_model_file(out, family="curling", require_elements=["retention"])
    assert m.elements["retention"]["R_r"] == 1e10                 # held (not in --free)
    assert m.elements["retention"]["C_r"] != 2e-10                # fitted
    assert m.params.K_b[0] != P.K_b[0]


def test_signal_stages_and_wrong_families_are_refused(csv, tmp_path, capsys):
    _d, path, P = csv
    init, out = tmp_path / "init.yaml", tmp_path / "out.yaml"
    write_model_file(init, ModelFile("curling", P, {"sensor_averaging": {"window_s": 0.1}}))
    assert cli.run([str(path), "--init", str(init), "--out", str(out)]) == 2
    assert "signal-chain stage(s) ['sensor_averaging']" in capsys.readouterr().err
    write_model_file(init, ModelFile("curling", P, {}))
    assert cli.run([str(path), "--init", str(init), "--family", "peano", "--out", str(out)]) == 2
    assert "--family peano, but the model file is family 'curling'" in capsys.readouterr().err
    assert not out.exists()
