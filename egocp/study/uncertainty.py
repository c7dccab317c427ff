"""Intervals on the study's numbers: bootstrap resamples of each cell's frames.

A cell's frames are consecutive frames of a few videos, so their coverages are
autocorrelated. Two kinds of interval:

- **calibration and test resampled together** (:func:`recalibrated_cell`, the study's
  coverage intervals wherever the method's threshold can be recomputed from stored scores:
  standard and normalized split CP): every replicate resamples both parts (whole videos where
  a part has at least :data:`~egocp.conformal.resampled.MIN_UNITS`, else circular blocks
  within each video, the length chosen on the calibration part), recalibrates the threshold
  and refits the calibration edges of the strata
  (:func:`egocp.conformal.resampled.recalibrated_coverage_interval`); the replicates'
  standard deviation is the standard error the verdicts of :mod:`egocp.study.findings` test
  with;
- **the test frames resampled, the calibration fixed** (:func:`cell_resamples`,
  :class:`CellResamples`): circular blocks of :data:`BLOCK_FRAMES` video frames (fewer rows
  where a predictor ran on every n-th frame only) within each video. What is left on it needs
  it: statistics that do not depend on a threshold (rank correlations, the mean displacement of
  a score's top quartile), strata ranked on the test frames themselves (the paper's Q4), and
  methods whose regions the stored rows cannot recalibrate (online, weighted, conditional).
  One set of resamples per cell serves every statistic and every method of that cell, so the
  interval of a difference between two methods is the paired one.

- :func:`block_rows`: rows per block for a cell's frame spacing;
- :func:`recalibrated_cell`, :func:`cell_interval_columns`: one cell's calibration-and-test
  interval and its table columns;
- :func:`cell_resamples`: the resampled row indices of one cell;
- :func:`top_quartile_coverage`: the paper's Q4 (test-edged) of resampled rows;
- :func:`sigma_rank_table`: every sigma method's Spearman with the held-out scores
  (``results/adaptive_sigma_ranks.csv``);
- :class:`CellResamples`: one cell's resamples and stratifier quartiles, shared by its
  methods; its :meth:`~CellResamples.intervals` gives ``<metric>_lo`` and ``<metric>_hi`` of
  the coverage metrics of one method.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.conformal import quantile_bins
from egocp.conformal.intervals import (DEFAULT_RESAMPLES, block_bootstrap_indices, pearson_rows,
                                       percentile_interval, spearman_rows)
from egocp.study.methods import recommended_method
from egocp.study.protocol import guard_after

__all__ = ["BLOCK_FRAMES", "RESAMPLES", "LEVEL", "block_rows", "recalibrated_cell", "cell_interval_columns",
           "cell_resamples", "top_quartile_coverage",
           "interval_of", "sigma_rank_table", "CellResamples", "SIGMA_RANK_COLUMNS", "RANK_BASELINE",
           "RESPLITS", "block_resplits", "resplit_spread"]

#: Video frames per resampling block.
BLOCK_FRAMES = 100
#: Resamples per cell.
RESAMPLES = DEFAULT_RESAMPLES
#: Interval level.
LEVEL = 0.95

SIGMA_RANK_COLUMNS = ["split", "predictor", "k", "method", "spearman", "spearman_lo", "spearman_hi", "n",
                      "block_frames", "block_rows", "vs_baseline", "vs_baseline_lo", "vs_baseline_hi",
                      "spearman_cal", "best_causal", "vs_best_causal", "vs_best_causal_lo", "vs_best_causal_hi",
                      "spearman_displacement", "vs_baseline_se", "vs_best_causal_se"]


def block_rows(anchors, videos=None, block_frames: int = BLOCK_FRAMES) -> int:
    """Rows of a block of ``block_frames`` video frames: ``block_frames`` over the median
    spacing of consecutive anchors of a video (10 rows for a predictor run on every 10th
    frame), at least 1.

    Parameters
    ----------
    anchors : array_like of int, shape (N,)
        Anchor frame numbers, in time order within each video.
    videos : array_like, shape (N,), optional
        Video of each row.
    """
    a = np.asarray(anchors, dtype=np.int64)
    if len(a) < 2:
        return 1
    step = np.diff(a)
    if videos is not None:
        v = np.asarray(videos)
        step = step[v[1:] == v[:-1]]
    step = step[step > 0]
    spacing = float(np.median(step)) if len(step) else 1.0
    return max(1, int(round(block_frames / spacing)))


def recalibrated_cell(cal_scores, test_scores, alpha: float, *, cal_difficulty=None, test_difficulty=None,
                      cal_videos=None, test_videos=None, cal_sigma=None, test_sigma=None, block=None,
                      n_resamples: int = RESAMPLES, seed: int = 0, mondrian_strata: bool = False,
                      cal_bins=None, test_bins=None):
    """One cell's test coverage, overall and per calibration-edged quartile of a difficulty,
    with intervals that resample calibration and test together.

    Parameters
    ----------
    cal_scores, test_scores : array_like of float, shape (n_cal,) / (n_test,)
        The cell's scores, in time order within each video.
    alpha : float
    cal_difficulty, test_difficulty : array_like of float, optional
        The stratifier (the true camera displacement, a method's sigma): quartile edges from
        the calibration rows, refitted in every replicate.
    cal_videos, test_videos : array_like, optional
        Video of each row: the units of a part with at least
        :data:`~egocp.conformal.resampled.MIN_UNITS` videos, the series of its blocks otherwise.
    cal_sigma, test_sigma : array_like of float, optional
        Normalized CP's scale (both or neither); standard CP without.
    block : int, optional
        Rows per block; default chosen on the calibration part
        (:func:`~egocp.conformal.calibration_block.calibration_block_length`). Give the block of
        another result to pair two methods (:func:`~egocp.conformal.resampled.paired_difference`).
    n_resamples, seed
        The same seed on the same rows and block gives the same resamples.
    mondrian_strata : bool
        Mondrian CP: one threshold per calibration-edged quartile of the difficulty, its bins
        refitted with the edges in every replicate (the ``mondrian-displacement`` method).
    cal_bins, test_bins : array_like, optional
        Mondrian CP over fixed labels (a threshold per participant, say); both or neither.

    Returns
    -------
    egocp.conformal.resampled.RecalibratedCoverage
    """
    import warnings

    from egocp.conformal.resampled import recalibrated_coverage_interval

    with warnings.catch_warnings():        # a part too small for its threshold: inf, in the tables' notes
        warnings.simplefilter("ignore", UserWarning)
        return recalibrated_coverage_interval(
            cal_scores, test_scores, alpha, cal_sigma=cal_sigma, test_sigma=test_sigma,
            cal_difficulty=cal_difficulty, test_difficulty=test_difficulty, cal_groups=cal_videos,
            test_groups=test_videos, block=block, n_resamples=n_resamples, level=LEVEL, seed=seed,
            mondrian_strata=mondrian_strata, cal_bins=cal_bins, test_bins=test_bins)


def cell_interval_columns(res, strata=None) -> dict:
    """The table columns of a :func:`recalibrated_cell` result.

    Parameters
    ----------
    res : egocp.conformal.resampled.RecalibratedCoverage
    strata : dict of int to str, optional
        ``{quartile (1-4): column name}``, e.g. ``{4: "q4c_displacement"}``.

    Returns
    -------
    dict
        ``coverage_lo``, ``coverage_hi``, ``coverage_se``; per named stratum ``<name>``,
        ``<name>_lo``, ``<name>_hi``, ``<name>_se``; ``block`` (rows per block, where a part is
        resampled by blocks; NaN where both resample whole videos), ``capped`` (the
        calibration-chosen block reached its cap; NaN where the block was given),
        ``block_source`` (``"miss indicator"``, ``"score"`` or ``"given"``), ``cal_scheme`` and
        ``test_scheme`` (``"units"`` or ``"blocks"``).
    """
    o = res.overall
    out = {"coverage_lo": o.lo, "coverage_hi": o.hi, "coverage_se": o.se}
    for q, name in (strata or {}).items():
        st = res.strata[q - 1]
        out.update({name: st.estimate, f"{name}_lo": st.lo, f"{name}_hi": st.hi, f"{name}_se": st.se})
    block = res.cal.block if res.cal.block is not None else res.test.block
    choice = res.block_choice
    out.update({"block": float("nan") if block is None else int(block),
                "capped": float("nan") if choice is None else bool(choice.capped),
                "block_source": "given" if choice is None else choice.source,
                "cal_scheme": res.cal.scheme, "test_scheme": res.test.scheme})
    return out


def cell_resamples(anchors, videos, block_frames: int = BLOCK_FRAMES, n_resamples: int = RESAMPLES,
                   seed: int = 0) -> tuple[np.ndarray, int]:
    """Resampled row indices of one cell's test rows, and the rows per block.

    Returns
    -------
    idx : numpy.ndarray of int64, shape (n_resamples, N)
    rows : int
    """
    rows = block_rows(anchors, videos, block_frames)
    return block_bootstrap_indices(len(anchors), rows, n_resamples, groups=np.asarray(videos), seed=seed), rows


def top_quartile_coverage(covered: np.ndarray, strata: np.ndarray) -> np.ndarray:
    """Coverage of the top quartile of ``strata`` (ranked with ties in row order, as
    :func:`egocp.conformal.quantile_bins`), per row of resampled arrays.

    Parameters
    ----------
    covered : numpy.ndarray of bool, shape (R, N)
    strata : numpy.ndarray of float, shape (R, N)

    Returns
    -------
    numpy.ndarray of float, shape (R,)
    """
    covered, strata = np.atleast_2d(covered), np.atleast_2d(strata)
    n = strata.shape[-1]
    order = np.argsort(strata, axis=-1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.broadcast_to(np.arange(n), order.shape), axis=-1)
    top = (rank * 4) // n == 3
    return (covered & top).sum(axis=-1) / np.maximum(top.sum(axis=-1), 1)


def interval_of(replicates: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """The percentile interval of bootstrap replicates (NaN where none is finite):
    :func:`egocp.conformal.intervals.percentile_interval` at :data:`LEVEL`."""
    return percentile_interval(replicates, level)


#: The baseline every sigma's ranking is compared with (:class:`egocp.study.methods.SpeedCP`).
RANK_BASELINE = "speed"


def sigma_rank_table(regions: pd.DataFrame, score: str = "geodesic", block_frames: int = BLOCK_FRAMES,
                     n_resamples: int = RESAMPLES, seed: int = 0, baseline: str = RANK_BASELINE) -> pd.DataFrame:
    """Every sigma method's Spearman rank correlation with the held-out scores, per split,
    predictor and k, with its block-bootstrap interval and its paired difference from the
    untrained ``baseline``: a group-by over the stored regions.

    Parameters
    ----------
    regions : pandas.DataFrame
        ``results/regions.parquet``. Test rows are ranked; methods without a sigma (standard
        CP) have no row. Where the calibration rows are there too, ``spearman_cal`` is the
        same correlation on them (data no model was trained on and no test outcome: what a
        choice between methods may use).
    score : str
        The score kind whose cells are ranked.
    baseline : str
        The method the others are compared with.

    Returns
    -------
    pandas.DataFrame
        :data:`SIGMA_RANK_COLUMNS`: ``spearman`` of sigma with ``score_value`` on the test
        rows, ``spearman_lo``/``spearman_hi`` its 95% interval over ``n_resamples`` resamples
        of blocks of ``block_frames`` frames (``block_rows`` rows), every method of a cell on
        the same resamples; ``vs_baseline`` with ``vs_baseline_lo``/``vs_baseline_hi`` the
        paired difference ``spearman - spearman(baseline)`` (NaN where the method ranks other
        rows, as Stage 1's strided subset), ``vs_baseline_se`` its bootstrap standard error
        (the verdicts' input); ``spearman_cal`` on the calibration rows;
        ``best_causal`` the recommended method of the cell
        (:func:`egocp.study.methods.recommended_method`: the causal sigma with the highest
        ``spearman_cal``, chosen without a test outcome) and ``vs_best_causal`` (with its
        interval and ``vs_best_causal_se``) each method's paired difference from it; ``spearman_displacement`` sigma's
        rank correlation with the test frames' true camera displacement (does sigma grow with
        the speed of the head?).
    """
    keep = (regions["score"] == score) & regions["sigma"].notna()
    test = regions[keep & (regions["role"] == "test")]
    cal = regions[keep & (regions["role"] == "calibration")] if "role" in regions else regions.iloc[:0]
    cal_rho = {key: _rho(g) for key, g in cal.groupby(["split", "predictor", "k", "method"], sort=False)}
    out = []
    for (split, pred, k), cell in test.groupby(["split", "predictor", "k"], sort=False):
        resamples, reps, rows_of = {}, {}, {}
        for method, g in cell.groupby("method", sort=False):
            g = g.sort_values(["video", "anchor"], kind="stable")
            same = (len(g), g["anchor"].to_numpy().tobytes(), g["video"].to_numpy().astype(str).tobytes())
            if same not in resamples:
                resamples[same] = cell_resamples(g["anchor"].to_numpy(), g["video"].to_numpy(), block_frames,
                                                 n_resamples, seed)
            idx, rows = resamples[same]
            if len(g) > 1:
                if ("score", same) not in resamples:      # the scores' ranks: the same for every method
                    resamples[("score", same)] = resampled_ranks(g["score_value"].to_numpy(float), idx)
                reps[method] = pearson_rows(resampled_ranks(g["sigma"].to_numpy(float), idx),
                                             resamples[("score", same)])
            else:
                reps[method] = np.full(n_resamples, np.nan)
            rows_of[method] = same
            lo, hi = interval_of(reps[method])
            out.append({"split": split, "predictor": pred, "k": int(k), "method": method, "spearman": _rho(g),
                        "spearman_lo": lo, "spearman_hi": hi, "n": len(g), "block_frames": int(block_frames),
                        "block_rows": int(rows), "spearman_cal": cal_rho.get((split, pred, k, method), np.nan),
                        "spearman_displacement": _rho(g, "displacement") if "displacement" in g else np.nan})
        base = {r["method"]: r for r in out[-len(reps):]}
        best = recommended_method({m: r["spearman_cal"] for m, r in base.items()})
        for m, row in base.items():
            for prefix, ref in (("vs_baseline", baseline), ("vs_best_causal", best)):
                paired = ref in reps and rows_of[m] == rows_of[ref]
                row[prefix] = row["spearman"] - base[ref]["spearman"] if paired else np.nan
                diff = reps[m] - reps[ref] if paired else np.array([])
                row[f"{prefix}_lo"], row[f"{prefix}_hi"] = interval_of(diff)
                finite = diff[np.isfinite(diff)]
                row[f"{prefix}_se"] = float(finite.std(ddof=1)) if finite.size > 1 else np.nan
            row["best_causal"] = best or ""
    return pd.DataFrame(out, columns=SIGMA_RANK_COLUMNS)


def resampled_ranks(values, idx: np.ndarray) -> np.ndarray:
    """Average ranks (1-based, ties averaged, as ``scipy.stats.rankdata``) of each resample
    ``values[idx[r]]``, without sorting every resample: the values' distinct levels are
    counted per resample, and a value's rank is the count below its level plus the mean
    position within it.

    Parameters
    ----------
    values : array_like, shape (N,)
    idx : numpy.ndarray of int, shape (R, N)

    Returns
    -------
    numpy.ndarray of float, shape (R, N)
    """
    codes = np.unique(np.asarray(values), return_inverse=True)[1].reshape(-1)
    r, n = idx.shape
    levels = int(codes.max()) + 1 if codes.size else 0
    c = codes[idx]
    rows = np.arange(r)[:, None]
    counts = np.bincount((rows * levels + c).ravel(), minlength=r * levels).reshape(r, levels)
    below = np.cumsum(counts, axis=1) - counts
    return below[rows, c] + (counts[rows, c] + 1) / 2.0


def _rho(rows: pd.DataFrame, against: str = "score_value") -> float:
    """Spearman of ``sigma`` with ``against`` (NaN for fewer than two rows or a constant)."""
    if len(rows) < 2:
        return float("nan")
    return float(spearman_rows(rows["sigma"].to_numpy(float)[None, :], rows[against].to_numpy(float)[None, :])[0])


def _top_masks(strata: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Top-quartile membership of each resampled row, exactly as :func:`top_quartile_coverage`
    ranks them (ties in the resample's row order), without sorting every resample: each row's
    key is its value's rank among the distinct values times N plus its position, and the top
    quarter of keys is found by a partition."""
    n = idx.shape[-1]
    if n == 0:
        return np.zeros(idx.shape, dtype=bool)
    dense = np.unique(strata, return_inverse=True)[1].astype(np.int64).reshape(-1)
    key = dense[idx] * n + np.arange(n)
    first_top = -(-3 * n // 4)            # rows ranked ceil(3N/4) .. N-1 are the top quartile
    if first_top >= n:
        return np.zeros(idx.shape, dtype=bool)
    kth = np.partition(key, first_top, axis=-1)[:, first_top:first_top + 1]
    return key >= kth


def _resampled_medians(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``np.median(values[idx], axis=1)`` by partitioning integer rank keys instead of the
    floats (several times faster on long cells; infinite values sort last, as in numpy)."""
    n = idx.shape[-1]
    order = np.argsort(values, kind="stable")
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    key = rank[idx]
    mid = n // 2
    kths = [mid - 1, mid] if n % 2 == 0 else [mid]
    part = np.partition(key, kths, axis=-1)
    picked = values[order[part[:, kths]]]
    with np.errstate(invalid="ignore"):
        return picked.mean(axis=1)


class CellResamples:
    """The block-bootstrap resamples of one cell's test rows, shared by every method of the
    cell (so that their intervals come from the same resamples), with each stratifier's
    top-quartile membership per resample computed once.

    Parameters
    ----------
    anchors, videos : array_like, shape (N,)
        The test rows' anchor frames and videos, in time order within each video.
    strata : dict of str to array_like, shape (N,)
        Stratifiers of the test rows (``own``: the score; ``displacement``; ...).
    cal_edges : dict of str to float, optional
        Where given for a stratifier: the calibration frames' 75th percentile, for the
        calibration-edged top quartile (``q4c_<name>``).
    block_frames, n_resamples, seed
        As in :func:`cell_resamples`.
    """

    def __init__(self, anchors, videos, strata: dict, cal_edges: dict | None = None,
                 block_frames: int = BLOCK_FRAMES, n_resamples: int = RESAMPLES, seed: int = 0):
        self.idx, self.block_rows = cell_resamples(anchors, videos, block_frames, n_resamples, seed)
        self.block_frames = int(block_frames)
        self.n = len(np.asarray(anchors))
        self._strata = {name: np.asarray(v, dtype=float) for name, v in strata.items()}
        self._top = {name: _top_masks(v, self.idx) for name, v in self._strata.items()}
        self._above = {name: np.asarray(strata[name], dtype=float) > edge
                       for name, edge in (cal_edges or {}).items() if name in strata}

    def top(self, name: str) -> np.ndarray:
        """The top-quartile membership of stratifier ``name`` in each resample, shape (R, N):
        row ``r`` marks the resampled rows ``idx[r]`` that fall in resample ``r``'s own top
        quartile (ranked as :func:`egocp.conformal.quantile_bins` ranks them)."""
        return self._top[name]

    def top_means(self, name: str, values) -> np.ndarray:
        """Mean of ``values`` (shape (N,)) over each resample's top quartile of stratifier
        ``name``, shape (R,) (NaN where a resample's top quartile is empty)."""
        v = np.asarray(values, dtype=float)[self.idx]
        top = self._top[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(top, v, 0.0).sum(axis=1) / top.sum(axis=1)

    def replicates(self, covered) -> dict:
        """The resampled statistics behind :meth:`intervals` (without the radius):
        ``coverage``, ``q4_<name>`` and ``q4c_<name>``, each of shape (R,) (NaN where a
        resample has no frame in the stratum).

        Parameters
        ----------
        covered : array_like of bool, shape (N,)
        """
        c = np.asarray(covered, dtype=bool)
        if c.shape != (self.n,):
            raise ValueError(f"covered: expected shape ({self.n},), got {c.shape}")
        ci = c[self.idx]
        out = {"coverage": ci.mean(axis=1)}
        with np.errstate(invalid="ignore", divide="ignore"):
            for name, top in self._top.items():
                out[f"q4_{name}"] = (ci & top).sum(axis=1) / top.sum(axis=1)
            for name, above in self._above.items():
                ai = above[self.idx]
                out[f"q4c_{name}"] = (ci & ai).sum(axis=1) / ai.sum(axis=1)
        return out

    def differences(self, covered, reference) -> dict:
        """Paired differences of each statistic of :meth:`replicates` between two methods on
        these test rows (``covered`` minus ``reference``, the same resamples): the estimate as
        ``<stat>`` and its interval as ``<stat>_lo``/``<stat>_hi``.

        Parameters
        ----------
        covered, reference : array_like of bool, shape (N,)
        """
        a, b = self.replicates(covered), self.replicates(reference)
        ca, cb = np.asarray(covered, dtype=bool), np.asarray(reference, dtype=bool)
        point = {"coverage": float(ca.mean() - cb.mean())}
        for name, values in self._strata.items():
            top = quantile_bins(values) == 3
            point[f"q4_{name}"] = float(ca[top].mean() - cb[top].mean()) if top.any() else float("nan")
        for name, above in self._above.items():
            point[f"q4c_{name}"] = float(ca[above].mean() - cb[above].mean()) if above.any() else float("nan")
        out = {}
        for stat, diff in ((k, a[k] - b[k]) for k in a):
            out[stat] = point[stat]
            out[f"{stat}_lo"], out[f"{stat}_hi"] = interval_of(diff)
        return out

    def intervals(self, covered, radius=None) -> dict:
        """``coverage_lo/hi``, ``q4_<name>_lo/hi`` per stratifier (test-edged top quartile),
        ``q4c_<name>`` and ``q4c_<name>_lo/hi`` where a calibration edge was given, and
        ``radius_median_lo/hi`` where ``radius`` (shape (N,)) is given.

        Parameters
        ----------
        covered : array_like of bool, shape (N,)
        """
        c = np.asarray(covered, dtype=bool)
        out = {}
        for stat, reps in self.replicates(c).items():
            out[f"{stat}_lo"], out[f"{stat}_hi"] = interval_of(reps)
        for name, above in self._above.items():
            out[f"q4c_{name}"] = float(c[above].mean()) if above.any() else float("nan")
        if radius is not None:
            r = np.asarray(radius, dtype=float)
            if r.size and (r == r[0]).all():          # one threshold for every frame
                out["radius_median_lo"] = out["radius_median_hi"] = float(r[0])
            else:
                out["radius_median_lo"], out["radius_median_hi"] = interval_of(_resampled_medians(r, self.idx))
        return out


#: Repeated block resplits per within-participant cell.
RESPLITS = 200


def block_resplits(anchors, videos, k: int, block_frames: int = BLOCK_FRAMES, n_resplits: int = RESPLITS,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random halves of one participant's anchors made of whole blocks of video frames.

    Each resplit gives half of the blocks (``(video, anchor // block_frames)``, drawn at
    random) to calibration and the rest to test; where a block follows a block of the other
    role in the same video, its anchors up to ``k`` frames after the boundary are in neither
    half (the guard of the chronological split: no target frame of one half is an anchor of
    the other).

    Parameters
    ----------
    anchors, videos : array_like, shape (N,)
        Anchor frames and videos, in time order within each video.
    k : int
        Horizon in frames.
    block_frames, n_resplits, seed
        Block length in video frames, resplits, random seed.

    Returns
    -------
    cal, test : numpy.ndarray of bool, shape (n_resplits, N)
    """
    a = np.asarray(anchors, dtype=np.int64)
    v = np.asarray(videos)
    _, vid = np.unique(v, return_inverse=True)
    block_of = a // int(block_frames)
    keys = vid.astype(np.int64) * (int(block_of.max()) + 2 if len(a) else 1) + block_of
    blocks, row_block = np.unique(keys, return_inverse=True)
    rng = np.random.default_rng(seed)
    n_blocks = len(blocks)
    order = rng.random((int(n_resplits), n_blocks)).argsort(axis=1)
    is_cal_block = np.zeros((int(n_resplits), n_blocks), dtype=bool)
    np.put_along_axis(is_cal_block, order[:, : n_blocks // 2], True, axis=1)
    # the block before each block in time, within its video (-1 at a video's first block)
    block_video = blocks // (int(block_of.max()) + 2 if len(a) else 1)
    previous = np.r_[-1, np.arange(n_blocks - 1)]
    previous[np.r_[True, block_video[1:] != block_video[:-1]]] = -1
    role = is_cal_block[:, row_block]                                  # (R, N)
    prev_block = previous[row_block]
    has_prev = prev_block >= 0
    prev_role = np.where(has_prev, is_cal_block[:, np.maximum(prev_block, 0)], role)
    start = block_of * int(block_frames)            # a block's first frame: where its part begins
    guard = guard_after(a, start, k, where=has_prev & (prev_role != role))
    return role & ~guard, ~role & ~guard


def resplit_spread(scores, displacement, anchors, videos, k: int, alpha: float,
                   block_frames: int = BLOCK_FRAMES, n_resplits: int = RESPLITS, seed: int = 0,
                   level: float = LEVEL) -> dict:
    """The spread of one within-participant cell's coverage over repeated block resplits
    (:func:`block_resplits`): standard split CP calibrated on each resplit's calibration half.

    Parameters
    ----------
    scores, displacement : array_like, shape (N,)
        The cell's scores and true camera steps.
    anchors, videos : array_like, shape (N,)
    k : int
    alpha : float

    Returns
    -------
    dict
        ``coverage_resplit_mean``, ``coverage_resplit_lo``/``_hi`` (the ``(1 - level) / 2``
        and ``(1 + level) / 2`` percentiles over resplits), the same for
        ``q4c_displacement_resplit`` (test frames above the resplit's calibration 75th
        percentile of displacement), and ``n_resplits``.
    """
    from egocp.conformal import conformal_rank

    s = np.asarray(scores, dtype=float)
    d = np.asarray(displacement, dtype=float)
    cal, test = block_resplits(anchors, videos, k, block_frames, n_resplits, seed)
    n_cal = cal.sum(axis=1)
    # per resplit: the conformal rank of its calibration scores (inf where too few)
    cal_s = np.where(cal, s, np.inf)
    ranks = np.array([conformal_rank(int(n), alpha) if n else 1 for n in n_cal])
    sorted_s = np.sort(cal_s, axis=1)
    thr = np.where(ranks <= n_cal, sorted_s[np.arange(len(ranks)), np.minimum(ranks, s.size) - 1], np.inf)
    covered = s[None, :] <= thr[:, None]
    edge = np.array([np.quantile(d[c], 0.75) if c.any() else np.inf for c in cal])
    hard = test & (d[None, :] > edge[:, None])
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = (covered & test).sum(axis=1) / test.sum(axis=1)
        q4c = (covered & hard).sum(axis=1) / hard.sum(axis=1)
    lo, hi = (1 - level) / 2 * 100, (1 + level) / 2 * 100
    out = {"n_resplits": int(n_resplits)}
    for name, values in (("coverage_resplit", cov), ("q4c_displacement_resplit", q4c)):
        ok = values[np.isfinite(values)]
        out[f"{name}_mean"] = float(ok.mean()) if ok.size else float("nan")
        out[f"{name}_lo"], out[f"{name}_hi"] = ((float(np.percentile(ok, lo)), float(np.percentile(ok, hi)))
                                                if ok.size else (float("nan"), float("nan")))
    return out
