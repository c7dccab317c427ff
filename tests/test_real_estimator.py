"""Split CP on real estimator errors: RGBD-SLAM on TUM fr1/xyz against its ground truth."""

import numpy as np
import pytest

from egocp.conformal import expected_coverage
from egocp.data import read_tum
from egocp.study.protocol import resplit_coverage
from egocp.conformal.online import AdaptiveCI, aci_error_bound
from egocp.pairing import paired_scores


@pytest.fixture
def tum_pairs(real_data):
    est = read_tum(real_data / "tum_fr1_xyz_rgbdslam_estimate.txt")
    gt = read_tum(real_data / "tum_fr1_xyz_groundtruth.txt")
    return paired_scores(est, gt, "geodesic", max_diff=0.02)


def test_real_pairs_are_associated_and_counted(tum_pairs):
    assert len(tum_pairs.scores) == 786 and tum_pairs.n_unmatched == 2
    # errors of a working SLAM system: centimetres and a few degrees at most
    assert 0.005 < np.median(tum_pairs.scores) < 0.05


@pytest.mark.slow
def test_split_cp_covers_real_errors_over_random_resplits(tum_pairs):
    table = resplit_coverage(tum_pairs.scores, alpha=0.1, n_resplits=1000, seed=1)
    n_cal = table.n_cal.iloc[0]
    mean, se = table.coverage.mean(), table.coverage.std(ddof=1) / np.sqrt(len(table))
    tol = 4.0 * se
    assert 0.9 - tol <= mean <= 0.9 + 1 / (n_cal + 1) + tol
    assert abs(mean - expected_coverage(n_cal, 0.1)) <= tol


def test_aci_keeps_long_run_coverage_on_the_real_stream_in_time_order(tum_pairs):
    # in time order the errors drift (not exchangeable); ACI still meets its bound
    s = tum_pairs.scores
    cal, stream = s[:100], s[100:]
    res = AdaptiveCI(0.1, gamma=0.05).calibrate(cal).run(stream)
    miss = 1 - res.covered.mean()
    assert abs(miss - 0.1) <= aci_error_bound(0.1, 0.05, len(stream))
