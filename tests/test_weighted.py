"""Weighted split CP under covariate shift."""

import numpy as np
import pytest

from egocp.conformal import SplitCP
from egocp.conformal.weighted import shift_weights, weighted_thresholds


def test_equal_weights_give_split_cp_exactly():
    rng = np.random.default_rng(0)
    for n in (9, 10, 19, 100, 1000):
        s = rng.lognormal(size=n)
        q = weighted_thresholds(s, np.ones(n), np.ones(5), 0.1)
        cp = SplitCP(0.1).calibrate(s) if n >= 9 else None
        assert np.all(q == float(cp.threshold())), n
    assert np.isinf(weighted_thresholds(np.arange(5.0), np.ones(5), np.ones(1), 0.1)).all()   # too few


def test_a_heavy_test_weight_raises_its_threshold():
    s = np.arange(1.0, 101.0)
    q = weighted_thresholds(s, np.ones(100), np.array([1.0, 20.0, 1e6]), 0.1)
    assert q[0] < q[1] and np.isinf(q[2])


def test_weights_correct_a_shift_that_breaks_split_cp():
    """Scores grow with x; the test set has larger x. Split CP under-covers, weighted CP does not."""
    rng = np.random.default_rng(1)
    covs_plain, covs_weighted = [], []
    for _ in range(30):
        x_cal, x_test = rng.normal(0, 1, (600, 1)), rng.normal(1.0, 1, (600, 1))
        s_cal = np.abs(rng.normal(0, 1, 600)) * np.exp(x_cal[:, 0])
        s_test = np.abs(rng.normal(0, 1, 600)) * np.exp(x_test[:, 0])
        covs_plain.append(np.mean(s_test <= float(SplitCP(0.1).calibrate(s_cal).threshold())))
        w_cal, w_test = shift_weights(x_cal, x_test)
        covs_weighted.append(np.mean(s_test <= weighted_thresholds(s_cal, w_cal, w_test, 0.1)))
    assert np.mean(covs_plain) < 0.85
    assert np.mean(covs_weighted) == pytest.approx(0.9, abs=0.03)


def test_no_shift_gives_weights_near_one_and_bad_input_is_refused():
    rng = np.random.default_rng(2)
    w_cal, w_test = shift_weights(rng.normal(size=(500, 3)), rng.normal(size=(500, 3)))
    assert np.median(w_cal) == pytest.approx(1.0, abs=0.15) and np.median(w_test) == pytest.approx(1.0, abs=0.15)
    with pytest.raises(ValueError, match="expected"):
        shift_weights(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        shift_weights(np.full((3, 2), np.nan), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="> 0"):
        weighted_thresholds([1.0, 2.0], [1.0, 0.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="cal_weights"):
        weighted_thresholds([1.0, 2.0], [1.0], [1.0], 0.1)
    with pytest.raises(ValueError, match="alpha"):
        weighted_thresholds([1.0, 2.0], [1.0, 1.0], [1.0], 1.5)
