"""Several split-CP methods on the same rows, calibration and test resampled together once.

:func:`egocp.conformal.resampled.recalibrated_coverage_interval` resamples one method's
calibration and test parts and recomputes its threshold in every replicate. A table that
compares many methods on the same frames (standard CP and every normalized or Mondrian
method of one cell) would draw the same resamples again for each method, refit the same
stratum edges and regroup the same test rows. :func:`recalibrated_methods` draws them once:

1. the calibration and test resamples (:func:`~egocp.conformal.resampled.resample_part`,
   whole units where a part has at least :data:`~egocp.conformal.resampled.MIN_UNITS`, blocks
   otherwise), with the generator, order of draws and block of a single call, so that each
   result equals :func:`~egocp.conformal.resampled.recalibrated_coverage_interval`'s on the
   same rows, ``seed`` and ``block``;
2. the stratum edges of the reported difficulty refitted on each resampled calibration part,
   and the test rows' strata under them, once for every method;
3. per method only: the threshold of each resampled calibration part (SplitCP's exact rank;
   per bin where the method is Mondrian, its bins the calibration-edged strata of its own
   difficulty, edges refitted in every replicate) and the resampled test rows' coverage.

Every method shares the resamples, so :func:`~egocp.conformal.resampled.paired_difference`
of any two results is the paired interval. The block is chosen once, on one method's
calibration part (:func:`~egocp.conformal.calibration_block.calibration_block_length`),
unless given. numpy only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from egocp.conformal.calibration_block import calibration_block_length
from egocp.conformal.intervals import DEFAULT_RESAMPLES
from egocp.conformal.resampled import (RecalibratedCoverage, _split_cp_covered, _strata_of, _stratum_summary,
                                       resample_part)
from egocp.conformal.split import SplitCP, conformal_rank
from egocp.conformal.metrics import merge_empty_bins
from egocp.conformal.strata import calibration_edges
from egocp.geometry.validation import as_scores, as_sigma, check_int, normalized_scores

__all__ = ["MethodRows", "recalibrated_methods"]


class MethodRows(NamedTuple):
    """One method's calibration and test rows for :func:`recalibrated_methods`.

    Attributes
    ----------
    cal_scores, test_scores : array_like of float, shape (n_cal,) / (n_test,)
        The scores the method's regions bound, in the rows' shared order.
    cal_sigma, test_sigma : array_like of float, optional
        Normalized CP's scale (> 0), both or neither.
    cal_bin_difficulty, test_bin_difficulty : array_like of float, optional
        Mondrian CP over the calibration-edged strata of this difficulty (NaN: stratum 0),
        the edges refitted on every resampled calibration part; both or neither.
    merge_empty_bins : bool
        Mondrian only: a test row whose stratum holds no calibration row (tied difficulties
        make equal edges, so a stratum between them is empty) takes the threshold of the
        nearest stratum below that holds some (of the lowest one where none lies below), in
        the point estimate and in every replicate; ``False``: its threshold is infinite.
    """

    cal_scores: object
    test_scores: object
    cal_sigma: object = None
    test_sigma: object = None
    cal_bin_difficulty: object = None
    test_bin_difficulty: object = None
    merge_empty_bins: bool = False


def _merged_down(labels: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Each stratum label >= 1 moved to the nearest label at or below it in ``present`` (sorted
    labels >= 1 that calibration rows hold), the lowest present one where none lies below; label
    0 (undefined difficulty) and every label where nothing is present stay."""
    if present.size == 0:
        return labels
    out = labels.copy()
    m = labels >= 1
    out[m] = merge_empty_bins(labels[m], present)
    return out


def _thresholds_merged_down(thr: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per replicate (rows of ``thr``, (B, L) thresholds per stratum with ``counts`` (B, L)
    calibration rows each), every stratum >= 1 without rows given the threshold of the nearest
    one below with rows (the lowest with rows where none lies below), as :func:`_merged_down`."""
    b, n_labels = thr.shape
    if n_labels <= 1:
        return thr
    j = np.arange(1, n_labels)
    present = counts[:, 1:] > 0
    below = np.maximum.accumulate(np.where(present, j, -1), axis=1)
    lowest = np.where(present.any(axis=1), np.argmax(present, axis=1) + 1, -1)
    idx = np.where(below >= 0, below, lowest[:, None])
    idx = np.where(idx < 0, j, idx)                       # nothing present: the threshold stays
    out = thr.copy()
    out[:, 1:] = np.take_along_axis(thr, idx, axis=1)
    return out


def _flat(rows, n_resamples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row index, replicate, replicate sizes) of a part's resamples, flattened: a (B, n)
    matrix of blocks or a list of B unit resamples of varying length alike."""
    if isinstance(rows, np.ndarray):
        sizes = np.full(n_resamples, rows.shape[1], dtype=np.int64)
        return rows.reshape(-1), np.repeat(np.arange(n_resamples), rows.shape[1]), sizes
    sizes = np.array([len(r) for r in rows], dtype=np.int64)
    return np.concatenate(rows), np.repeat(np.arange(n_resamples), sizes), sizes


def _sorted_by_replicate(values: np.ndarray, cidx: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The part's values of the flattened rows, sorted by (group, value), NaN last within a
    group: an integer sort of ``group * n + rank`` (the value's rank within the part)."""
    n = len(values)
    order = np.argsort(values, kind="stable")            # NaN last
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    keys = group.astype(np.int64) * n + rank[cidx]
    keys.sort()
    return values[order][keys % n]


def _flat_quantiles(values: np.ndarray, cidx: np.ndarray, rep: np.ndarray, n_resamples: int,
                    probs: np.ndarray) -> np.ndarray:
    """Each replicate's quantiles (B, P) of its finite values ``values[cidx]``, numpy's linear
    rule with the arithmetic of :func:`egocp.conformal.resampled._row_quantiles`; NaN without any."""
    srt = _sorted_by_replicate(values, cidx, rep)
    sizes = np.bincount(rep, minlength=n_resamples)
    count = np.bincount(rep[np.isfinite(values[cidx])], minlength=n_resamples)
    start = np.cumsum(sizes) - sizes
    h = (np.maximum(count, 1) - 1)[:, None] * probs[None, :]
    lo = np.floor(h).astype(np.int64)
    hi = np.minimum(lo + 1, np.maximum(count, 1)[:, None] - 1)
    t = h - lo
    top = max(len(srt) - 1, 0)
    a, b = srt[np.minimum(start[:, None] + lo, top)], srt[np.minimum(start[:, None] + hi, top)]
    diff = b - a
    out = np.where(t >= 0.5, b - diff * (1 - t), a + diff * t)
    out[count == 0] = np.nan
    return out


def _flat_strata(values: np.ndarray, rep: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Stratum of each flattened row under its replicate's edges (as ``_strata_of``)."""
    s = np.ones(len(values), dtype=np.int64)
    for j in range(edges.shape[1]):
        s += values > edges[rep, j]
    s[~np.isfinite(values)] = 0
    return s


def _ranks(counts: np.ndarray, alpha) -> np.ndarray:
    """SplitCP's rank of each count (count + 1 where zero: no threshold)."""
    out = counts + 1
    for c in np.unique(counts[counts > 0]):
        out[counts == c] = conformal_rank(int(c), alpha)
    return out


def _flat_thresholds(values, cidx, rep, sizes, labels, n_labels: int, alpha, matrix: bool) -> np.ndarray:
    """Threshold (B, n_labels) of each resampled calibration part (rows ``cidx`` of the part's
    calibrated scores ``values``): the k-th smallest of the replicate's (bin's) scores, inf
    where the bin is absent or too small."""
    b = len(sizes)
    if labels is None and matrix:                      # equal sizes: one partition per row
        n = int(sizes[0])
        k = conformal_rank(n, alpha)
        if k > n:
            return np.full((b, 1), np.inf)
        return np.partition(values[cidx].reshape(b, n), k - 1, axis=1)[:, k - 1: k]
    group = rep if labels is None else rep * n_labels + labels
    srt = _sorted_by_replicate(values, cidx, group)
    counts = np.bincount(group, minlength=b * n_labels)
    start = np.cumsum(counts) - counts
    k = _ranks(counts, alpha)
    ok = k <= counts
    out = np.full(b * n_labels, np.inf)
    out[ok] = srt[start[ok] + k[ok] - 1]
    return out.reshape(b, n_labels)


def _check_method(name: str, m: MethodRows, n_cal: int, n_test: int):
    cal_s, test_s = as_scores(m.cal_scores, f"{name}.cal_scores"), as_scores(m.test_scores, f"{name}.test_scores")
    if len(cal_s) != n_cal or len(test_s) != n_test:
        raise ValueError(f"{name}: expected {n_cal} calibration and {n_test} test scores, got "
                         f"{len(cal_s)} and {len(test_s)}")
    pairs = []
    for a, b, what in ((m.cal_sigma, m.test_sigma, "sigma"), (m.cal_bin_difficulty, m.test_bin_difficulty,
                                                               "bin_difficulty")):
        if (a is None) != (b is None):
            raise ValueError(f"{name}: cal_{what} and test_{what} go together")
        pairs.append((a, b))
    (cs, ts), (cb, tb) = pairs
    if cs is not None:
        cs, ts = as_sigma(cs, n_cal, f"{name}.cal_sigma"), as_sigma(ts, n_test, f"{name}.test_sigma")
    if cb is not None:
        cb, tb = np.asarray(cb, dtype=np.float64), np.asarray(tb, dtype=np.float64)
        if cb.shape != (n_cal,) or tb.shape != (n_test,):
            raise ValueError(f"{name}: bin difficulties of shape ({n_cal},) and ({n_test},) expected")
    return cal_s, test_s, cs, ts, cb, tb


def recalibrated_methods(methods: dict, alpha, *, cal_difficulty, test_difficulty, n_strata: int = 4, block=None,
                         block_from: str | None = None, cal_groups=None, test_groups=None,
                         n_resamples: int = DEFAULT_RESAMPLES, level: float = 0.95, seed: int = 0) -> dict:
    """Every method's test coverage, overall and per calibration-edged stratum, with intervals
    that resample calibration and test together, all methods on the same resamples.

    Parameters
    ----------
    methods : dict of str to MethodRows
        The methods, on the same calibration rows and the same test rows (in time order within
        each series).
    alpha : float
        Miscoverage level.
    cal_difficulty, test_difficulty : array_like of float, shape (n_cal,) / (n_test,)
        The reported strata's difficulty (NaN: undefined), edges from the calibration part's
        quantiles, refitted in every replicate.
    n_strata : int
    block : int, optional
        Rows per block of both parts; default chosen on the calibration part of ``block_from``
        (:func:`~egocp.conformal.calibration_block.calibration_block_length`), and stored as
        every result's ``block_choice``.
    block_from : str, optional
        The method whose calibration part chooses the block (default the first).
    cal_groups, test_groups : array_like, optional
        Unit (video) labels of the rows: see :func:`~egocp.conformal.resampled.resample_part`.
    n_resamples : int
    level : float
    seed : int
        The integer seed: every result equals
        :func:`~egocp.conformal.resampled.recalibrated_coverage_interval` on the same rows,
        seed and block.

    Returns
    -------
    dict of str to RecalibratedCoverage
        In the order of ``methods``.

    Raises
    ------
    ValueError
        Naming the method or argument: rows of another length, a sigma without its pair, a
        calibration difficulty with no defined value, an unknown ``block_from``.
    """
    if not methods:
        return {}
    names = list(methods)
    first = methods[names[0]]
    n_cal, n_test = len(np.asarray(first.cal_scores)), len(np.asarray(first.test_scores))
    checked = {name: _check_method(name, methods[name], n_cal, n_test) for name in names}
    cal_d, test_d = np.asarray(cal_difficulty, dtype=np.float64), np.asarray(test_difficulty, dtype=np.float64)
    if cal_d.shape != (n_cal,) or test_d.shape != (n_test,):
        raise ValueError(f"cal_difficulty, test_difficulty: expected shapes ({n_cal},) and ({n_test},)")
    n_strata = check_int(n_strata, "n_strata", minimum=1)
    n_resamples = check_int(n_resamples, "n_resamples", minimum=2)
    seed = check_int(seed, "seed", minimum=0)
    lvl = float(level)
    if not 0 < lvl < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    probs = np.arange(1, n_strata) / n_strata
    edges = calibration_edges(cal_d, n_strata)
    test_strata = _strata_of(test_d[None, :], edges[None, :])[0]

    choice = None
    if block is None:
        source = names[0] if block_from is None else block_from
        if source not in checked:
            raise ValueError(f"block_from: {source!r} is not one of the methods")
        cal_s, _, cs, _, cb, _ = checked[source]
        codes = None if cb is None else _strata_of(cb[None, :], calibration_edges(cb, n_strata)[None, :])[0]
        choice = calibration_block_length(cal_s, alpha, n_test, cal_sigma=cs, cal_bins=codes, groups=cal_groups)
        block = choice.length
    block = check_int(block, "block", minimum=1)
    rng = np.random.default_rng(seed)
    cal_part, cal_rows = resample_part(n_cal, n_resamples, block=block, groups=cal_groups, seed=rng)
    test_part, test_rows = resample_part(n_test, n_resamples, block=block, groups=test_groups, seed=rng)
    cidx, crep, csize = _flat(cal_rows, n_resamples)
    tidx, trep, tsize = _flat(test_rows, n_resamples)
    matrix = isinstance(cal_rows, np.ndarray)

    # shared by every method: the reported strata under each replicate's refitted edges
    cal_edges = _flat_quantiles(cal_d, cidx, crep, n_resamples, probs)
    bad = ~np.isfinite(cal_edges).all(axis=1)
    tstr = _flat_strata(test_d[tidx], trep, cal_edges)
    cells = trep * (n_strata + 1) + tstr
    # the test rows in (replicate, stratum) order: a cell's coverage is a difference of a cumsum
    by_cell = np.argsort(cells, kind="stable")
    cells, tidx, trep = cells[by_cell], tidx[by_cell], trep[by_cell]
    counted = np.bincount(cells, minlength=n_resamples * (n_strata + 1))
    ends = np.cumsum(counted) - 1
    in_stratum = counted.reshape(n_resamples, n_strata + 1)
    bin_cache, scores_of = {}, {}             # methods on the same scores share their gathered rows

    out = {}
    for name in names:
        cal_s, test_s, cs, ts, cb, tb = checked[name]
        cal_c = cal_s if cs is None else normalized_scores(cal_s, cs, f"{name}.cal_sigma")
        n_labels, cal_code, test_code, labels, tlabels, bin_bad = 1, None, None, None, None, None
        if cb is not None:
            n_labels = n_strata + 1
            key = (cb.tobytes(), tb.tobytes())
            if key not in bin_cache:
                own_edges = calibration_edges(cb, n_strata)
                rep_edges = _flat_quantiles(cb, cidx, crep, n_resamples, probs)
                bin_cache[key] = (_strata_of(cb[None, :], own_edges[None, :])[0],
                                  _strata_of(tb[None, :], own_edges[None, :])[0],
                                  _flat_strata(cb[cidx], crep, rep_edges),
                                  trep * n_labels + _flat_strata(tb[tidx], trep, rep_edges),
                                  ~np.isfinite(rep_edges).all(axis=1))
            cal_code, test_code, labels, tlabels, bin_bad = bin_cache[key]
        merge = cb is not None and bool(methods[name].merge_empty_bins)
        if merge:
            test_code = _merged_down(test_code, np.unique(cal_code[cal_code >= 1]))
        cp = SplitCP(alpha)
        covered = _split_cp_covered(cp, cal_s, cs, cal_code, test_s, ts, test_code)
        thr = _flat_thresholds(cal_c, cidx, crep, csize, labels, n_labels, alpha, matrix)
        if merge:
            counts = np.bincount(crep * n_labels + labels, minlength=n_resamples * n_labels)
            thr = _thresholds_merged_down(thr, counts.reshape(n_resamples, n_labels))
        base = thr[:, 0][trep] if tlabels is None else thr.reshape(-1)[tlabels]
        if ts is not None:
            with np.errstate(over="ignore", invalid="ignore"):
                base = base * ts[tidx]
        key = test_s.tobytes()
        if key not in scores_of:
            scores_of[key] = test_s[tidx]
        cov = scores_of[key] <= base
        running = np.r_[0, np.cumsum(cov, dtype=np.int64)]
        hits = (running[ends + 1] - running[ends + 1 - counted]).reshape(in_stratum.shape)
        overall = hits.sum(axis=1) / tsize
        with np.errstate(invalid="ignore", divide="ignore"):
            per = np.where(in_stratum > 0, hits / np.maximum(in_stratum, 1), np.nan)
        per[bad] = np.nan
        if bin_bad is not None:
            overall[bin_bad] = np.nan

        def one(s):
            m = test_strata == s
            return _stratum_summary(covered[m].mean() if m.any() else math.nan, int(m.sum()), per[:, s], lvl)

        undefined = one(0) if (test_strata == 0).any() else None
        out[name] = RecalibratedCoverage(
            overall=_stratum_summary(covered.mean(), n_test, overall, lvl),
            strata=tuple(one(s) for s in range(1, n_strata + 1)), undefined=undefined, edges=edges, mode=cp.mode_,
            cal=cal_part, test=test_part, block_choice=choice, n_resamples=n_resamples, level=lvl, seed=seed,
            replicates=overall, stratum_replicates=per[:, 1:])
    return out
