"""Intervals that respect autocorrelated frames: the block bootstrap.

Consecutive frames of a video share their motion, so a frame's coverage says much about its
neighbours'. A binomial interval on a coverage treats every frame as independent and comes
out several times too narrow. A block bootstrap (Kunsch 1989; here its circular form, Politis
and Romano 1992) resamples contiguous blocks of rows instead, which keeps the dependence
inside a block:

- :func:`block_bootstrap_indices`: the row indices of each resample, blocks drawn within each
  series (video) so that no block spans two;
- :func:`bootstrap_interval`: a percentile interval of any statistic of one or several
  aligned arrays, every array resampled with the same indices, so that the interval of a
  difference is the paired difference's;
- :func:`coverage_interval`, :func:`spearman_interval`, :func:`difference_interval`: the
  statistics the study needs;
- :func:`direction`: what an interval on a difference says ("higher", "lower", or "no
  difference"), the word a sentence about two methods is built from.

The calibration set is held fixed: these intervals describe how much a test set's outcome
would vary over other stretches of the same kind of video, not the calibration's own
randomness (which split CP's guarantee already averages over).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from egocp.geometry.validation import as_real_array, as_real_or_indicator, check_int

__all__ = ["BootstrapInterval", "block_bootstrap_indices", "bootstrap_interval", "coverage_interval",
           "spearman_interval", "spearman_rows", "pearson_rows", "percentile_interval", "difference_interval", "direction", "DEFAULT_BLOCK",
           "DEFAULT_RESAMPLES"]

#: Rows per block where none is given (100 frames of a video at every anchor).
DEFAULT_BLOCK = 100
#: Resamples where none is given.
DEFAULT_RESAMPLES = 200


class BootstrapInterval(NamedTuple):
    """A statistic with its block-bootstrap interval.

    Attributes
    ----------
    estimate : float
        The statistic of the rows as they are.
    lo, hi : float
        The ``(1 - level) / 2`` and ``(1 + level) / 2`` percentiles of the resampled statistic
        (NaN where fewer than two rows).
    se : float
        Standard deviation of the resampled statistic.
    block : int
        Rows per block (shorter in a series with fewer rows).
    n_resamples : int
    level : float
    n : int
        Rows.
    """

    estimate: float
    lo: float
    hi: float
    se: float
    block: int
    n_resamples: int
    level: float
    n: int

    def excludes(self, value: float) -> bool:
        """Whether ``value`` lies outside ``[lo, hi]``."""
        return bool(value < self.lo or value > self.hi)

    def text(self, digits: int = 3) -> str:
        """``"0.912 [0.884, 0.937]"``."""
        if not np.isfinite(self.lo):
            return f"{self.estimate:.{digits}f}"
        return f"{self.estimate:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


def _series_slices(n: int, groups) -> list[tuple[int, int]]:
    """(start, stop) of each run of equal labels, in order; one run without ``groups``."""
    if groups is None:
        return [(0, n)]
    g = np.asarray(groups)
    if g.shape != (n,):
        raise ValueError(f"groups: expected one label per row ({n}), got shape {g.shape}")
    if n == 0:
        return []
    change = np.flatnonzero(g[1:] != g[:-1]) + 1
    edges = np.concatenate([[0], change, [n]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def block_bootstrap_indices(n: int, block: int = DEFAULT_BLOCK, n_resamples: int = DEFAULT_RESAMPLES,
                            groups=None, seed=0) -> np.ndarray:
    """Row indices of circular block-bootstrap resamples.

    The circular block bootstrap (Politis and Romano 1992): each series (a run of equal
    ``groups`` labels, for example one video's rows in time order) of ``m`` rows is rebuilt
    from ``ceil(m / b)`` blocks of ``b = min(block, m)`` consecutive rows, read around the
    series as a circle, whose starts are drawn uniformly from its ``m`` rows, cut to ``m``
    rows; the series are concatenated, so every resample has ``n`` rows and each series keeps
    its length. On the circle every row is equally likely to be drawn, so the resampled mean
    is centred on the mean (the moving-block bootstrap under-draws the first and last
    ``b - 1`` rows of a series, which biases it where the rows drift along the video).

    Parameters
    ----------
    n : int
        Rows.
    block : int
        Rows per block (>= 1). 1 is the ordinary bootstrap.
    n_resamples : int
    groups : array_like, shape (n,), optional
        Series labels; rows of one series must be contiguous (a label that comes back later
        starts a new series).
    seed : int or numpy.random.Generator

    Returns
    -------
    numpy.ndarray of int64, shape (n_resamples, n)
    """
    n = check_int(n, "n", minimum=0)
    block = check_int(block, "block", minimum=1)
    n_resamples = check_int(n_resamples, "n_resamples", minimum=1)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    parts = []
    for a, b in _series_slices(n, groups):
        m = b - a
        size = min(block, m)
        count = -(-m // size)
        starts = rng.integers(0, m, size=(n_resamples, count))
        rows = ((starts[:, :, None] + np.arange(size)) % m).reshape(n_resamples, count * size)[:, :m]
        parts.append(rows + a)
    if not parts:
        return np.empty((n_resamples, 0), dtype=np.int64)
    return np.concatenate(parts, axis=1).astype(np.int64, copy=False)


def bootstrap_interval(statistic: Callable, *arrays, block: int = DEFAULT_BLOCK,
                       n_resamples: int = DEFAULT_RESAMPLES, level: float = 0.95, groups=None, seed=0,
                       vectorized: bool = False) -> BootstrapInterval:
    """A percentile block-bootstrap interval of ``statistic(*arrays)``.

    Every array is resampled with the same row indices (:func:`block_bootstrap_indices`), so
    a statistic of several arrays (a difference of two methods' coverages on the same frames)
    gets the interval of the paired quantity.

    Parameters
    ----------
    statistic : callable
        ``statistic(*arrays) -> float``; with ``vectorized=True`` it receives arrays of shape
        ``(n_resamples, n)`` and returns ``(n_resamples,)`` (and is also called on the rows as
        they are, as arrays of shape ``(1, n)``).
    *arrays : array_like, each shape (n,)
        Rows in time order within each series.
    block, n_resamples, groups, seed
        As in :func:`block_bootstrap_indices`.
    level : float
        Interval level in (0, 1).
    vectorized : bool

    Returns
    -------
    BootstrapInterval
    """
    if not arrays:
        raise ValueError("bootstrap_interval: give at least one array")
    data = [np.asarray(a) for a in arrays]
    n = len(data[0])
    for i, a in enumerate(data):
        if a.ndim != 1 or len(a) != n:
            raise ValueError(f"arrays[{i}]: expected shape ({n},), got {a.shape}")
    if not 0 < float(level) < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    if vectorized:
        estimate = float(np.asarray(statistic(*[a[None, :] for a in data]))[0]) if n else float("nan")
    else:
        estimate = float(statistic(*data)) if n else float("nan")
    if n < 2:
        return BootstrapInterval(estimate, float("nan"), float("nan"), float("nan"), int(block),
                                 int(n_resamples), float(level), n)
    idx = block_bootstrap_indices(n, block, n_resamples, groups, seed)
    if vectorized:
        reps = np.asarray(statistic(*[a[idx] for a in data]), dtype=float)
    else:
        reps = np.array([statistic(*[a[row] for a in data]) for row in idx], dtype=float)
    lo, hi = percentile_interval(reps, level)
    reps = reps[np.isfinite(reps)]
    se = float(reps.std(ddof=1)) if reps.size > 1 else (0.0 if reps.size else float("nan"))
    return BootstrapInterval(estimate, lo, hi, se, int(block), int(n_resamples), float(level), n)


def percentile_interval(replicates, level: float = 0.95) -> tuple[float, float]:
    """The ``(1 - level) / 2`` and ``(1 + level) / 2`` percentiles of bootstrap replicates,
    non-finite ones left out (NaN, NaN where none is finite)."""
    r = as_real_array(replicates, "replicates")
    r = r[np.isfinite(r)]
    if r.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.quantile(r, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def _as_bool(covered, name: str) -> np.ndarray:
    c = np.asarray(covered)
    if c.dtype != bool:
        if c.dtype.kind not in "iuf" or not np.isin(c, (0, 1)).all():
            raise ValueError(f"{name}: expected booleans (or 0/1)")
        c = c.astype(bool)
    return c


def _mean(c):
    return c.mean(axis=-1)


def coverage_interval(covered, **kwargs) -> BootstrapInterval:
    """The fraction of covered rows with its block-bootstrap interval.

    Parameters
    ----------
    covered : array_like of bool, shape (N,)
    **kwargs
        ``block``, ``n_resamples``, ``level``, ``groups``, ``seed`` of :func:`bootstrap_interval`.
    """
    return bootstrap_interval(_mean, _as_bool(covered, "covered").astype(float), vectorized=True, **kwargs)


def _rank_rows(x: np.ndarray) -> np.ndarray:
    from scipy.stats import rankdata

    return rankdata(x, axis=-1)


def pearson_rows(a, b) -> np.ndarray:
    """Pearson's correlation of each row of ``a`` with the same row of ``b``.

    Parameters
    ----------
    a, b : numpy.ndarray of float, shape (R, N)

    Returns
    -------
    numpy.ndarray of float, shape (R,)
        NaN for a row where either is constant.
    """
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    den = np.sqrt((a * a).sum(axis=-1) * (b * b).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (a * b).sum(axis=-1) / np.where(den > 0, den, 1.0), np.nan)


def spearman_rows(x, y) -> np.ndarray:
    """Spearman's rank correlation of each row of ``x`` with the same row of ``y``: Pearson's of
    their average ranks.

    Parameters
    ----------
    x, y : numpy.ndarray of float, shape (R, N)

    Returns
    -------
    numpy.ndarray of float, shape (R,)
        NaN for a row where either is constant.
    """
    return pearson_rows(_rank_rows(x), _rank_rows(y))


def spearman_interval(x, y, **kwargs) -> BootstrapInterval:
    """Spearman's rank correlation of ``x`` and ``y`` with its block-bootstrap interval
    (ties get average ranks; NaN where one of them is constant).

    Parameters
    ----------
    x, y : array_like of float, shape (N,)
    **kwargs
        As in :func:`coverage_interval`.
    """
    x, y = as_real_array(x, "x"), as_real_array(y, "y")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("spearman_interval: x and y must be finite")
    return bootstrap_interval(spearman_rows, x, y, vectorized=True, **kwargs)


def _mean_difference(a, b):
    return a.mean(axis=-1) - b.mean(axis=-1)


def difference_interval(a, b, **kwargs) -> BootstrapInterval:
    """``mean(a) - mean(b)`` over the same rows, with the paired block-bootstrap interval
    (both resampled with the same indices): for example two methods' coverage indicators of
    the same test frames.

    Parameters
    ----------
    a, b : array_like of float or bool, shape (N,)
    **kwargs
        As in :func:`coverage_interval`.
    """
    a, b = as_real_or_indicator(a, "a"), as_real_or_indicator(b, "b")   # coverage indicators are booleans
    return bootstrap_interval(_mean_difference, a, b, vectorized=True, **kwargs)


def direction(interval: BootstrapInterval, null: float = 0.0) -> str:
    """What an interval on a difference says: ``"higher"`` where it lies above ``null``,
    ``"lower"`` where below, ``"no difference"`` where it contains ``null`` (or is NaN)."""
    if not (np.isfinite(interval.lo) and np.isfinite(interval.hi)):
        return "no difference"
    if interval.lo > null:
        return "higher"
    if interval.hi < null:
        return "lower"
    return "no difference"
