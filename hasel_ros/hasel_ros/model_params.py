"""The model parameters every model-using node declares, and how they are loaded.

The sim, the controller and the estimator each build a :class:`hasel_model.HaselModel`.
They declare the same two parameters (:data:`MODEL_PARAMETERS`): ``n_subsystems``
and ``parameters_file`` (a YAML of ``HaselParameters.save_yaml``, e.g. the output of
``hasel-identify``), and :func:`load_parameters` treats a mismatch the same way in
every node: a file whose ``n`` differs from ``n_subsystems`` is refused at start
with a message naming both (a node that silently took the file's ``n`` would model
another actuator than the rest of the graph).
"""
from __future__ import annotations

__all__ = ["MODEL_PARAMETERS", "ModelParametersError", "load_parameters"]

#: name -> (default, description, range, read_only), the hasel_ros.params table format
MODEL_PARAMETERS = {
    "n_subsystems": (4, "number of subsystems n of the model (the paper's 4)", (1, 64), True),
    "parameters_file": ("", "model parameters YAML (HaselParameters.save_yaml, e.g. "
                        "hasel-identify's output); empty = HaselParameters.default(n)",
                        None, True),
}


class ModelParametersError(ValueError):
    """The model parameters of a node cannot be loaded as configured."""


def load_parameters(n_subsystems: int, parameters_file: str = "", reading: str = ""):
    """The node's :class:`hasel_model.HaselParameters`.

    From ``parameters_file`` when given (its ``n`` must equal ``n_subsystems``),
    else from the table with ``reading`` when given, else the default for ``n``.

    Raises
    ------
    ModelParametersError
        The file does not exist or cannot be read, or its ``n`` differs.
    """
    from hasel_model import HaselParameters

    n = int(n_subsystems)
    if parameters_file:
        try:
            params = HaselParameters.load_yaml(parameters_file)
        except (OSError, ValueError, TypeError, KeyError) as exc:
            raise ModelParametersError(
                f"parameters_file {parameters_file!r} cannot be loaded: {exc}") from exc
        if params.n != n:
            raise ModelParametersError(
                f"parameters_file {parameters_file!r} has n = {params.n} subsystems, but "
                f"n_subsystems = {n}: set n_subsystems to {params.n} or use a file for n = {n}")
        return params
    if reading:
        return HaselParameters.from_table(n, reading)
    return HaselParameters.default(n=n)
