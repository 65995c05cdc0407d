"""The model file (hasel_identification.model_file): one writer and one reader, round trip,
and refusals that name what is wrong (issue 26 item 1, issue 24 item 4)."""
from pathlib import Path

import pytest
import yaml

from hasel_identification.model_file import (
    ModelFile,
    ModelFileError,
    element_table,
    read_model_file,
    write_model_file,
)
from hasel_model import HaselParameters
from hasel_model.peano import PeanoParameters

PUBLISHED = Path(__import__("hasel_model").__file__).resolve().parent / "data" / "peano_published.yaml"


def _curling(tmp_path, elements=None):
    P = HaselParameters.default(4).replace(K_b=0.25)
    path = write_model_file(tmp_path / "m.yaml", ModelFile("curling", P, elements or {},
                                                           {"written_by": "test"}))
    return P, path


def test_round_trip_curling_with_an_element(tmp_path):
    P, path = _curling(tmp_path, {"retention": {"C_r": 2.8e-10, "R_r": 1.5e10}})
    m = read_model_file(path)
    assert m.family == "curling" and m.params.allclose(P)
    assert m.elements == {"retention": {"C_r": 2.8e-10, "R_r": 1.5e10}}
    assert path.read_text().startswith("# written_by: test\n")     # provenance: a comment
    units = yaml.safe_load(path.read_text())["units"]
    assert units["retention.C_r"] == "F" and units["retention.R_r"] == "ohm" and units["K_b"]


def test_round_trip_peano_with_an_element(tmp_path):
    P = PeanoParameters.published().replace(k=60.0)
    path = write_model_file(tmp_path / "p.yaml", ModelFile("peano", P, {"sensor_averaging":
                                                                       {"window_s": 0.56}}))
    m = read_model_file(path, family="peano", require_elements=["sensor_averaging"])
    assert m.params.allclose(P) and m.flat_elements() == {"sensor_averaging.window_s": 0.56}


def test_a_file_without_elements_is_a_plain_parameter_file(tmp_path):
    P, path = _curling(tmp_path)
    assert HaselParameters.load_yaml(path).allclose(P)
    assert "elements" not in yaml.safe_load(path.read_text())


def test_the_published_peano_set_is_a_model_file():
    m = read_model_file(PUBLISHED)
    assert m.family == "peano" and m.params.allclose(PeanoParameters.published())


def _edit(path, **changes):
    d = yaml.safe_load(path.read_text())
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.mark.parametrize("elements, needle", [
    ({"retention": {"C_r": 2.8e-10}}, "element 'retention' lacks parameter(s) ['R_r']"),
    ({"retention": {"C_r": 5.0, "R_r": 1e10}}, "retention.C_r = 5 F is out of range"),
    ({"retention": {"C_r": float("nan"), "R_r": 1e10}}, "retention.C_r = nan must be finite"),
    ({"retention": {"C_r": 2e-10, "R_r": 1e10, "tau": 3}}, "has no parameter(s) ['tau']"),
    ({"warp_drive": {"c": 1}}, "element 'warp_drive' is not an element of the curling family"),
])
def test_bad_elements_are_refused_by_name(tmp_path, elements, needle):
    _P, path = _curling(tmp_path)
    _edit(path, elements=elements)
    with pytest.raises(ModelFileError) as ei:
        read_model_file(path)
    assert needle in str(ei.value) and str(path) in str(ei.value)


def test_wrong_family_missing_element_unit_and_unknown_family_are_refused(tmp_path):
    with pytest.raises(ModelFileError, match="the file is family 'peano', this reader wants 'curling'"):
        read_model_file(PUBLISHED, family="curling")
    _P, path = _curling(tmp_path, {"retention": {"C_r": 2.8e-10, "R_r": 1.5e10}})
    with pytest.raises(ModelFileError, match=r"element\(s\) \['creep'\] are missing"):
        read_model_file(path, require_elements=["creep"])
    d = yaml.safe_load(path.read_text())
    d["units"]["retention.C_r"] = "nF"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(ModelFileError, match="retention.C_r is given in 'nF'"):
        read_model_file(path)
    _edit(path, family="bimorph")
    with pytest.raises(ModelFileError, match="family 'bimorph' is unknown"):
        read_model_file(path)
    with pytest.raises(ModelFileError, match="is not an element of the peano family"):
        write_model_file(tmp_path / "x.yaml", ModelFile("peano", PeanoParameters.published(),
                                                        {"tip_load": {"m_L": 1e-3}}))


def test_peano_elements_use_the_peano_ranges():
    table = element_table("peano")
    assert set(table) == {"sensor_averaging", "sensor_offset", "retention", "creep"}
    assert table["retention"]["C_r"][0] == "F"
    # a Peano stack's C is nF: its retention range is not the curling one's
    assert table["retention"]["C_r"][2] > element_table("curling")["retention"]["C_r"][2]
