"""How long a bootstrap block must be, read from the calibration part alone.

A coverage interval that resamples blocks of frames is only as honest as its blocks are long:
the misses of a head-worn video come in runs, and blocks shorter than the runs make the
interval as narrow as a binomial one. :func:`calibration_block_length` chooses the length from
the calibration part, before any test outcome is seen:

1. **Leave-block-out misses.** The calibration rows, in time order, are cut into ``n_folds``
   contiguous folds (``numpy.array_split`` of ``0 .. n - 1``: the first ``n % n_folds`` folds one
   row longer). Each fold's rows are compared with the threshold that
   :class:`~egocp.conformal.split.SplitCP` calibrates on the *other* folds (standard,
   normalized by ``sigma`` or Mondrian over ``bins``, as the method calibrates): row ``i`` of
   fold ``j`` misses where ``score_i > radius_i``, ``radius_i`` its region under the threshold
   of the rows outside fold ``j``. A row's own score never sets its threshold, as a test row's
   never does; a Mondrian bin absent from the other folds has an infinite threshold (no miss).
2. **The series.** The 0/1 miss series of step 1 where it has at least ``min_misses`` misses;
   otherwise (too few misses for its autocorrelation to mean much) the calibration score as it
   is calibrated (``score / sigma`` where normalized).
3. **The lag.** The sample autocorrelation of that series, ``r(h) = sum_t d_t d_(t+h) /
   sum_t d_t^2`` with ``d`` the series minus its mean and the sum over pairs ``(t, t + h)`` of
   the same series (video: ``groups``); the block is the first lag ``h >= 1`` with
   ``r(h) < threshold`` (0.05).
4. **The cap.** At most a quarter of the shorter part, ``max(1, min(n_cal, n_test) // 4)``, so
   that every resample draws at least four blocks of each part; where no lag up to the cap has
   ``r(h) < threshold`` the block is the cap and ``capped`` is True.

:func:`leave_block_out_misses` is step 1 on its own. numpy only (the thresholds are SplitCP's).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from egocp.conformal.intervals import _series_slices
from egocp.conformal.split import SplitCP
from egocp.geometry.validation import (as_real_or_indicator, as_scores, as_sigma, check_int,
                                      normalized_scores)

__all__ = ["BlockLength", "calibration_block_length", "leave_block_out_misses", "autocorrelation",
           "MIN_MISSES", "ACF_THRESHOLD", "N_FOLDS"]

#: Fewest leave-block-out misses for the miss series to choose the block (else the score's).
MIN_MISSES = 20
#: The autocorrelation below which a lag no longer matters.
ACF_THRESHOLD = 0.05
#: Contiguous folds of the calibration part for the leave-block-out misses.
N_FOLDS = 10


class BlockLength(NamedTuple):
    """The block length chosen from the calibration part (:func:`calibration_block_length`).

    Attributes
    ----------
    length : int
        Rows per block, in ``[1, cap]``.
    capped : bool
        Whether the autocorrelation was still at or above the threshold at the cap.
    source : str
        ``"miss indicator"`` or ``"score"``: which series chose it.
    cap : int
        ``max(1, min(n_cal, n_test) // 4)``.
    n_misses : int
        Leave-block-out misses of the calibration rows.
    """

    length: int
    capped: bool
    source: str
    cap: int
    n_misses: int


def _check_bins(bins, n: int, name: str):
    if bins is None:
        return None
    b = np.asarray(bins)
    if b.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) to match the scores, got {b.shape}")
    return b


def leave_block_out_misses(cal_scores, alpha, *, cal_sigma=None, cal_bins=None, n_folds: int = N_FOLDS) -> np.ndarray:
    """Whether each calibration row misses the region calibrated on the other folds.

    Parameters
    ----------
    cal_scores : array_like of float, shape (n,)
        Calibration scores in time order (n >= 2).
    alpha : float
        Miscoverage level of the method.
    cal_sigma : array_like of float, shape (n,), optional
        Normalized CP: the rows' difficulty scale (> 0).
    cal_bins : array_like, shape (n,), optional
        Mondrian CP: the rows' bin labels.
    n_folds : int
        Contiguous folds (>= 2; fewer where there are fewer rows).

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where row ``i``'s score exceeds its radius under the threshold of the rows outside
        its fold.
    """
    s = as_scores(cal_scores, "cal_scores")
    n = len(s)
    if n < 2:
        raise ValueError(f"cal_scores: need at least 2 calibration rows, got {n}")
    sigma = None if cal_sigma is None else as_sigma(cal_sigma, n, "cal_sigma")
    bins = _check_bins(cal_bins, n, "cal_bins")
    folds = np.array_split(np.arange(n), min(check_int(n_folds, "n_folds", minimum=2), n))
    miss = np.zeros(n, dtype=bool)
    for fold in folds:
        rest = np.ones(n, dtype=bool)
        rest[fold] = False
        cp = SplitCP(alpha)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)          # a small bin or part: inf, no miss
            cp.calibrate(s[rest], sigma=None if sigma is None else sigma[rest],
                         bins=None if bins is None else bins[rest])
        rows = fold
        if bins is not None:
            known = np.isin(bins[fold], np.asarray(list(cp.q_by_bin_), dtype=bins.dtype))
            rows = fold[known]                                    # unknown bins: infinite threshold
        if len(rows):
            miss[rows] = ~cp.covers(s[rows], sigma=None if sigma is None else sigma[rows],
                                    bins=None if bins is None else bins[rows])
    return miss


def autocorrelation(x, max_lag: int, groups=None) -> np.ndarray:
    """Sample autocorrelation ``r(1) .. r(max_lag)`` over pairs within the same series.

    Parameters
    ----------
    x : array_like of float, shape (n,)
        The series in time order.
    max_lag : int
        Largest lag (>= 1).
    groups : array_like, shape (n,), optional
        Series labels (rows of one series contiguous); pairs across series are left out.

    Returns
    -------
    numpy.ndarray of float, shape (max_lag,)
        ``r(h) = sum d_t d_(t+h) / sum d_t^2`` over the pairs of one series, ``d`` the series
        minus its overall mean; 0 at lags no series is long enough for; NaN for a constant
        series.
    """
    v = as_real_or_indicator(x, "x").reshape(-1)
    max_lag = check_int(max_lag, "max_lag", minimum=1)
    d = v - v.mean() if v.size else v
    denom = float(np.sum(d * d))
    out = np.zeros(max_lag)
    if denom <= 0:
        return np.full(max_lag, np.nan)
    for a, b in _series_slices(len(d), groups):
        seg = d[a:b]
        m = len(seg)
        if m < 2:
            continue
        f = np.fft.rfft(seg, 2 * m)
        acov = np.fft.irfft(f * np.conj(f), 2 * m)[1: min(max_lag, m - 1) + 1]
        out[: len(acov)] += acov
    return out / denom


def calibration_block_length(cal_scores, alpha, n_test: int, *, cal_sigma=None, cal_bins=None, groups=None,
                             threshold: float = ACF_THRESHOLD, min_misses: int = MIN_MISSES,
                             n_folds: int = N_FOLDS) -> BlockLength:
    """The block length (rows) of a calibration-and-test bootstrap, chosen on calibration rows.

    The rule of the module docstring: the first lag at which the autocorrelation of the
    leave-block-out miss indicator (of the calibrated score where fewer than ``min_misses``
    misses) falls below ``threshold``, capped at a quarter of the shorter part.

    Parameters
    ----------
    cal_scores : array_like of float, shape (n_cal,)
        Calibration scores in time order.
    alpha : float
        Miscoverage level of the method.
    n_test : int
        Test rows (the other part, for the cap).
    cal_sigma, cal_bins : array_like, shape (n_cal,), optional
        As in :func:`leave_block_out_misses`.
    groups : array_like, shape (n_cal,), optional
        Series (video) labels of the calibration rows: lags never pair two series.
    threshold : float
        Autocorrelation below which a lag no longer matters (0.05).
    min_misses : int
        Fewest misses for the miss series to decide (20).
    n_folds : int
        Folds of the leave-block-out misses.

    Returns
    -------
    BlockLength
    """
    s = as_scores(cal_scores, "cal_scores")
    n = len(s)
    n_test = check_int(n_test, "n_test", minimum=1)
    min_misses = check_int(min_misses, "min_misses", minimum=0)
    if not 0 < float(threshold) < 1:
        raise ValueError(f"threshold: expected a number in (0, 1), got {threshold!r}")
    if groups is not None and np.asarray(groups).shape != (n,):
        raise ValueError(f"groups: expected one label per calibration row ({n}), got shape {np.asarray(groups).shape}")
    cap = max(1, min(n, n_test) // 4)
    miss = leave_block_out_misses(s, alpha, cal_sigma=cal_sigma, cal_bins=cal_bins, n_folds=n_folds)
    n_miss = int(miss.sum())
    if n_miss >= min_misses:
        series, source = miss.astype(float), "miss indicator"
    else:
        calibrated = s if cal_sigma is None else normalized_scores(s, as_sigma(cal_sigma, n, "cal_sigma"), "cal_sigma")
        series, source = calibrated, "score"
    if np.ptp(series) == 0:                              # nothing varies: nothing to keep together
        return BlockLength(1, False, source, cap, n_miss)
    r = autocorrelation(series, cap, groups)
    below = np.flatnonzero(r < float(threshold))
    if below.size == 0:
        return BlockLength(cap, True, source, cap, n_miss)
    return BlockLength(int(below[0]) + 1, False, source, cap, n_miss)
