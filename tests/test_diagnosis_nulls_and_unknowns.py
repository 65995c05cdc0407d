"""No discovery on nulls whose base parameters are spread, no confident wrong name for an
effect the catalogue lacks, and the new measurement-chain elements found (issue 15).

Records come from tests/hidden_effects.py (truth plant independent of the catalogue, 20 um
noise, 5 um quantisation). Seeds are draws of ``numpy.random.default_rng(15)``
(``integers(1 << 30)``, in the order of the cases), none used while the diagnosis was
changed; each seed also draws the effect's magnitude and, through ``default_rng(seed + 1)``,
the truth's base parameters within +-20 % of the nominal table. For nulls the spread also
covers parameters outside the identification's free set (the drift circuit's R and r_L,
the links' mass: the inertia); R and r_L are then each set 10-20 % off the table,
either sign, so that every such null has a circuit the baseline file does not know.

Two paths for nulls: ``hasel-diagnose`` alone, and the main job's chain,
``hasel-identify`` then ``hasel-diagnose --baseline`` (the baseline file carries the
paper's R and r_L, not the truth's).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from diagnose_cli import worker_args
from hidden_effects import BASE_FREE, OUT_OF_CATALOGUE, OUTSIDE_FREE, draw_base, generate
from record_cache import cached

from hasel_diagnosis.data import Record
from hasel_model import HaselParameters

ROOT = Path(__file__).resolve().parents[1]
#: a diagnosis takes 30-60 s on a quiet machine and several minutes on a loaded one
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]
DURATION_S = 40.0
_SEEDS = [int(x) for x in np.random.default_rng(15).integers(1 << 30, size=10)]


def _record(tmp_path, kind, seed, names=BASE_FREE):
    rng = np.random.default_rng(seed + 1)
    P, f = draw_base(rng, 0.2, names)
    if "R" in names:   # the circuit surely differs from the table: 10-20 % off, either sign
        for k in ("R", "r_L"):
            f[k] = 1.0 + float(rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.2))
        P = P.replace(**{k: float(HaselParameters.default(n=4).values[k][0]) * f[k]
                         for k in ("R", "r_L")})
    d = cached(generate, kind, seed=seed, duration_s=DURATION_S, P=P)
    csv = tmp_path / "measured.csv"
    Record(d["t_s"], d["voltage_v"], d["tip_m"]).save_csv(csv)
    return d, f, csv


def _diagnose(tmp_path, csv, *extra):
    js = tmp_path / "out.json"
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--json", str(js),
                           *extra, *worker_args()], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(js.read_text())


@pytest.mark.parametrize("seed", _SEEDS[:2])
def test_null_with_spread_outside_the_free_set_alone(tmp_path, seed):
    d, f, csv = _record(tmp_path, None, seed, BASE_FREE + OUTSIDE_FREE)
    assert min(abs(f[k] - 1.0) for k in ("R", "r_L")) >= 0.1   # the circuit differs
    out = _diagnose(tmp_path, csv)
    assert out["cause"] is None, (f, out["verdict"])
    assert out["gain_pct_points"] == 0.0


def test_null_with_spread_through_identify_then_diagnose(tmp_path):
    seed = _SEEDS[2]
    d, f, csv = _record(tmp_path, None, seed, BASE_FREE + OUTSIDE_FREE)
    yml = tmp_path / "fit.yaml"
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-identify"), str(csv), "--out", str(yml),
                           "--quiet"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = _diagnose(tmp_path, csv, "--baseline", str(yml))
    assert out["baseline"]["start"] == "the --baseline file" and out["baseline"]["refitted"]
    assert out["cause"] is None, (f, out["verdict"])


@pytest.mark.parametrize("kind,seed", list(zip(OUT_OF_CATALOGUE, _SEEDS[3:7], strict=True)))
def test_effect_outside_the_catalogue_gets_no_name(tmp_path, kind, seed):
    d, f, csv = _record(tmp_path, kind, seed)
    assert d["trapped_fraction"] == 0.0
    out = _diagnose(tmp_path, csv, "--report", str(tmp_path / "report"))
    # "unexplained" (or no cause) is the honest verdict; a catalogue name would be a
    # confident wrong one
    assert out["cause"] is None, (kind, d["effect"], out["verdict"])
    if out["status"] in ("unexplained", "no_candidate"):
        assert "Unexplained" in out["verdict"]
    assert (tmp_path / "report" / "report.md").is_file()


@pytest.mark.parametrize("kind,seed", [("sensor_averaging", _SEEDS[7]),
                                       ("sensor_offset", _SEEDS[8])])
def test_measurement_chain_effect_is_named_or_ambiguous_with_it(tmp_path, kind, seed):
    d, f, csv = _record(tmp_path, kind, seed)
    out = _diagnose(tmp_path, csv)
    # averaging looks like a latency on step records: "ambiguous between" them, with the
    # chirp that separates them, is an honest answer; so is "unexplained" with this kind as
    # the best, partial candidate (measured: a 191 ms window, +7.1 pp, a 27 um residual left
    # structured, docs/diagnosis.md); any other name is not
    if out["cause"] is None and out["status"] == "unexplained":
        assert out["partial"] == kind, (d["effect"], out["verdict"])
        assert out["misfit_remains"] or out["structure_removed"] < 0.5
    elif out["cause"] is None:
        assert kind in out["ambiguous_with"], (d["effect"], out["verdict"])
        assert out["experiment"]["name"] == "high_rate_chirp"
    else:
        assert out["cause"] == kind, (d["effect"], out["verdict"])
        fitted = out["candidates"][kind]["params"]
        for k, v in d["effect"].items():
            assert abs(fitted[f"{kind}.{k}"] - v) <= 0.3 * abs(v), (k, v, fitted)


def test_json_only_and_readers_like_identify(tmp_path):
    d = cached(generate, None, seed=_SEEDS[9], duration_s=12.0)
    csv = tmp_path / "semi.csv"
    with open(csv, "w") as fh:
        fh.write("# exported by a DAQ\ntime;U_kV;tip_mm\n")
        np.savetxt(fh, np.column_stack([d["t_s"], d["voltage_v"] / 1e3, d["tip_m"] * 1e3]),
                   delimiter=";", fmt="%.10g")
    cols = "t_s=time,voltage_v=U_kV,tip_m=tip_mm"
    js = tmp_path / "out.json"
    bad = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--json", str(js),
                          "--columns", cols, "--scale", "tip_m=1e-3"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "probably kV" in bad.stderr and "Traceback" not in bad.stderr
    out = _diagnose(tmp_path, csv, "--columns", cols, "--scale", "voltage_v=1e3,tip_m=1e-3")
    assert out["cause"] is None and not (tmp_path / "report").exists()
    help_ = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), "--help"],
                           capture_output=True, text=True).stdout
    assert "refitted" in " ".join(help_.split()) and "--no-refit" in help_
