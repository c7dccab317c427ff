"""Weighted split CP under covariate shift (Tibshirani, Barber, Candès & Ramdas, NeurIPS 2019).

When calibration and test frames come from different participants, their inputs differ in
distribution (one moves faster than the other), and split CP's guarantee no longer holds.
If only the inputs shift (the law of the score given the features is the same), weighting
each calibration score by the likelihood ratio ``w(x) = dP_test / dP_cal (x)`` restores it:
test frame ``j`` gets the ``1 - alpha`` quantile of

    sum_i p_i(x_j) delta_{s_i} + p_j(x_j) delta_{+inf},   p_i = w(x_i) / (sum_l w(x_l) + w(x_j)).

The ratio is estimated, as the paper above does, with a probabilistic classifier that tells
calibration from test inputs (:func:`shift_weights`, logistic regression from scikit-learn);
it sees the test frames' features, never their scores. :func:`weighted_thresholds` computes
every test frame's threshold at once (sorting once, then a binary search per frame).
"""

from __future__ import annotations

import numpy as np

from egocp.geometry.validation import as_real_array, as_scores, check_alpha

__all__ = ["shift_weights", "weighted_thresholds"]


def shift_weights(cal_features, test_features, C: float = 1.0, clip: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Estimated likelihood ratios ``dP_test / dP_cal`` of calibration and test inputs.

    Parameters
    ----------
    cal_features : array_like, shape (n, D)
    test_features : array_like, shape (m, D)
        Inputs only (never the scores).
    C : float
        Inverse L2 regularisation of the logistic regression (scikit-learn's ``C``).
    clip : float
        Classifier probabilities are clipped to ``[clip, 1 - clip]``, so that no frame gets
        an unbounded weight.

    Returns
    -------
    w_cal : numpy.ndarray, shape (n,)
    w_test : numpy.ndarray, shape (m,)
        ``p / (1 - p) * n / m`` with ``p`` the classifier's probability of "test"; the
        factor corrects for the class sizes, so that without shift the weights are about 1.
    """
    from egocp._extras import require

    LogisticRegression = require("sklearn.linear_model", "learn", "shift_weights").LogisticRegression
    StandardScaler = require("sklearn.preprocessing", "learn", "shift_weights").StandardScaler

    a, b = as_real_array(cal_features, "cal_features"), as_real_array(test_features, "test_features")
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or not len(a) or not len(b):
        raise ValueError(f"cal_features, test_features: expected (n, D) and (m, D) with n, m >= 1, got {a.shape} "
                         f"and {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("cal_features, test_features: must be finite")
    if not 0 < clip < 0.5:
        raise ValueError(f"clip: must lie in (0, 0.5), got {clip}")
    X = StandardScaler().fit_transform(np.vstack([a, b]))
    y = np.r_[np.zeros(len(a)), np.ones(len(b))]
    p = LogisticRegression(C=float(C), max_iter=2000).fit(X, y).predict_proba(X)[:, 1]
    p = np.clip(p, clip, 1 - clip)
    w = p / (1 - p) * len(a) / len(b)
    return w[: len(a)], w[len(a):]


def weighted_thresholds(cal_scores, cal_weights, test_weights, alpha: float) -> np.ndarray:
    """Each test frame's weighted conformal threshold (module docstring).

    Parameters
    ----------
    cal_scores : array_like, shape (n,)
    cal_weights : array_like, shape (n,)
        Likelihood ratios of the calibration inputs (> 0).
    test_weights : array_like, shape (m,)
        Likelihood ratio of each test input (> 0).
    alpha : float
        Target miscoverage in (0, 1).

    Returns
    -------
    numpy.ndarray, shape (m,)
        Thresholds in score units; ``inf`` where the test frame's own weight leaves less than
        ``1 - alpha`` of the mass on the calibration scores. With equal weights this is split
        CP's ``ceil((n + 1)(1 - alpha))``-th smallest score.
    """
    s = as_scores(cal_scores, "cal_scores")
    wc, wt = as_real_array(cal_weights, "cal_weights").ravel(), as_real_array(test_weights, "test_weights").ravel()
    if wc.shape != s.shape:
        raise ValueError(f"cal_weights: expected shape {s.shape}, got {wc.shape}")
    for name, w in (("cal_weights", wc), ("test_weights", wt)):
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"{name}: weights must be finite and > 0")
    check_alpha(alpha)
    order = np.argsort(s, kind="stable")
    s, cw = s[order], np.cumsum(wc[order])
    need = (1 - float(alpha)) * (cw[-1] + wt)
    # the smallest i with cumulative weight >= need; a relative tolerance keeps equal weights exact
    idx = np.searchsorted(cw, need * (1 - 1e-12), side="left")
    out = np.full(len(wt), np.inf)
    ok = idx < len(s)
    out[ok] = s[idx[ok]]
    return out
