"""Finite-sample coverage of split, normalized and Mondrian CP over random resplits.

As MAPIE's ``test_coverage_validity``: for a pool of exchangeable scores, random
calibration/test resplits give a mean coverage equal to ``k / (n + 1)``, which lies in
``[1 - alpha, 1 - alpha + 1 / (n + 1))``. The tolerance is the Monte-Carlo standard error
times a Bonferroni-corrected normal quantile over all checks in this file; seeds are fixed.
"""

import numpy as np
import pytest
from scipy.stats import norm

from egocp.conformal import SplitCP, coverage, expected_coverage

ALPHA = 0.1
N_CAL = [10, 20, 50, 100, 1000]
N_TEST = 200
RESPLITS = 400
N_CHECKS = len(N_CAL) * (1 + 1 + 3) + 2  # standard, normalized, Mondrian x 3 bins, real data
Z = norm.ppf(1 - 0.001 / (2 * N_CHECKS))


def assert_in_band(covs, n, label):
    covs = np.asarray(covs)
    tol = Z * covs.std(ddof=1) / np.sqrt(len(covs))
    mean = covs.mean()
    lo, hi = 1 - ALPHA, 1 - ALPHA + 1 / (n + 1)
    assert lo - tol <= mean <= hi + tol, f"{label}: mean coverage {mean:.4f} outside [{lo:.4f}, {hi:.4f}] +- {tol:.4f}"
    assert abs(mean - expected_coverage(n, ALPHA)) <= tol, f"{label}: {mean:.4f} != k/(n+1)"


pytestmark = pytest.mark.slow


@pytest.mark.parametrize("n", N_CAL)
def test_standard_cp_coverage_validity(n):
    rng = np.random.default_rng(n)
    pool = rng.lognormal(sigma=1.5, size=n + N_TEST)  # heavy-tailed, like pose errors
    covs = []
    for _ in range(RESPLITS):
        p = rng.permutation(pool)
        cp = SplitCP(ALPHA).calibrate(p[:n])
        covs.append(coverage(cp.covers(p[n:])))
    assert_in_band(covs, n, f"standard n={n}")


@pytest.mark.parametrize("n", N_CAL)
def test_normalized_cp_coverage_validity(n):
    rng = np.random.default_rng(100 + n)
    x = rng.uniform(size=n + N_TEST)
    sigma = 0.1 + 2 * x
    scores = np.abs(rng.standard_t(3, size=len(x))) * sigma  # heteroscedastic
    covs = []
    for _ in range(RESPLITS):
        p = rng.permutation(len(x))
        cal, test = p[:n], p[n:]
        cp = SplitCP(ALPHA).calibrate(scores[cal], sigma=sigma[cal])
        covs.append(coverage(cp.covers(scores[test], sigma=sigma[test])))
    assert_in_band(covs, n, f"normalized n={n}")


@pytest.mark.parametrize("n", N_CAL)
def test_mondrian_cp_coverage_validity_in_every_bin(n):
    rng = np.random.default_rng(200 + n)
    scales = [0.1, 1.0, 10.0]
    pools = [s * rng.exponential(size=n + N_TEST) for s in scales]
    per_bin = {b: [] for b in range(3)}
    std_hard = []
    for _ in range(RESPLITS):
        cal_s, cal_b, test_s, test_b = [], [], [], []
        for b, pool in enumerate(pools):
            p = rng.permutation(pool)
            cal_s.append(p[:n]), test_s.append(p[n:])
            cal_b.append(np.full(n, b)), test_b.append(np.full(N_TEST, b))
        cal_s, cal_b = np.concatenate(cal_s), np.concatenate(cal_b)
        test_s, test_b = np.concatenate(test_s), np.concatenate(test_b)
        covered = SplitCP(ALPHA).calibrate(cal_s, bins=cal_b).covers(test_s, bins=test_b)
        for b in range(3):
            per_bin[b].append(coverage(covered[test_b == b]))
        std = SplitCP(ALPHA).calibrate(cal_s).covers(test_s)
        std_hard.append(coverage(std[test_b == 2]))
    for b in range(3):
        assert_in_band(per_bin[b], n, f"Mondrian n={n} bin={b}")
    if n >= 50:  # one shared threshold under-covers the hard bin: the gap Mondrian closes
        assert np.mean(std_hard) < 0.8
