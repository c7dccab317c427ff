"""Difficulty models without a network: a power law that never lets faster motion look
easier, and nearest neighbours that extrapolate flat."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from egocp.difficulty import FEATURE_NAMES
from egocp.difficulty.simple import SPEED_FEATURES, LogLinearDifficulty, NeighbourDifficulty

SPEED = FEATURE_NAMES.index("trans_vel")


def _rows(rng, n, scale=1.0):
    X = rng.gamma(2.0, 1.0, size=(n, len(FEATURE_NAMES))) * 0.1
    X[:, SPEED] = rng.gamma(2.0, 1.0, n) * scale
    scores = 3.0 * X[:, SPEED] ** 1.5 * rng.lognormal(0.0, 0.3, n)
    return X, scores


def test_the_power_law_is_recovered_and_extrapolates_upwards():
    rng = np.random.default_rng(0)
    X, s = _rows(rng, 2000)
    model = LogLinearDifficulty().fit(X, s)
    assert model.weights[SPEED] > 1.0                         # the power (1.5 in log units, standardised)
    Xt, st = _rows(rng, 1000, scale=4.0)                 # a faster participant than the source
    sig = model.sigma(Xt)
    assert spearmanr(sig, st).statistic > 0.8
    faster = X[:5].copy()
    faster[:, SPEED] = X[:, SPEED].max() * np.array([1, 2, 4, 8, 16])
    assert np.all(np.diff(model.sigma(faster)) > 0)          # beyond the training range: still growing
    assert model.n_train == 2000 and (sig >= model.floor).all()


def test_speed_weights_stay_non_negative_even_where_the_source_says_otherwise():
    rng = np.random.default_rng(1)
    X, _ = _rows(rng, 1500)
    s = 1.0 / (X[:, SPEED] + 0.1)                          # faster looks easier on the source
    model = LogLinearDifficulty().fit(X, s)
    speed_cols = [j for j in SPEED_FEATURES]
    assert (model.weights[speed_cols] >= -1e-12).all()
    free = LogLinearDifficulty(monotone=()).fit(X, s)
    assert free.weights[SPEED] < 0                          # unconstrained, it would learn the inversion


def test_neighbours_rank_the_source_like_frames_and_extrapolate_flat():
    rng = np.random.default_rng(2)
    X, s = _rows(rng, 2000)
    model = NeighbourDifficulty(k=25).fit(X, s)
    Xt, st = _rows(rng, 500)
    assert spearmanr(model.sigma(Xt), st).statistic > 0.6
    far = np.repeat(X[:1], 3, axis=0)                       # one frame, ever faster
    far[:, SPEED] = X[:, SPEED].max() * np.array([2.0, 10.0, 100.0])
    sig = model.sigma(far)
    power = LogLinearDifficulty().fit(X, s).sigma(far)
    # far beyond the range the neighbours stop changing: 10x to 100x the fastest source frame
    # moves knn's sigma a little, the power law's by more than an order of magnitude
    assert sig[2] / sig[1] < 1.5 and power[2] / power[1] > 10


@pytest.mark.parametrize("call, match", [
    (lambda m: m.fit(np.full((30, 20), np.nan), np.ones(30)), "X"),
    (lambda m: m.fit(np.ones((30, 20)), np.ones(29)), "scores"),
    (lambda m: m.fit(np.ones((30, 20)), -np.ones(30)), "scores"),
    (lambda m: m.fit(np.ones((9, 20)), np.ones(9)), "at least 10"),
])
@pytest.mark.parametrize("model", [LogLinearDifficulty, NeighbourDifficulty])
def test_bad_training_rows_are_refused_by_name(model, call, match):
    with pytest.raises(ValueError, match=match):
        call(model())
