"""Coverage by strata of a difficulty known before the outcome, with intervals in time.

A region that covers 90 % of the frames on average can cover 70 % of the hardest quarter:
the average hides it. :func:`conditional_coverage` reports the test coverage in bins of a
difficulty whose edges are fitted on the calibration frames alone (the quartiles of their
difficulty, by default), so that every stratum is fixed before any test outcome is seen; the
stratifier must itself be known before the outcome (a causal speed of the estimate,
:class:`egocp.difficulty.causal.CausalSpeed`, never the frame's own error, whose top quartile is
under-covered by construction).

Each stratum's coverage comes with a circular block-bootstrap interval: the test frames are
resampled in time order by blocks (:func:`egocp.conformal.intervals.block_bootstrap_indices`),
each frame keeping its stratum, so the interval of every stratum comes from the same resamples
and respects the dependence of neighbouring frames. The block length is the dependence length
of the miss series (:func:`egocp.conformal.block_length.automatic_block_length`) unless given.
The calibration is held fixed: the interval says how much the test frames' outcome varies, not
how much another calibration set would move the threshold.

Frames whose difficulty is undefined (NaN: no earlier pose) are counted in a stratum of their
own, never dropped.

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from egocp.conformal.block_length import automatic_block_length
from egocp.conformal.intervals import DEFAULT_RESAMPLES, block_bootstrap_indices, percentile_interval
from egocp.geometry.validation import as_real_array, check_int

__all__ = ["ConditionalCoverage", "StratumCoverage", "conditional_coverage", "calibration_edges", "coverage_table"]


@dataclass(frozen=True)
class StratumCoverage:
    """The coverage of one stratum.

    Attributes
    ----------
    stratum : int
        1 (easiest) to ``n_bins``; 0 for the frames without a difficulty.
    lo, hi : float
        The stratum's difficulty range: ``lo < d <= hi`` (-inf / inf at the ends; NaN for 0).
    n, n_covered : int
    coverage : float
        NaN where ``n`` is 0.
    interval : tuple of float
        The block-bootstrap percentile interval of ``coverage`` (NaN where under two frames).
    """

    stratum: int
    lo: float
    hi: float
    n: int
    n_covered: int
    coverage: float
    interval: tuple

    def to_json(self) -> dict:
        def num(x):
            return None if x is None or (isinstance(x, float) and math.isnan(x)) else (
                str(x) if isinstance(x, float) and math.isinf(x) else x)

        return {"stratum": self.stratum, "lo": num(self.lo), "hi": num(self.hi), "n": self.n,
                "n_covered": self.n_covered, "coverage": num(self.coverage),
                "interval": [num(self.interval[0]), num(self.interval[1])]}


@dataclass(frozen=True)
class ConditionalCoverage:
    """Test coverage per calibration-edged stratum of a difficulty (:func:`conditional_coverage`).

    Attributes
    ----------
    edges : numpy.ndarray, shape (n_bins - 1,)
        Interior edges, quantiles of the calibration frames' difficulty.
    strata : tuple of StratumCoverage
        One per bin, easiest first.
    undefined : StratumCoverage or None
        The test frames without a difficulty (stratum 0), where there are any.
    coverage : float
        Marginal test coverage (every frame).
    block, n_resamples : int
    level : float
    definition : dict
        What the difficulty is (:meth:`egocp.difficulty.causal.CausalSpeed.definition`).
    """

    edges: np.ndarray
    strata: tuple
    undefined: StratumCoverage | None
    coverage: float
    block: int
    n_resamples: int
    level: float
    definition: dict = field(default_factory=dict)

    @property
    def coverages(self) -> np.ndarray:
        """Coverage (n_bins,) per stratum, easiest first."""
        return np.array([s.coverage for s in self.strata])

    @property
    def worst(self) -> StratumCoverage:
        """The stratum with the lowest coverage (among those with frames)."""
        filled = [s for s in self.strata if s.n]
        return min(filled, key=lambda s: s.coverage)

    def to_json(self) -> dict:
        """The JSON summary's ``conditional_coverage`` block."""
        return {"difficulty": dict(self.definition), "edges_from": "calibration frames",
                "edges": [float(e) for e in self.edges], "coverage": self.coverage,
                "interval": {"method": "circular block bootstrap over the test frames in time order",
                             "block": self.block, "n_resamples": self.n_resamples, "level": self.level},
                "strata": [s.to_json() for s in self.strata],
                "undefined": None if self.undefined is None else self.undefined.to_json()}

    def table(self, label: str = "coverage", unit: str | None = None) -> list[str]:
        """Lines of a printed table: stratum, difficulty range, n, coverage and interval."""
        unit = unit or self.definition.get("unit", "")
        head = f"{'stratum':<8} {'difficulty (' + unit + ')':>24} {'n':>6} {label:>9} {'interval':>17}"
        lines = [head]
        for s in self.strata + ((self.undefined,) if self.undefined is not None else ()):
            rng = "undefined" if s.stratum == 0 else f"{_edge(s.lo)} .. {_edge(s.hi)}"
            cov = "-" if math.isnan(s.coverage) else f"{s.coverage:.3f}"
            iv = "-" if math.isnan(s.interval[0]) else f"[{s.interval[0]:.3f}, {s.interval[1]:.3f}]"
            name = "none" if s.stratum == 0 else f"Q{s.stratum}"
            lines.append(f"{name:<8} {rng:>24} {s.n:>6} {cov:>9} {iv:>17}")
        return lines


def coverage_table(reports) -> list[str]:
    """Lines of one table with a coverage column (and its interval) per region, side by side.

    Parameters
    ----------
    reports : mapping of str to ConditionalCoverage
        Region name to its report, all on the same test frames and edges (the first region's
        strata give the rows: quartile, difficulty range, n).

    Raises
    ------
    ValueError
        Naming ``reports`` where it is empty or its reports differ in edges or stratum sizes.
    """
    items = list(reports.items())
    if not items:
        raise ValueError("reports: no region to tabulate")
    first = items[0][1]
    for name, rep in items[1:]:
        if not np.array_equal(rep.edges, first.edges) or [s.n for s in rep.strata] != [s.n for s in first.strata]:
            raise ValueError(f"reports: region {name!r} is not on the same test frames and edges as {items[0][0]!r}")
    unit = first.definition.get("unit", "")
    width = 22
    head = f"{'quartile':<9} {'difficulty (' + unit + ')':>26} {'n':>6}" + "".join(
        f"  {name:>{width}}" for name, _ in items)
    lines = [head]
    rows = list(first.strata) + ([first.undefined] if first.undefined is not None else [])
    for i, s in enumerate(rows):
        rng = "undefined" if s.stratum == 0 else f"{_edge(s.lo)} .. {_edge(s.hi)}"
        name = "none" if s.stratum == 0 else f"Q{s.stratum}"
        cells = []
        for _, rep in items:
            r = rep.undefined if s.stratum == 0 else rep.strata[i]
            cells.append(_cell(r))
        lines.append(f"{name:<9} {rng:>26} {s.n:>6}" + "".join(f"  {c:>{width}}" for c in cells))
    lines.append(f"{'all':<9} {'':>26} {sum(s.n for s in rows):>6}" + "".join(
        f"  {rep.coverage:>{width}.3f}" for _, rep in items))
    return lines


def _cell(s) -> str:
    if s is None or math.isnan(s.coverage):
        return "-"
    if math.isnan(s.interval[0]):
        return f"{s.coverage:.3f}"
    return f"{s.coverage:.3f} [{s.interval[0]:.3f}, {s.interval[1]:.3f}]"


def _edge(x: float) -> str:
    return "-inf" if x == -math.inf else "inf" if x == math.inf else f"{x:.4g}"


def calibration_edges(cal_difficulty, n_bins: int = 4) -> np.ndarray:
    """Interior edges (n_bins - 1,): quantiles of the calibration frames' defined difficulties.

    Raises
    ------
    ValueError
        Naming ``cal_difficulty`` where no calibration frame has a difficulty.
    """
    n_bins = check_int(n_bins, "n_bins", minimum=1)
    d = as_real_array(cal_difficulty, "cal_difficulty").reshape(-1)
    d = d[np.isfinite(d)]
    if d.size == 0:
        raise ValueError("cal_difficulty: no calibration frame has a defined difficulty")
    return np.quantile(d, np.arange(1, n_bins) / n_bins)


def conditional_coverage(covered, difficulty, cal_difficulty=None, *, edges=None, n_bins: int = 4,
                         block: int | None = None, n_resamples: int = DEFAULT_RESAMPLES, level: float = 0.95,
                         seed=0, definition: dict | None = None) -> ConditionalCoverage:
    """Test coverage per calibration-edged stratum of a causal difficulty, with intervals.

    Parameters
    ----------
    covered : array_like of bool, shape (N,)
        Whether each test frame is covered, frames in time order.
    difficulty : array_like, shape (N,)
        The test frames' difficulty (NaN: undefined, counted apart).
    cal_difficulty : array_like, shape (M,), optional
        The calibration frames' difficulty, whose quantiles are the edges
        (:func:`calibration_edges`); or give ``edges``.
    edges : array_like, shape (n_bins - 1,), optional
        Interior edges fitted beforehand (sorted).
    n_bins : int
        Strata (4: quartiles) where the edges come from ``cal_difficulty``.
    block : int, optional
        Bootstrap block (test frames); default the dependence length of the miss series
        (:func:`~egocp.conformal.block_length.automatic_block_length`).
    n_resamples : int
    level : float
        Interval level in (0, 1).
    seed : int or numpy.random.Generator
    definition : dict, optional
        What the difficulty is, carried into :meth:`ConditionalCoverage.to_json`.

    Returns
    -------
    ConditionalCoverage

    Raises
    ------
    ValueError
        Naming the argument: lengths that differ, no test frame, neither or both of
        ``cal_difficulty`` and ``edges``, edges that are not sorted.
    """
    c = np.asarray(covered)
    if c.dtype != bool:
        if c.dtype.kind not in "iuf" or not np.isin(c, (0, 1)).all():
            raise ValueError("covered: expected booleans (or 0/1)")
        c = c.astype(bool)
    c = c.reshape(-1)
    d = as_real_array(difficulty, "difficulty").reshape(-1)
    if len(d) != len(c):
        raise ValueError(f"difficulty: {len(d)} values for {len(c)} test frames")
    if len(c) == 0:
        raise ValueError("covered: no test frame")
    if (cal_difficulty is None) == (edges is None):
        raise ValueError("cal_difficulty, edges: give exactly one (the edges come from the calibration frames)")
    e = calibration_edges(cal_difficulty, n_bins) if edges is None else as_real_array(edges, "edges").reshape(-1)
    if np.any(np.diff(e) < 0) or not np.all(np.isfinite(e)):
        raise ValueError("edges: must be finite and sorted")
    if not 0 < float(level) < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    n_resamples = check_int(n_resamples, "n_resamples", minimum=1)
    b = automatic_block_length((~c).astype(float)) if block is None else check_int(block, "block", minimum=1)
    defined = np.isfinite(d)
    stratum = np.zeros(len(c), dtype=np.int64)                      # 0: undefined
    stratum[defined] = np.searchsorted(e, d[defined], side="left") + 1
    k = len(e) + 1
    idx = block_bootstrap_indices(len(c), b, n_resamples, seed=seed) if len(c) >= 2 else None
    bounds = np.concatenate([[-math.inf], e, [math.inf]])

    def one(s: int) -> StratumCoverage:
        m = stratum == s
        n = int(m.sum())
        cov = float(c[m].mean()) if n else math.nan
        iv = (math.nan, math.nan)
        if idx is not None and n >= 2:
            mi = m[idx]
            counts = mi.sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                reps = np.where(counts > 0, (mi & c[idx]).sum(axis=1) / np.maximum(counts, 1), np.nan)
            iv = percentile_interval(reps, level)
        lo, hi = (bounds[s - 1], bounds[s]) if s else (math.nan, math.nan)
        return StratumCoverage(s, float(lo), float(hi), n, int(c[m].sum()), cov, iv)

    strata = tuple(one(s) for s in range(1, k + 1))
    undefined = one(0) if (~defined).any() else None
    return ConditionalCoverage(e, strata, undefined, float(c.mean()), int(b), int(n_resamples), float(level),
                               dict(definition or {}))
