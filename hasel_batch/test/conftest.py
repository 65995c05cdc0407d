"""A small synthetic archive: two actuators of drawn parameters, a corrupt bag, a duplicate.

The truth parameters are drawn here (seeded), each base parameter a factor in
[0.8, 1.25] of the paper's, so that no record starts the fits at their answer.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from hasel_identification.io import write_csv
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters

DURATION_S = 6.0
DT_S = 0.01


def drawn_parameters(seed: int) -> HaselParameters:
    P0 = HaselParameters.default(4)
    rng = np.random.default_rng(seed)
    return P0.replace(**{k: float(P0.values[k][0]) * float(rng.uniform(0.8, 1.25))
                         for k in ("K_b", "gamma1")})


def make_archive(root, seed: int = 11):
    """Records: A/2026-03-01, A/2026-03-08, B/2026-03-02 (CSV), B/2026-03-05_bad.mcap (corrupt)
    and A/copy_of_first.csv (the bytes of A/2026-03-01). Returns {record name: truth params}."""
    truths = {"A": drawn_parameters(seed), "B": drawn_parameters(seed + 1)}
    plan = [("A", "2026-03-01_steps", 1), ("A", "2026-03-08_steps", 2), ("B", "2026-03-02_steps", 3)]
    names = {}
    for act, stem, k in plan:
        t, v = excitation(DURATION_S, dt_s=DT_S, peak_v=8e3, seed=k)
        ds = synthetic_dataset(truths[act], t, v, noise_m=10e-6, seed=k, name=stem)
        (root / act).mkdir(parents=True, exist_ok=True)
        write_csv(root / act / f"{stem}.csv", ds)
        names[f"{act}/{stem}"] = truths[act]
    (root / "B" / "2026-03-05_bad.mcap").write_bytes(b"\x89MCAP0\r\n this bag was cut off")
    shutil.copy(root / "A" / "2026-03-01_steps.csv", root / "A" / "copy_of_first.csv")
    return names


@pytest.fixture(scope="session")
def archive_template(tmp_path_factory):
    root = tmp_path_factory.mktemp("archive_template")
    truths = make_archive(root)
    return root, truths


@pytest.fixture
def archive(archive_template, tmp_path):
    root, truths = archive_template
    dst = tmp_path / "archive"
    shutil.copytree(root, dst)
    return dst, truths
