"""Analytic gradients against finite differences; structure of J, R, g."""
import numpy as np
import pytest
from model_states import random_state

from hasel_model import HaselModel, HaselParameters


def fd_gradient(model, x, rel=1e-4):
    """4th-order central differences of H, one entry at a time, with the
    energy parts that do not depend on the entry left out (no cancellation)."""
    parts_of = {"theta": ("H_theta", "H_g", "H_Q"), "l_p": ("H_lp", "H_Q"), "p": ("H_p",),
                "phi": ("H_phi",), "Q": ("H_Q",)}
    names = model.layout.names()
    g = np.empty(model.size)
    for i, name in enumerate(names):
        blk = name.split("[")[0]
        keys = parts_of[blk]
        # H is quadratic in p, phi and Q: the 4th-order stencil is exact there for
        # any step, so take a large one (no cancellation against the other entries).
        r = 0.5 if blk in ("p", "phi", "Q") else rel
        h = r * abs(x[i])

        def H(dx, i=i, keys=keys):
            e = np.zeros(model.size)
            e[i] = dx
            p = model.energy_parts(x + e)
            return sum(p[k] for k in keys)

        g[i] = (-H(2 * h) + 8 * H(h) - 8 * H(-h) + H(-2 * h)) / (12 * h)
    return g


@pytest.mark.parametrize("n", [1, 4, 16])
def test_gradient_matches_finite_differences(n):
    model = HaselModel(HaselParameters.default(n=n))
    rng = np.random.default_rng(100 + n)
    for _ in range(3):
        x = random_state(model, rng)
        g = model.gradient(x)
        fd = fd_gradient(model, x)
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=0.0)


def test_discrete_gradient_identity_and_consistency(model4):
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = random_state(model4, rng)
        x2 = x + rng.normal(0, 1, x.size) * np.abs(x) * 1e-2
        dg = model4.discrete_gradient(x, x2)
        dH = model4.hamiltonian(x2) - model4.hamiltonian(x)
        assert abs(dg @ (x2 - x) - dH) <= 1e-12 * max(abs(dH), 1e-30) + 1e-15
        # consistency: tends to the gradient at the midpoint
        x3 = x + (x2 - x) * 1e-4
        np.testing.assert_allclose(model4.discrete_gradient(x, x3),
                                   model4.gradient(0.5 * (x + x3)), rtol=1e-6, atol=1e-12)


def test_structure_is_port_hamiltonian(model4):
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = random_state(model4, rng)
        R = model4.dissipation(x)
        assert np.linalg.eigvalsh(R).min() >= -1e-12 * np.abs(R).max()
        model4.check_structure(x)
        # the paper's matrix entries
        s = model4.layout.slices
        geo = model4.geometry.evaluate(x[s["theta"]], x[s["l_p"]])
        JR = model4.structure(x)
        np.testing.assert_allclose(np.diag(JR[s["l_p"], s["p"]]), geo.d)
        np.testing.assert_allclose(np.diag(JR[s["Q"], s["Q"]]), -1 / model4.params.R)


def test_continuous_power_balance(model4):
    """dH/dt = grad^T x_dot equals -grad^T R grad + y u + (disturbance power), pointwise,
    with R from model.dissipation and y from model.output (independent assemblies)."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = random_state(model4, rng)
        u, du, da = rng.uniform(1e3, 9e3), rng.uniform(-0.05, 0.05), rng.uniform(-50, 50)
        grad = model4.gradient(x)
        dHdt = grad @ model4.rhs(x, u, du, da)
        diss = grad @ model4.dissipation(x) @ grad
        sup = model4.output(x) * (u + da) + du * np.sum(grad[model4.layout.slices["p"]])
        assert diss >= 0
        assert abs(dHdt - (-diss + sup)) <= 1e-12 * (diss + abs(sup))


def test_output_is_power_conjugate(model4):
    x = random_state(model4, np.random.default_rng(5))
    g = model4.input_map(x)
    assert np.isclose(model4.output(x), g @ model4.gradient(x))
    s = model4.layout.slices
    ga = model4.params.gamma1 * np.cos(model4.params.gamma2 * x[s["theta"]])
    np.testing.assert_allclose(g[s["Q"]], ga / model4.params.R)
