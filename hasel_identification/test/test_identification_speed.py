"""The fit must not crawl: a bound on residual evaluations on the benchmark's own record.

benchmarks/identify_speed.py times this record; a regression like the one that took
it from 8 to 24 residual evaluations (LM crawling along the K_b-b-gamma1 valley) must
fail here, not only show up in a benchmark nobody reran. Counts, not wall time.
"""
import pytest

from hasel_identification import FitSpec, identify
from hasel_identification.synthetic import benchmark_record

MAX_RESIDUAL_EVALUATIONS = 12   # 10 measured with whitened coordinates; 24 before


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_benchmark_record_converges_in_few_evaluations_and_recovers_the_truth():
    truth, P, data = benchmark_record()
    res = identify([data], FitSpec(base=P), dt_s=0.01, workers=2)
    assert res.nfev <= MAX_RESIDUAL_EVALUATIONS, f"{res.nfev} residual evaluations"
    assert res.n_simulations <= 6 * MAX_RESIDUAL_EVALUATIONS
    assert res.success
    for n in res.free:
        tv = float(truth.values[n][0])
        assert abs(res.values[n] - tv) < 3.0 * res.std_errors[n], (n, res.values[n], tv, res.std_errors[n])
    assert res.residual_std_m == pytest.approx(20e-6, rel=0.02)
    info = res.identifiability
    assert info["noise_m"] == pytest.approx(20e-6, rel=0.1)      # the noise floor from the data alone
    assert all(d["determined"] for d in info["directions"])      # 60 s of steps and chirp pin all five
