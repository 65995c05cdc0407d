"""Parameters: the table, readings, validation messages, YAML round trip."""
import numpy as np
import pytest

from hasel_model import READINGS, HaselParameters, ParameterError


def test_table_values_in_si_and_readings():
    lit = HaselParameters.from_table(4, "table_literal")
    pct = HaselParameters.from_table(4, "gamma1_percent")
    assert lit.gamma1[0] == pytest.approx(104.33)
    assert pct.gamma1[0] == pytest.approx(1.0433)
    assert lit.L[0] == 150.0 and lit.t[0] == pytest.approx(18e-6) and lit.m.sum() == pytest.approx(0.047)
    assert set(READINGS) >= {"table_literal", "gamma1_percent"}
    assert HaselParameters.default().reading == "gamma1_percent"


@pytest.mark.parametrize("name,value,match", [
    ("K_b", -0.1, "K_b"), ("b", 0.0, "b"), ("R", np.nan, "finite"), ("L", [1.0, 2.0], "length"),
    ("eps_r", 0.5, "eps_r"), ("g", -9.81, "g"), ("L_p", 0.01, "L_p >= L_v"),
])
def test_bad_parameter_names_itself_and_its_range(name, value, match):
    with pytest.raises(ParameterError, match=match):
        HaselParameters.default(n=4).replace(**{name: value})


def test_bad_n_and_unknown_names():
    with pytest.raises(ParameterError, match="n"):
        HaselParameters.default(n=0)
    with pytest.raises(ParameterError, match="unknown"):
        HaselParameters.default().replace(K_q=3.0)


def test_yaml_round_trip_with_differing_subsystems(tmp_path):
    P = HaselParameters.default(n=3).replace(K_b=[0.2, 0.21, 0.22], b=0.03)
    f = tmp_path / "p.yaml"
    P.save_yaml(f)
    Q = HaselParameters.load_yaml(f)
    assert Q.allclose(P)
    assert "units" in f.read_text()
    f.write_text("n: 3\nK_b: [1, 2]\n")
    with pytest.raises(ParameterError):
        HaselParameters.load_yaml(f)
    with pytest.raises(ParameterError, match="does not exist"):
        HaselParameters.load_yaml(tmp_path / "missing.yaml")
