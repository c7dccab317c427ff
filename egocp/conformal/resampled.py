"""Coverage intervals that resample the calibration part together with the test part.

A split-CP coverage varies for two reasons: which test frames were seen, and which calibration
frames set the threshold. :func:`egocp.conformal.intervals.coverage_interval` and
:func:`egocp.conformal.strata.conditional_coverage` hold the calibration fixed and describe the
first only, which is right for "how well does *this* threshold cover" and too narrow for "how
well does *the method* cover on this kind of video": for the latter a calibration stretch of
other frames would have given another threshold. :func:`recalibrated_coverage_interval` draws,
in every bootstrap replicate,

1. a resample of the calibration part (:func:`resample_part`): whole units (videos or
   participants, ``cal_groups``) drawn with replacement where the part holds at least
   :data:`MIN_UNITS` of them, circular blocks of consecutive rows within each series otherwise
   (:func:`~egocp.conformal.intervals.block_bootstrap_indices`);
2. a resample of the test part, independently, by the same rule;
3. the threshold recomputed on the resampled calibration scores exactly as
   :class:`~egocp.conformal.split.SplitCP` computes it (the ``k``-th smallest score with the
   exact rank :func:`~egocp.conformal.split.conformal_rank` of the resample's size: standard,
   normalized by ``sigma`` or Mondrian per bin; a bin absent from a resample has an infinite
   threshold, as a bin with too few scores has);
4. the stratum edges of a difficulty refitted on the resampled calibration part (the
   quantiles of :func:`~egocp.conformal.strata.calibration_edges`), and the test coverage
   recomputed overall and per calibration-edged stratum.

The percentile interval and the standard deviation of the replicates (the bootstrap standard
error that :mod:`egocp.conformal.verdicts` turns into p-values) come with the estimate of the
parts as they are. The block length is chosen on the calibration part unless given
(:func:`~egocp.conformal.calibration_block.calibration_block_length`); :func:`block_sensitivity`
recomputes the interval at fixed blocks for a table. Two results on the same rows with the
same ``seed`` and blocks share their resamples, so :func:`paired_difference` gives the interval
of one method minus another.

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from egocp.conformal.calibration_block import BlockLength, calibration_block_length
from egocp.conformal.intervals import DEFAULT_RESAMPLES, block_bootstrap_indices, percentile_interval
from egocp.conformal.split import SplitCP, conformal_rank
from egocp.conformal.strata import calibration_edges
from egocp.geometry.validation import as_scores, as_sigma, check_int, normalized_scores

__all__ = ["MIN_UNITS", "SENSITIVITY_BLOCKS", "PartResampling", "ResampledCoverage", "RecalibratedCoverage",
           "resample_part", "recalibrated_coverage_interval", "block_sensitivity", "paired_difference"]

#: Fewest units (videos, participants) of a part for whole units to be resampled.
MIN_UNITS = 8
#: Fixed block lengths (rows) of the sensitivity table.
SENSITIVITY_BLOCKS = (100, 300, 1000)
_CHUNK_CELLS = 4_000_000          # resampled rows held at once (replicates x rows)


class PartResampling(NamedTuple):
    """How one part (calibration or test) was resampled.

    Attributes
    ----------
    scheme : str
        ``"units"`` (whole groups drawn with replacement) or ``"blocks"`` (circular blocks
        within each series).
    block : int or None
        Rows per block (a series shorter than it is one block); None for ``"units"``.
    n_units : int
        Distinct ``groups`` labels of the part (1 without groups).
    n : int
        Rows of the part.
    """

    scheme: str
    block: int | None
    n_units: int
    n: int


class ResampledCoverage(NamedTuple):
    """A coverage with its calibration-and-test bootstrap interval.

    Attributes
    ----------
    estimate : float
        Coverage of the test rows under the threshold of the calibration part as they are (NaN
        where no test row).
    lo, hi : float
        Percentile interval of the replicates at the result's level (NaN where none is finite).
    se : float
        Standard deviation of the finite replicates: the bootstrap standard error.
    n : int
        Test rows counted (in the stratum).
    n_finite : int
        Replicates with a value (a stratum empty in a resample has none).
    """

    estimate: float
    lo: float
    hi: float
    se: float
    n: int
    n_finite: int

    def text(self, digits: int = 3) -> str:
        """``"0.912 [0.884, 0.937]"``."""
        if not math.isfinite(self.lo):
            return f"{self.estimate:.{digits}f}"
        return f"{self.estimate:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


@dataclass(frozen=True)
class RecalibratedCoverage:
    """Test coverage, overall and per calibration-edged stratum, with intervals that resample
    calibration and test (:func:`recalibrated_coverage_interval`).

    Attributes
    ----------
    overall : ResampledCoverage
    strata : tuple of ResampledCoverage
        One per stratum of the difficulty, easiest (Q1) first; empty without a difficulty.
    undefined : ResampledCoverage or None
        Test rows whose difficulty is NaN (stratum 0), where there are any.
    edges : numpy.ndarray of float, shape (n_strata - 1,) or None
        Interior edges fitted on the whole calibration part.
    mode : str
        ``"standard"``, ``"normalized"``, ``"mondrian"`` or ``"mondrian-normalized"``
        (SplitCP's ``mode_``).
    cal, test : PartResampling
    block_choice : BlockLength or None
        The calibration-chosen block where no block was given.
    n_resamples : int
    level : float
    seed : int or None
        The integer seed (None where a Generator was given).
    replicates : numpy.ndarray of float, shape (n_resamples,)
        Overall coverage of each replicate.
    stratum_replicates : numpy.ndarray of float, shape (n_resamples, n_strata)
        Per-stratum coverage of each replicate (NaN where a stratum is empty).
    """

    overall: ResampledCoverage
    strata: tuple
    undefined: ResampledCoverage | None
    edges: np.ndarray | None
    mode: str
    cal: PartResampling
    test: PartResampling
    block_choice: BlockLength | None
    n_resamples: int
    level: float
    seed: int | None
    replicates: np.ndarray
    stratum_replicates: np.ndarray

    @property
    def estimate(self) -> float:
        return self.overall.estimate

    @property
    def lo(self) -> float:
        return self.overall.lo

    @property
    def hi(self) -> float:
        return self.overall.hi

    @property
    def se(self) -> float:
        return self.overall.se

    def rows(self) -> list[dict]:
        """Tidy rows, one per statistic: ``stratum`` ("all", "Q1".., "undefined"), ``n``,
        ``estimate``, ``lo``, ``hi``, ``se``, and how each part was resampled (``cal_scheme``,
        ``cal_block``, ``test_scheme``, ``test_block``, ``block_capped``, ``block_source``)."""
        common = {"cal_scheme": self.cal.scheme, "cal_block": self.cal.block, "test_scheme": self.test.scheme,
                  "test_block": self.test.block,
                  "block_capped": None if self.block_choice is None else self.block_choice.capped,
                  "block_source": "given" if self.block_choice is None else self.block_choice.source,
                  "n_resamples": self.n_resamples, "level": self.level}
        named = [("all", self.overall)] + [(f"Q{i + 1}", s) for i, s in enumerate(self.strata)]
        if self.undefined is not None:
            named.append(("undefined", self.undefined))
        return [{"stratum": name, "n": s.n, "estimate": s.estimate, "lo": s.lo, "hi": s.hi, "se": s.se, **common}
                for name, s in named]


def resample_part(n: int, n_resamples: int, *, block: int, groups=None, min_units: int = MIN_UNITS, seed=0):
    """Row indices of the bootstrap resamples of one part.

    Parameters
    ----------
    n : int
        Rows of the part, in time order within each series.
    n_resamples : int
    block : int
        Rows per circular block (>= 1), used where the part is resampled by blocks.
    groups : array_like, shape (n,), optional
        Unit labels (video or participant). With at least ``min_units`` distinct labels, each
        resample draws that many units with replacement and takes all their rows (in their
        order; the resample's size varies); with fewer, blocks are drawn within each run of
        equal labels (:func:`~egocp.conformal.intervals.block_bootstrap_indices`).
    min_units : int
    seed : int or numpy.random.Generator

    Returns
    -------
    part : PartResampling
    rows : numpy.ndarray of int64, shape (n_resamples, n), or list of n_resamples such arrays
        An array for blocks; a list of arrays of varying length for units.
    """
    n = check_int(n, "n", minimum=1)
    n_resamples = check_int(n_resamples, "n_resamples", minimum=1)
    block = check_int(block, "block", minimum=1)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if groups is None:
        return PartResampling("blocks", block, 1, n), block_bootstrap_indices(n, block, n_resamples, seed=rng)
    g = np.asarray(groups)
    if g.shape != (n,):
        raise ValueError(f"groups: expected one label per row ({n}), got shape {g.shape}")
    labels, inverse = np.unique(g, return_inverse=True)
    if len(labels) >= check_int(min_units, "min_units", minimum=1):
        members = [np.flatnonzero(inverse == u) for u in range(len(labels))]
        drawn = rng.integers(0, len(labels), size=(n_resamples, len(labels)))
        rows = [np.concatenate([members[u] for u in row]).astype(np.int64) for row in drawn]
        return PartResampling("units", None, len(labels), n), rows
    return (PartResampling("blocks", block, len(labels), n),
            block_bootstrap_indices(n, block, n_resamples, groups=g, seed=rng))


def _row_quantiles(rows: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """``numpy.quantile`` (linear) of each row's finite values: (B, P); NaN for a row without any.
    The same interpolation as numpy's, so that the edges of a resample that repeats the
    calibration part equal :func:`~egocp.conformal.strata.calibration_edges`."""
    srt = np.sort(rows, axis=1)                                    # NaN last
    count = np.isfinite(srt).sum(axis=1)
    h = (np.maximum(count, 1) - 1)[:, None] * probs[None, :]
    lo = np.floor(h).astype(np.int64)
    hi = np.minimum(lo + 1, np.maximum(count, 1)[:, None] - 1)
    t = h - lo
    a, b = np.take_along_axis(srt, lo, axis=1), np.take_along_axis(srt, hi, axis=1)
    diff = b - a
    out = np.where(t >= 0.5, b - diff * (1 - t), a + diff * t)
    out[count == 0] = np.nan
    return out


def _strata_of(d: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Stratum (B, m) of each difficulty under its row's edges (B, k - 1): 1 + the edges below it
    (``searchsorted(edges, d, "left") + 1``), 0 where the difficulty is NaN."""
    s = 1 + (d[:, :, None] > edges[:, None, :]).sum(axis=-1)
    s[~np.isfinite(d)] = 0
    return s


def _thresholds(scores: np.ndarray, labels: np.ndarray | None, n_labels: int, alpha) -> np.ndarray:
    """SplitCP's threshold of each resampled calibration row: (B, n_labels), one column without
    labels; the ``k``-th smallest of the row's (bin's) scores with ``k = conformal_rank(size,
    alpha)``, inf where ``k`` exceeds the size (or the bin is absent)."""
    b, m = scores.shape
    if labels is None:
        k = conformal_rank(m, alpha)
        if k > m:
            return np.full((b, 1), np.inf)
        return np.partition(scores, k - 1, axis=1)[:, k - 1: k]
    out = np.full((b, n_labels), np.inf)
    for label in range(n_labels):
        member = labels == label
        count = member.sum(axis=1)
        if not count.any():
            continue
        rank = {int(c): conformal_rank(int(c), alpha) for c in np.unique(count[count > 0])}
        k = np.array([rank.get(int(c), m + 1) for c in count])
        ok = (count > 0) & (k <= count)
        if not ok.any():
            continue
        srt = np.sort(np.where(member, scores, np.inf), axis=1)
        q = np.take_along_axis(srt, np.clip(k - 1, 0, m - 1)[:, None], axis=1)[:, 0]
        out[ok, label] = q[ok]
    return out


def _stratum_summary(estimate: float, n: int, reps: np.ndarray, level: float) -> ResampledCoverage:
    lo, hi = percentile_interval(reps, level)
    finite = reps[np.isfinite(reps)]
    se = float(finite.std(ddof=1)) if finite.size > 1 else math.nan
    return ResampledCoverage(float(estimate), lo, hi, se, int(n), int(finite.size))


def _pair(a, b, name_a: str, name_b: str, n_a: int, n_b: int, check):
    if (a is None) != (b is None):
        missing = name_b if a is not None else name_a
        raise ValueError(f"{missing}: required where {name_a if a is not None else name_b} is given "
                         "(calibration and test are calibrated and evaluated alike)")
    if a is None:
        return None, None
    return check(a, n_a, name_a), check(b, n_b, name_b)


def _labels(x, n: int, name: str) -> np.ndarray:
    b = np.asarray(x)
    if b.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) to match the scores, got {b.shape}")
    return b


def _difficulty(x, n: int, name: str) -> np.ndarray:
    d = np.asarray(x, dtype=np.float64)
    if d.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) to match the scores, got {d.shape}")
    if np.isinf(d).any():
        raise ValueError(f"{name}: infinite difficulty at index {int(np.flatnonzero(np.isinf(d))[0])} (NaN marks undefined)")
    return d


def _blocks(block) -> tuple[int, int] | None:
    if block is None:
        return None
    if isinstance(block, (tuple, list)):
        if len(block) != 2:
            raise ValueError(f"block: expected one length or (calibration, test), got {block!r}")
        return check_int(block[0], "block", minimum=1), check_int(block[1], "block", minimum=1)
    b = check_int(block, "block", minimum=1)
    return b, b


def _batches(rows, r0: int, r1: int) -> list[tuple[int, np.ndarray]]:
    """(offset within the chunk, index matrix) of replicates r0..r1 of a part."""
    if isinstance(rows, np.ndarray):
        return [(0, rows[r0:r1])]
    return [(j - r0, rows[j][None, :]) for j in range(r0, r1)]


def recalibrated_coverage_interval(cal_scores, test_scores, alpha, *, cal_sigma=None, test_sigma=None,
                                   cal_bins=None, test_bins=None, cal_difficulty=None, test_difficulty=None,
                                   n_strata: int = 4, mondrian_strata: bool = False, block=None, cal_groups=None,
                                   test_groups=None, n_resamples: int = DEFAULT_RESAMPLES, level: float = 0.95,
                                   seed=0) -> RecalibratedCoverage:
    """Test coverage with a bootstrap interval that resamples calibration and test together.

    Parameters
    ----------
    cal_scores : array_like of float, shape (n_cal,)
        Calibration scores, in time order within each series.
    test_scores : array_like of float, shape (n_test,)
        Test scores, in time order within each series.
    alpha : float
        Miscoverage level of split CP.
    cal_sigma, test_sigma : array_like of float, shape (n_cal,) / (n_test,), optional
        Normalized CP: the rows' difficulty scale (> 0); both or neither.
    cal_bins, test_bins : array_like, shape (n_cal,) / (n_test,), optional
        Mondrian CP: bin labels; both or neither; every test label must occur in calibration.
    cal_difficulty, test_difficulty : array_like of float, shape (n_cal,) / (n_test,), optional
        A difficulty known before the outcome (NaN: undefined): the test coverage is also
        reported per stratum, the edges the calibration part's quantiles, refitted in every
        replicate on the resampled calibration rows.
    n_strata : int
        Strata of the difficulty (4: quartiles).
    mondrian_strata : bool
        Mondrian CP over the calibration-edged strata of the difficulty (stratum 0 for NaN),
        its bins refitted with the edges in every replicate; excludes ``cal_bins``.
    block : int or (int, int), optional
        Rows per circular block, one for both parts or ``(calibration, test)``; default the
        calibration-chosen length of
        :func:`~egocp.conformal.calibration_block.calibration_block_length`, for both parts.
        A part with at least :data:`MIN_UNITS` groups resamples whole units instead.
    cal_groups, test_groups : array_like, shape (n_cal,) / (n_test,), optional
        Unit labels (video or participant): see :func:`resample_part`.
    n_resamples : int
    level : float
        Interval level in (0, 1).
    seed : int or numpy.random.Generator
        The same integer seed on the same rows and blocks gives the same resamples (for
        :func:`paired_difference`).

    Returns
    -------
    RecalibratedCoverage

    Raises
    ------
    ValueError
        Naming the argument: lengths that differ, one of a calibration/test pair without the
        other, a test bin unseen in calibration, a calibration difficulty without any defined
        value, a bad level, block or count.
    """
    cal_s, test_s = as_scores(cal_scores, "cal_scores"), as_scores(test_scores, "test_scores")
    n_cal, n_test = len(cal_s), len(test_s)
    cp = SplitCP(alpha)
    cal_sig, test_sig = _pair(cal_sigma, test_sigma, "cal_sigma", "test_sigma", n_cal, n_test, as_sigma)
    cal_b, test_b = _pair(cal_bins, test_bins, "cal_bins", "test_bins", n_cal, n_test, _labels)
    cal_d, test_d = _pair(cal_difficulty, test_difficulty, "cal_difficulty", "test_difficulty", n_cal, n_test,
                          _difficulty)
    n_strata = check_int(n_strata, "n_strata", minimum=1)
    n_resamples = check_int(n_resamples, "n_resamples", minimum=2)
    if not 0 < float(level) < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    if mondrian_strata and (cal_d is None or cal_b is not None):
        raise ValueError("mondrian_strata: needs cal_difficulty and test_difficulty, and no cal_bins")
    blocks = _blocks(block)
    for g, n, name in ((cal_groups, n_cal, "cal_groups"), (test_groups, n_test, "test_groups")):
        if g is not None and np.asarray(g).shape != (n,):
            raise ValueError(f"{name}: expected one label per row ({n}), got shape {np.asarray(g).shape}")
    cal_c = cal_s if cal_sig is None else normalized_scores(cal_s, cal_sig, "cal_sigma")

    # the parts as they are
    edges, test_strata, cal_code, test_code, n_labels = None, None, None, None, 1
    if cal_d is not None:
        edges = calibration_edges(cal_d, n_strata)
        test_strata = _strata_of(test_d[None, :], edges[None, :])[0]
    if cal_b is not None:
        codes = np.unique(cal_b)
        unseen = ~np.isin(test_b, codes)
        if unseen.any():
            i = int(np.flatnonzero(unseen)[0])
            raise ValueError(f"test_bins: label {test_b[i]!r} at index {i} has no calibration row")
        cal_code, test_code, n_labels = np.searchsorted(codes, cal_b), np.searchsorted(codes, test_b), len(codes)
    if mondrian_strata:
        n_labels = n_strata + 1
        cal_code = _strata_of(cal_d[None, :], edges[None, :])[0]
        test_code = test_strata
    covered = _split_cp_covered(cp, cal_s, cal_sig, cal_code if cal_b is None else cal_b, test_s, test_sig,
                                test_code if test_b is None else test_b)

    choice = None
    if blocks is None:
        choice = calibration_block_length(cal_s, alpha, n_test, cal_sigma=cal_sig,
                                          cal_bins=None if cal_code is None else cal_code, groups=cal_groups)
        blocks = (choice.length, choice.length)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    cal_part, cal_rows = resample_part(n_cal, n_resamples, block=blocks[0], groups=cal_groups, seed=rng)
    test_part, test_rows = resample_part(n_test, n_resamples, block=blocks[1], groups=test_groups, seed=rng)

    overall = np.full(n_resamples, np.nan)
    per = np.full((n_resamples, n_strata + 1), np.nan)         # column 0: undefined
    probs = np.arange(1, n_strata) / n_strata
    chunk = max(1, _CHUNK_CELLS // max(n_cal, n_test))
    for r0 in range(0, n_resamples, chunk):
        r1 = min(n_resamples, r0 + chunk)
        thresholds = np.full((r1 - r0, n_labels), np.inf)
        cal_edges = np.full((r1 - r0, len(probs)), np.nan)
        for off, idx in _batches(cal_rows, r0, r1):
            sl = slice(off, off + len(idx))
            labels = None if cal_code is None else cal_code[idx]
            if cal_d is not None:
                cal_edges[sl] = _row_quantiles(cal_d[idx], probs)
                if mondrian_strata:
                    labels = _strata_of(cal_d[idx], cal_edges[sl])
            thresholds[sl] = _thresholds(cal_c[idx], labels, n_labels, alpha)
        for off, idx in _batches(test_rows, r0, r1):
            sl = slice(off, off + len(idx))
            strata = None if cal_d is None else _strata_of(test_d[idx], cal_edges[sl])
            labels = strata if mondrian_strata else (None if test_code is None else test_code[idx])
            cov = _covered(thresholds[sl], test_s[idx], labels, None if test_sig is None else test_sig[idx])
            overall[r0 + off: r0 + off + len(idx)] = cov.mean(axis=1)
            if strata is not None:
                bad = ~np.isfinite(cal_edges[sl]).all(axis=1)
                for s in range(n_strata + 1):
                    member = strata == s
                    count = member.sum(axis=1)
                    with np.errstate(invalid="ignore", divide="ignore"):
                        rep = np.where(count > 0, (member & cov).sum(axis=1) / np.maximum(count, 1), np.nan)
                    rep[bad] = np.nan
                    per[r0 + off: r0 + off + len(idx), s] = rep
                if mondrian_strata:
                    overall[r0 + off: r0 + off + len(idx)][bad] = np.nan

    lvl = float(level)
    strata_out, undefined = (), None
    if test_strata is not None:
        def one(s):
            m = test_strata == s
            return _stratum_summary(covered[m].mean() if m.any() else math.nan, int(m.sum()), per[:, s], lvl)

        strata_out = tuple(one(s) for s in range(1, n_strata + 1))
        undefined = one(0) if (test_strata == 0).any() else None
    return RecalibratedCoverage(
        overall=_stratum_summary(covered.mean(), n_test, overall, lvl), strata=strata_out, undefined=undefined,
        edges=edges, mode=cp.mode_, cal=cal_part, test=test_part, block_choice=choice, n_resamples=n_resamples,
        level=lvl, seed=None if isinstance(seed, np.random.Generator) else seed, replicates=overall,
        stratum_replicates=per[:, 1:] if test_strata is not None else np.empty((n_resamples, 0)))


def _split_cp_covered(cp: SplitCP, cal_s, cal_sig, cal_bins, test_s, test_sig, test_bins) -> np.ndarray:
    """The test rows' coverage under ``cp`` calibrated on the whole calibration part; a test
    stratum with no calibration row (``mondrian_strata`` only) has an infinite threshold."""
    cp.calibrate(cal_s, sigma=cal_sig, bins=cal_bins)
    if test_bins is None:
        return cp.covers(test_s, sigma=test_sig)
    covered = np.ones(len(test_s), dtype=bool)
    seen = np.isin(test_bins, list(cp.q_by_bin_))
    covered[seen] = cp.covers(test_s[seen], sigma=None if test_sig is None else test_sig[seen], bins=test_bins[seen])
    return covered


def _covered(thresholds: np.ndarray, scores: np.ndarray, labels, sigma) -> np.ndarray:
    """Whether each resampled test score lies in its region: (B, m) bool. ``thresholds`` (B, L)
    per replicate and bin; the radius ``q * sigma`` where normalized, as SplitCP's ``covers``."""
    base = thresholds[:, :1] if labels is None else np.take_along_axis(thresholds, labels, axis=1)
    if sigma is not None:
        with np.errstate(over="ignore", invalid="ignore"):
            base = base * sigma
    return scores <= base


def block_sensitivity(cal_scores, test_scores, alpha, blocks=SENSITIVITY_BLOCKS, **kwargs) -> list[dict]:
    """The interval of :func:`recalibrated_coverage_interval` at each fixed block, as tidy rows.

    Parameters
    ----------
    cal_scores, test_scores, alpha
        As in :func:`recalibrated_coverage_interval`.
    blocks : sequence of int
        Rows per block, used for both parts (100 / 300 / 1000 by default); a series shorter
        than a block is one block.
    **kwargs
        Any other argument of :func:`recalibrated_coverage_interval` except ``block``.

    Returns
    -------
    list of dict
        :meth:`RecalibratedCoverage.rows` of each block, with a ``block`` column first.
    """
    if "block" in kwargs:
        raise ValueError("block: give the fixed lengths as blocks=")
    out = []
    for b in blocks:
        b = check_int(b, "blocks", minimum=1)
        res = recalibrated_coverage_interval(cal_scores, test_scores, alpha, block=b, **kwargs)
        out.extend({"block": b, **row} for row in res.rows())
    return out


def paired_difference(a: RecalibratedCoverage, b: RecalibratedCoverage, stratum: int | None = None) -> ResampledCoverage:
    """``a - b`` with the interval of the paired difference: both computed on the same rows with
    the same integer seed and resampling, so that replicate ``r`` of each used the same rows.

    Parameters
    ----------
    a, b : RecalibratedCoverage
    stratum : int, optional
        1 (Q1) .. n_strata; default the overall coverage.

    Raises
    ------
    ValueError
        Naming ``b`` where the two were not resampled alike (other rows, seed, blocks or count).
    """
    if a.seed is None or a.seed != b.seed or a.cal != b.cal or a.test != b.test or a.n_resamples != b.n_resamples:
        raise ValueError("b: not resampled like a (same rows, integer seed, blocks and n_resamples needed)")
    if stratum is None:
        est, n, reps = a.overall.estimate - b.overall.estimate, a.overall.n, a.replicates - b.replicates
    else:
        i = check_int(stratum, "stratum", minimum=1) - 1
        if i >= len(a.strata) or len(a.strata) != len(b.strata):
            raise ValueError(f"stratum: {stratum} is not a stratum of both results")
        est = a.strata[i].estimate - b.strata[i].estimate
        n, reps = a.strata[i].n, a.stratum_replicates[:, i] - b.stratum_replicates[:, i]
    return _stratum_summary(est, n, reps, a.level)
