"""FitSpec naming (base, per-subsystem, extension parameters), coordinates and uncertainty."""
import math
import pickle

import numpy as np
import pytest

from hasel_identification import ExtensionSpec, FitSpec, FitSpecError, uncertainty
from hasel_model import HaselParameters
from hasel_model.extensions import ModelElement


class Tagged(ModelElement):
    """A do-nothing element with parameters (stands in for a diagnosis extension)."""

    name = "tag"


def test_default_spec_is_the_papers_free_set_in_log_scale():
    s = FitSpec()
    assert s.free == ("K_b", "b", "L", "gamma1", "gamma2")
    assert set(s.log) == set(s.free) and not s.bounded
    P = HaselParameters.default(4)
    assert s.values0["K_b"] == pytest.approx(float(P.K_b[0]))
    z = np.array([0.1, -0.2, 0.3, 0.0, -0.05])
    vals = s.from_z(z)
    assert vals["K_b"] == pytest.approx(float(P.K_b[0]) * math.exp(0.1))
    np.testing.assert_allclose(s.to_z(vals), z, atol=1e-14)


def test_names_bounds_and_errors():
    with pytest.raises(FitSpecError, match="unknown parameter 'Kb'"):
        FitSpec(free=["Kb"])
    with pytest.raises(FitSpecError, match="not free"):
        FitSpec(free=["K_b"], bounds={"b": (0, 1)})
    with pytest.raises(FitSpecError, match="outside its bounds"):
        FitSpec(free=["K_b"], bounds={"K_b": (1.0, 2.0)})
    with pytest.raises(FitSpecError, match="index 7 out of range"):
        FitSpec(free=["K_b[7]"])
    with pytest.raises(FitSpecError, match="unknown extension parameter"):
        FitSpec(free=["leak.G"])
    s = FitSpec(free=["K_b", "b"], bounds={"b": (0.001, None)})
    assert s.bounded
    lo, hi = s.z_bounds()
    assert lo[1] == pytest.approx(math.log(0.001 / 0.0199)) and hi[1] == math.inf


def test_per_subsystem_and_extension_parameters_reach_the_model():
    s = FitSpec(free=["K_b[1]", "tag.k"], initial={"gamma1": 1.2},
                extensions=[ExtensionSpec(Tagged, {"k": 3.0, "c": 5.0})])
    vals = s.from_z(np.array([math.log(2.0), math.log(1.5)]))
    model = s.build(vals)
    P = HaselParameters.default(4)
    np.testing.assert_allclose(model.params.K_b, [P.K_b[0], 2 * P.K_b[1], P.K_b[2], P.K_b[3]])
    np.testing.assert_allclose(model.params.gamma1, 1.2)  # fixed value from 'initial'
    assert model.extensions[0].params == {"k": 4.5, "c": 5.0}
    # the spec travels to worker processes
    s2 = pickle.loads(pickle.dumps(s))
    assert s2.build(vals).extensions[0].params["k"] == 4.5


def test_custom_builder_gets_every_named_value():
    seen = {}

    def builder(values):
        seen.update(values)
        from hasel_model import HaselModel
        return HaselModel(HaselParameters.default(2).replace(K_b=values["K_b"]))

    s = FitSpec(free=["K_b", "my.scale"], initial={"my.scale": 2.0}, model_builder=builder)
    s.build(s.from_z(np.zeros(2)))
    assert seen == {"K_b": pytest.approx(0.202), "my.scale": 2.0}


def test_uncertainty_matches_linear_least_squares():
    rng = np.random.default_rng(3)
    N = 400
    A = np.column_stack([np.ones(N), np.linspace(0, 1, N), np.linspace(0, 1, N) ** 2])
    y = A @ [1.0, -2.0, 0.5] + 0.1 * rng.standard_normal(N)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = A @ coef - y
    cov, std, corr, cond, s = uncertainty(A, r, np.ones(3))
    s2 = r @ r / (N - 3)
    np.testing.assert_allclose(cov, s2 * np.linalg.inv(A.T @ A), rtol=1e-9)
    assert s == pytest.approx(math.sqrt(s2))
    assert abs(corr[1, 2]) > 0.9 and corr[0, 0] == 1.0
    An = A / np.linalg.norm(A, axis=0)
    assert cond == pytest.approx(np.linalg.cond(An), rel=1e-9)
    # a duplicated column is flagged: infinite condition, infinite errors
    B = np.column_stack([A[:, 1], A[:, 1]])
    _c, std_b, _r, cond_b, _s = uncertainty(B, r, np.ones(2))
    assert cond_b > 1e12
