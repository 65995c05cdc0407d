"""hasel-identify end to end on a small bag: YAML loadable by hasel_model, JSON keys, report."""
import json
import subprocess
import sys

import pytest

from hasel_identification import cli, io
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

DT = 0.01  # coarse: this test checks the plumbing; recovery is test_identification_fit's job


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    P = HaselParameters.default(1)
    truth = P.replace(K_b=0.202 * 1.1, gamma1=1.0433 * 0.95)
    out = {}
    for k, seed in enumerate([3, 4]):
        t, v = excitation(1.5, 5e-3, seed=seed, chirp_share=0.2, f1_hz=1.0)
        ds = synthetic_dataset(truth, t, v, noise_m=10e-6, seed=seed, dt_sim_s=DT, name=f"r{k}")
        out[k] = io.write_bag(d / f"run{k}", ds)
    init = d / "init.yaml"
    P.save_yaml(init)
    return d, out, init, truth


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_cli_bag_to_yaml_json_report(recordings, capsys):
    d, bags, init, truth = recordings
    rc = cli.run([str(bags[0]), "--validate", str(bags[1]), "--init", str(init), "--free", "K_b,gamma1",
                  "--dt", str(DT), "--out", str(d / "p.yaml"), "--json", str(d / "s.json"),
                  "--report", str(d / "rep")])
    assert rc == 0
    P = HaselParameters.load_yaml(d / "p.yaml")
    s = json.loads((d / "s.json").read_text())
    for key in ("parameters", "std_errors", "fit_estimation_pct", "fit_validation_pct",
                "condition_number", "correlation", "correlated_pairs"):
        assert key in s
    assert set(s["parameters"]) == {"K_b", "gamma1"}
    assert float(P.K_b[0]) == pytest.approx(s["parameters"]["K_b"])
    assert s["parameters"]["K_b"] == pytest.approx(float(truth.K_b[0]), rel=0.02)
    assert s["parameters"]["gamma1"] == pytest.approx(float(truth.gamma1[0]), rel=0.02)
    assert list(s["fit_validation_pct"]) == ["run1"] and s["fit_validation_pct"]["run1"] > 90
    assert s["fit_estimation_pct"]["run0"] > 90
    md = (d / "rep" / "report.md").read_text()
    assert "K_b" in md and "compare_0.png" in md
    png = (d / "rep" / "compare_1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    err = capsys.readouterr().err
    assert "eval" in err and "cost" in err  # progress lines


def test_cli_bad_inputs_exit_2_with_the_reason(recordings, tmp_path, capsys):
    d, bags, init, truth = recordings
    assert cli.run([str(bags[0]), "--free", "K_b,Kb", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "unknown parameter 'Kb'" in capsys.readouterr().err
    csv = tmp_path / "mm.csv"
    csv.write_text("t_s,voltage_v,tip_m\n0,0,0\n0.01,8000,12.5\n0.02,8000,20.1\n")
    assert cli.run([str(csv), "--out", str(tmp_path / "x.yaml")]) == 2
    assert "probably millimetres" in capsys.readouterr().err
    assert cli.run([str(tmp_path / "nope.mcap"), "--out", str(tmp_path / "x.yaml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_console_script_is_installed():
    exe = __import__("pathlib").Path(sys.executable).with_name("hasel-identify")
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--validate" in out.stdout and "--json" in out.stdout
