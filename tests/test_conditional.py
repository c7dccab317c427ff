"""Conditional calibration over a function class: the quantile regression's dual equals its
primal, and coverage holds group by group where one threshold does not."""

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.sparse import csr_matrix, eye, hstack

from egocp.conformal import SplitCP
from egocp.conformal.conditional import ConditionalCP, quantile_regression


def _primal(X, y, tau):
    n, d = X.shape
    c = np.r_[np.zeros(d), np.full(n, tau), np.full(n, 1 - tau)]
    A = hstack([csr_matrix(X), eye(n), -eye(n)])
    return linprog(c, A_eq=A, b_eq=y, bounds=[(None, None)] * d + [(0, None)] * (2 * n), method="highs").x[:d]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_dual_gives_the_primal_quantile_regression(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(1, 3, 300)
    X = np.c_[np.ones(300), x, np.log(x)]
    y = x * rng.exponential(size=300)
    theta = quantile_regression(X, y, 0.9)
    ref = _primal(X, y, 0.9)
    loss = lambda t: np.sum(np.maximum(0.9 * (y - X @ t), -0.1 * (y - X @ t)))      # noqa: E731
    assert loss(theta) == pytest.approx(loss(ref), rel=1e-9)


def test_coverage_holds_in_each_group_the_class_can_express():
    """Two groups of frames with a 3x different error scale: one split-CP threshold over-covers
    the easy group and under-covers the hard one; calibration over the groups' indicators
    covers each within d / (n + 1) of the target, on average over calibration draws."""
    rng = np.random.default_rng(0)
    n, reps = 600, 150
    group_cov, split_cov = [], []
    for _ in range(reps):
        def draw(m):
            g = rng.random(m) < 0.3
            return np.c_[~g, g].astype(float), np.where(g, 3.0, 1.0) * rng.exponential(size=m), g
        Xc, yc, _ = draw(n)
        Xt, yt, gt = draw(2000)
        cp = ConditionalCP(0.1).calibrate(Xc, yc)
        covered = yt <= cp.threshold(Xt)
        group_cov.append([covered[~gt].mean(), covered[gt].mean()])
        one = SplitCP(0.1).calibrate(yc).covers(yt)
        split_cov.append([one[~gt].mean(), one[gt].mean()])
    easy, hard = np.mean(group_cov, axis=0)
    assert abs(easy - 0.9) < 0.01 + 2 / (n + 1) and abs(hard - 0.9) < 0.01 + 2 / (n + 1)
    split_easy, split_hard = np.mean(split_cov, axis=0)
    assert split_easy > 0.95 and split_hard < 0.8
    assert cp.slack == pytest.approx(2 / 601)


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="alpha"):
        ConditionalCP(1.5)
    with pytest.raises(ValueError, match="Phi"):
        ConditionalCP().calibrate(np.ones((5, 2)), np.ones(4))
    with pytest.raises(ValueError, match="Phi"):
        ConditionalCP().calibrate(np.full((5, 2), np.nan), np.ones(5))
    with pytest.raises(RuntimeError, match="calibrate"):
        ConditionalCP().threshold(np.ones((2, 2)))
    cp = ConditionalCP().calibrate(np.c_[np.ones(50), np.arange(50.0)], np.arange(50.0))
    with pytest.raises(ValueError, match=r"shape \(m, 2\)"):
        cp.threshold(np.ones((3, 3)))
    with pytest.raises(ValueError, match="level"):
        quantile_regression(np.ones((3, 1)), np.ones(3), 1.0)
