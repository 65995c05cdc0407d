"""The command line serves the Peano family (issue 24 item 4): hasel-identify and
hasel-diagnose take --family and the same data options, the published Peano set works as
--init, and the model file round-trips identify --out -> diagnose --baseline -> diagnose
--out -> identify --init."""
import json
from pathlib import Path

import numpy as np
import pytest

from hasel_diagnosis import cli as dcli
from hasel_diagnosis.peano_reduced import PeanoReducedSimulator
from hasel_identification import cli as icli
from hasel_identification.model_file import ModelFile, read_model_file, write_model_file
from hasel_model.peano import PeanoParameters

PUBLISHED = str(Path(__import__("hasel_model").__file__).resolve().parent / "data"
                / "peano_published.yaml")
RATE_HZ = 100.0
WINDOW_S = 0.3


def _pulses(seed=5, n=8, on_s=2.0, off_s=1.5):
    rng = np.random.default_rng(seed)
    t = np.arange(int(round((1.0 + n * (on_s + off_s)) * RATE_HZ))) / RATE_HZ
    u = np.zeros_like(t)
    for k, lv in enumerate(rng.uniform(2000.0, 6000.0, n)):
        t0 = 1.0 + k * (on_s + off_s)
        u += lv * np.clip((t - t0) / 0.05, 0, 1) * np.clip((t0 + on_s + 0.05 - t) / 0.05, 0, 1)
    return t, u


@pytest.fixture(scope="module")
def paired(tmp_path_factory):
    """Paired single-column files (mm, V; no time column) of a stack whose reading is a
    trailing WINDOW_S moving average, base parameters off the published ones."""
    d = tmp_path_factory.mktemp("peano_cli")
    truth = PeanoParameters.published().replace(k=458.18 * 1.1, eps_r=3.15 * 0.92, r=1e6)
    t, u = _pulses()
    y = PeanoReducedSimulator(truth).run(1.0 / RATE_HZ, u)
    k = int(round(WINDOW_S * RATE_HZ))
    pad = np.concatenate([np.full(k - 1, y[0]), y])
    cs = np.concatenate([[0.0], np.cumsum(pad)])
    y = (cs[k:] - cs[:-k]) / k + np.random.default_rng(1).normal(0.0, 5e-6, y.size)
    np.savetxt(d / "pos.txt", y * 1e3)
    np.savetxt(d / "volt.txt", u)
    return d, f"tip_m={d / 'pos.txt'},voltage_v={d / 'volt.txt'}"


def _fit_validation(out: str) -> float:
    line = [ln for ln in out.splitlines() if "fit validation" in ln]
    assert line, out
    return float(line[0].split()[-2])


def _common(spec):
    return [spec, "--rate", "100", "--scale", "tip_m=1e-3", "--split", "0.667"]


def test_both_tools_share_the_family_and_data_options():
    def opts(ap):
        return {s for a in ap._actions for s in a.option_strings}

    shared = {"--family", "--columns", "--scale", "--rate", "--split", "--window", "--resample"}
    assert shared <= opts(icli.build_parser()) and shared <= opts(dcli.build_parser())
    for ap in (icli.build_parser(), dcli.build_parser()):
        fam = next(a for a in ap._actions if "--family" in a.option_strings)
        assert tuple(fam.choices) == ("curling", "peano")


def test_refusals_name_the_problem(paired, tmp_path, capsys):
    _d, spec = paired
    rc = icli.run(_common(spec) + ["--family", "curling", "--init", PUBLISHED,
                                   "--out", str(tmp_path / "x.yaml")])
    assert rc == 2
    assert "--family curling, but the model file is family 'peano'" in capsys.readouterr().err
    rc = icli.run([spec, "--rate", "100", "--scale", "tip_m=1e-3", "--family", "peano",
                   "--out", str(tmp_path / "x.yaml")])
    assert rc == 2 and "give --split FRACTION" in capsys.readouterr().err
    rc = dcli.main(_common(spec) + ["--family", "peano", "--free", "k,K_b"])
    assert rc == 2 and "K_b" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_model_file_round_trip_through_both_tools(paired, tmp_path, capsys):
    _d, spec = paired
    base, ext, ext_el, ext2, js = (str(tmp_path / n) for n in
                                   ("base.yaml", "ext.yaml", "ext_el.yaml", "ext2.yaml", "d.json"))
    # the published set as --init (it failed with "'peano' is not a number")
    assert icli.run(_common(spec) + ["--init", PUBLISHED, "--out", base, "--quiet"]) == 0
    b = read_model_file(base, family="peano")
    assert not b.elements and b.params.k != PeanoParameters.published().k
    base_fit = _fit_validation(capsys.readouterr().out)
    # identify --out -> diagnose --baseline -> diagnose --out (family from the file)
    assert dcli.main(_common(spec) + ["--baseline", base, "--candidates", "sensor_averaging",
                                      "sensor_offset", "--out", ext, "--json", js]) == 0
    summary = json.loads(Path(js).read_text())
    e = read_model_file(ext, family="peano")
    assert set(e.elements) == ({summary["cause"]} if summary["cause"] else set())
    assert f"# verdict: {summary['verdict'].split()[0]}" in Path(ext).read_text()
    assert summary["candidates"]["sensor_averaging"]["fit_validation_pct"] > \
        summary["fit_baseline_pct"]
    # the model diagnose --out writes when it names the cause (rule 5 keeps it unnamed on this
    # record: its residual stays structured), back into the identification, which refits it
    # (started from the published set, as benchmarks/real_data.py does: from the identified
    # baseline, whose b and r bent to mimic the filter, the window found is a third of the truth's)
    assert dcli.main(_common(spec) + ["--family", "peano", "--candidates", "sensor_averaging",
                                      "--json", js]) == 0
    cand = json.loads(Path(js).read_text())["candidates"]["sensor_averaging"]["params"]
    assert 0.9 * WINDOW_S < cand["sensor_averaging.window_s"] < 1.1 * WINDOW_S
    write_model_file(ext_el, ModelFile(
        "peano", e.params.replace(**{k: v for k, v in cand.items() if "." not in k}),
        {"sensor_averaging": {"window_s": cand["sensor_averaging.window_s"]}}))
    assert icli.run(_common(spec) + ["--init", ext_el, "--out", ext2, "--quiet"]) == 0
    e2 = read_model_file(ext2, family="peano", require_elements=["sensor_averaging"])
    assert 0.8 * WINDOW_S < e2.elements["sensor_averaging"]["window_s"] < 1.2 * WINDOW_S
    assert _fit_validation(capsys.readouterr().out) > base_fit + 3.0     # the filter is modelled
    # and the extended file into the diagnosis: refused, it diagnoses a base model
    assert dcli.main(_common(spec) + ["--baseline", ext2]) == 2
    assert "holds element(s) ['sensor_averaging']" in capsys.readouterr().err
