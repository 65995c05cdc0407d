"""Random valid states for the model tests."""


def random_state(model, rng):
    """A random valid state: angles in the working range, l_p on or above its curve."""
    n = model.n
    x = model.rest_state()
    s = model.split(x)
    s["theta"][...] = rng.uniform(0.02, 0.19, n)
    s["l_p"][...] = model.params.L_p + rng.uniform(2e-4, 1.5e-3, n)
    s["p"][...] = rng.normal(0.0, 1.0, n) * model.M          # ~1 rad/s
    s["phi"][...] = rng.uniform(0.2, 1.0, n) * model.params.L * 300.0 / 30.0
    C = model.geometry.capacitance(s["theta"], s["l_p"])
    s["Q"][...] = C * rng.uniform(2e3, 8e3, n)
    return x
