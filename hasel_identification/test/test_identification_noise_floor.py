"""Issue 26 item 5: the "noise floor" line is the data's noise floor; the fit's (inflated)
residual scale is reported as such, with its reason."""
import math
import re

from hasel_identification import FitSpec, identify
from hasel_identification.fit import residual_scale_line
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

DT = 0.01
NOISE_M = 20e-6


def _fit(truth, P):
    t, v = excitation(1.0, 5e-3, seed=7, chirp_share=0.2, f1_hz=1.0)
    data = synthetic_dataset(truth, t, v, noise_m=NOISE_M, seed=7, dt_sim_s=DT)
    return identify([data], FitSpec(base=P, free=["K_b", "gamma1"]), dt_s=DT, workers=1,
                    max_nfev=8)


def _floor_um(lines) -> float:
    m = re.search(r"noise floor of the tip \(from the data\): ([0-9.e+-]+) µm", "\n".join(lines))
    assert m, lines
    return float(m.group(1))


def test_noise_floor_is_the_datas_when_the_model_misses_something():
    P = HaselParameters.default(1)
    # the truth differs in parameters the fit holds (b, L, gamma2): a residual far above the noise
    truth = P.replace(b=float(P.values["b"][0]) * 3.0, gamma2=float(P.values["gamma2"][0]) * 0.6)
    res = _fit(truth, P)
    ident = res.identifiability
    assert 0.5 * NOISE_M < ident["noise_m"] < 2.0 * NOISE_M
    assert ident["residual_scale_m"] > 3.0 * ident["noise_m"]
    assert math.isclose(ident["residual_scale_m"],
                        ident["residual_rms_m"] * math.sqrt(ident["std_inflation"]), rel_tol=1e-9)
    lines = res.identifiability_text()
    assert 0.5 * NOISE_M * 1e6 < _floor_um(lines) < 2.0 * NOISE_M * 1e6
    scale_line = [ln for ln in lines if ln.startswith("residual scale of the fit")]
    assert len(scale_line) == 1, lines
    assert "not the noise floor" in scale_line[0]
    assert "times the noise floor" in scale_line[0]        # its reason


def test_residual_scale_line_names_each_reason():
    white = residual_scale_line({"residual_scale_m": 21e-6, "residual_rms_m": 21e-6,
                                 "std_inflation": 1.0, "noise_m": 20e-6})
    assert "about the noise floor" in white
    coloured = residual_scale_line({"residual_scale_m": 4e-4, "residual_rms_m": 1e-4,
                                    "std_inflation": 16.0, "noise_m": 20e-6,
                                    "residual_autocorr": 0.88})
    assert "5 times the noise floor" in coloured and "not white" in coloured
    assert "400 µm" in coloured
