"""The model file round-trips through both tools on the curling family (issue 24 item 4,
issue 26 item 1): hasel-identify --out -> hasel-diagnose --baseline -> hasel-diagnose --out
(the extended model: base parameters and the named cause's element) -> hasel-identify --init.

Record: tests/hidden_effects.py's retention case of test_diagnosis_hidden_effects (seed
99152950, 40 s, nominal base), named there through the same command line.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hidden_effects import generate

from hasel_diagnosis.data import Record
from hasel_identification.model_file import read_model_file

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / ".venv" / "bin"


def _run(*args):
    proc = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=900)
    return proc


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_curling_model_file_round_trip(tmp_path):
    d = generate("retention", seed=99152950, duration_s=40.0)
    csv = tmp_path / "measured.csv"
    Record(d["t_s"], d["voltage_v"], d["tip_m"]).save_csv(csv)
    base, ext, ext2, js = (tmp_path / n for n in ("base.yaml", "ext.yaml", "ext2.yaml", "d.json"))
    # L held: with it free, the drift element runs to its plausible edge mimicking the
    # retention (hasel-identify refuses that fit)
    p = _run(BIN / "hasel-identify", csv, "--split", "0.667", "--free", "K_b,b,gamma1,gamma2",
             "--quiet", "--out", base)
    assert p.returncode in (0, 1), p.stderr                 # 1: converged short of the budget
    assert not read_model_file(base, family="curling").elements
    p = _run(BIN / "hasel-diagnose", csv, "--baseline", base, "--candidates", "retention",
             "leakage", "--out", ext, "--json", js)
    assert p.returncode == 0, p.stderr
    summary = json.loads(js.read_text())
    assert summary["cause"] == "retention", summary["verdict"]
    m = read_model_file(ext, family="curling", require_elements=["retention"])
    for k, v in d["effect"].items():
        assert 0.5 * v <= m.elements["retention"][k] <= 2.0 * v, (k, v, m.elements)
        assert m.elements["retention"][k] == summary["candidates"]["retention"]["params"][
            f"retention.{k}"]
    assert ext.read_text().startswith("# written_by: hasel-diagnose\n# verdict: Cause: retention")
    # back into the identification: the element is part of the model, held at the file's values
    p = _run(BIN / "hasel-identify", csv, "--split", "0.667", "--init", ext, "--free",
             "K_b,b,gamma1,gamma2", "--max-nfev", "6", "--out", ext2)
    assert p.returncode in (0, 1), p.stderr
    m2 = read_model_file(ext2, family="curling", require_elements=["retention"])
    assert m2.elements == m.elements
