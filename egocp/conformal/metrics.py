"""Coverage metrics and region sizes: what a calibrated region achieved and how big it is.

- :func:`coverage`: the share of covered frames;
- :func:`quantile_bins`, :func:`fit_bin_edges`, :func:`assign_bins`: quartiles (or any
  quantile bins) of a stratifier, with edges fitted on one set and applied to another;
- :func:`stratified_coverage`: coverage per bin of a stratifier (a pandas table; pandas is
  imported when it is called);
- :func:`q4_identity`: the paper's top-quartile coverage implied by a total coverage;
- :func:`region_size`: a score-space radius in degrees and translation units.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from egocp.geometry.scores import radius_to_extent
from egocp.geometry.validation import as_covered, as_real_array, as_scores, check_int, check_real

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["coverage", "quantile_bins", "fit_bin_edges", "assign_bins", "merge_empty_bins", "stratified_coverage", "q4_identity",
           "RegionSize", "region_size"]


def coverage(covered) -> float:
    """Fraction of frames covered.

    Parameters
    ----------
    covered : array_like of bool, shape (N,), N >= 1
    """
    return float(as_covered(covered).mean())


def quantile_bins(values, n_bins: int = 4, name: str = "strata") -> np.ndarray:
    """Equal-count bins by rank: 0 for the lowest ``1 / n_bins`` of values, ``n_bins - 1``
    for the top (the paper's "Q4" when ``n_bins = 4``).

    Ties are broken by frame order (stable sort), so bin sizes differ by at most one even
    when many values are equal (for example a still camera's zero displacement).

    Parameters
    ----------
    values : array_like, shape (N,)
    n_bins : int

    Returns
    -------
    numpy.ndarray of int, shape (N,)
    """
    v = as_scores(values, name)
    n_bins = check_int(n_bins, "n_bins", minimum=1)
    order = np.argsort(v, kind="stable")
    rank = np.empty(len(v), dtype=np.int64)
    rank[order] = np.arange(len(v))
    return (rank * int(n_bins)) // len(v)


def fit_bin_edges(values, n_bins: int = 4) -> np.ndarray:
    """Interior quantile edges (n_bins - 1,) of calibration values, for :func:`assign_bins`.

    Used for Mondrian CP: edges are fitted on the calibration stratifier only and then
    applied to test frames, so that bins are defined before any test outcome is seen.
    """
    v = as_scores(values, "values")
    n_bins = check_int(n_bins, "n_bins", minimum=1)
    return np.quantile(v, np.arange(1, n_bins) / n_bins)


def assign_bins(values, edges) -> np.ndarray:
    """Bin index (N,) in ``0 .. len(edges)`` of each value: ``i`` where ``edges[i-1] < v <= edges[i]``.

    ``edges`` (E,) must be finite and non-decreasing (equal edges, from tied calibration
    values, leave a bin empty); anything else is refused, naming the first bad edge.
    """
    v = as_scores(values, "values", allow_empty=True)
    e = as_real_array(edges, "edges")
    if e.ndim != 1:
        raise ValueError(f"edges: expected a 1-D array, got shape {e.shape}")
    bad = ~np.isfinite(e)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"edges: non-finite value {float(e[i])!r} at index {i}")
    down = np.flatnonzero(np.diff(e) < 0)
    if down.size:
        i = int(down[0]) + 1
        raise ValueError(f"edges: must be non-decreasing, got {float(e[i])!r} after {float(e[i - 1])!r} at index {i}")
    return np.searchsorted(e, v, side="left")


def merge_empty_bins(bins, present) -> np.ndarray:
    """Each bin index of ``bins`` (N,) moved to the nearest bin at or below it that calibration
    frames fill (``present``, sorted, non-empty), the lowest filled one where none lies below.

    Tied calibration values make equal edges (:func:`fit_bin_edges`), so a bin between them holds
    no calibration frame: a test frame there joins its neighbour below instead of getting an
    infinite threshold or being dropped.
    """
    b, p = np.asarray(bins), np.asarray(present)
    return p[np.clip(np.searchsorted(p, b, side="right") - 1, 0, None)]


def stratified_coverage(covered, strata, n_bins: int = 4) -> "pd.DataFrame":
    """Coverage within equal-count quantile bins of a stratifier.

    Parameters
    ----------
    covered : array_like of bool, shape (N,)
        Per-frame coverage indicators.
    strata : array_like, shape (N,)
        The stratifier: a frame's own score (the paper's Q4 metric, circular), a covariate
        known before the outcome (camera displacement) or a predicted difficulty.
    n_bins : int
        Number of quantile bins (4: quartiles).

    Returns
    -------
    pandas.DataFrame
        One row per bin with columns ``bin`` (1 = lowest, ``n_bins`` = top), ``n``,
        ``n_covered``, ``coverage``, ``lo``, ``hi`` (the stratifier's range in the bin).
    """
    n_bins = check_int(n_bins, "n_bins", minimum=1)
    c = as_covered(covered)
    v = as_scores(strata, "strata")
    if c.shape != v.shape:
        raise ValueError(f"mismatched lengths: covered={c.shape[0] if c.ndim else 0}, strata={len(v)}")
    b = quantile_bins(v, n_bins)
    rows = []
    for i in range(n_bins):
        m = b == i
        k = int(m.sum())
        rows.append({
            "bin": i + 1,
            "n": k,
            "n_covered": int(c[m].sum()),
            "coverage": float(c[m].mean()) if k else math.nan,
            "lo": float(v[m].min()) if k else math.nan,
            "hi": float(v[m].max()) if k else math.nan,
        })
    from egocp._extras import require

    return require("pandas", "study", "stratified_coverage").DataFrame(rows)


def q4_identity(c, top: float = 0.25):
    """Top-bin coverage forced by the marginal coverage when bins are the frames' own scores.

    Standard CP misses exactly the frames whose score exceeds one threshold, so all misses
    fall in the top ``top`` fraction by own score: its coverage is
    ``(c - (1 - top)) / top`` for ``c >= 1 - top`` (0.6 at ``c = 0.9`` with quartiles)
    and 0 below. The paper's Q4 metric for standard CP is therefore fixed by ``c`` alone.

    Parameters
    ----------
    c : float or array_like, shape (N,)
        Marginal test coverage.
    top : float
        Size of the top bin as a fraction (0.25 for Q4).
    """
    c = as_real_array(c, "c")
    bad = ~((c >= 0) & (c <= 1))
    if bad.any():
        raise ValueError(f"c: a coverage must lie in [0, 1], got {float(c[bad].ravel()[0])!r}")
    top = check_real(top, "top")
    if not 0 < top <= 1:
        raise ValueError(f"top: must lie in (0, 1], got {top!r}")
    out = np.clip((c - (1.0 - top)) / top, 0.0, 1.0)
    return float(out) if out.ndim == 0 else out


class RegionSize(NamedTuple):
    """Region extents: largest pure rotation (degrees) and pure translation (scene units)."""

    rotation_deg: np.ndarray
    translation: np.ndarray

    def __repr__(self) -> str:
        def show(v):
            a = np.asarray(v, dtype=float)
            return f"{float(a):.4g}" if a.ndim == 0 else np.array2string(a, precision=4, threshold=8)

        return f"RegionSize(rotation_deg={show(self.rotation_deg)}, translation={show(self.translation)})"


def region_size(radius, kind: str = "geodesic", w_rot: float = 1.0,
                w_trans: float = 1.0) -> RegionSize:
    """Turn score radii into what a person reads.

    Parameters
    ----------
    radius : float or array_like, shape (N,)
        Radii from :meth:`SplitCP.threshold` (score units).
    kind : {"geodesic", "chordal"}
        Score the radii refer to.
    w_rot, w_trans : float
        Score weights used for calibration.

    Returns
    -------
    RegionSize
        ``rotation_deg``: the largest rotation error (degrees, <= 180) a pose with an exact
        centre may have and still be inside; ``translation``: the largest centre error
        (scene units) with an exact rotation.
    """
    rot, trans = radius_to_extent(radius, kind, w_rot, w_trans)
    return RegionSize(rot, trans)
