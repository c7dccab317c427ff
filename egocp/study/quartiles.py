"""Coverage per quartile of a stratifier, the quartile edges from the test or the calibration frames.

:func:`quartile_coverage` is the one quartile-coverage function of the study: the coverage of
each quartile of a column (the own score, the displacement, a sigma), per group of rows, with
the edges from the test frames themselves (the paper's Q4: ranks with ties in row order) or
from the calibration frames (known before any test outcome). :func:`quartile_bins` is its
binning, which :func:`sigma_quartile_table` shares.

A sigma earns its name where the frames it calls hard get regions wide enough: coverage of the
test frames within each quartile of the method's own sigma should stay near ``1 - alpha``,
where one threshold (standard CP) under-covers the top quartile and over-covers the bottom.
The quartile edges come from the sigma the method gave its calibration frames (known before
any test outcome), so a test quartile may hold more or fewer than a quarter of the frames.

:func:`sigma_quartile_table` is a group-by over stored regions (``results/regions.parquet``
or :func:`egocp.study.real_sigma.real_regions`): per cell (split, predictor, k) and sigma
method, the method's coverage and the reference's (standard CP's) on the same frames, in each
quartile and over all test frames, with intervals that resample calibration and test
together (:func:`egocp.study.uncertainty.recalibrated_cell`: both methods recalibrated and the
sigma quartiles' edges refitted in every replicate, on the same resamples, so that the
difference from the reference is paired).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.conformal import assign_bins, fit_bin_edges, quantile_bins
from egocp.study.protocol import ALPHA
from egocp.study.uncertainty import RESAMPLES

__all__ = ["QUARTILE_COLUMNS", "QUARTILE_LABELS", "EDGES", "quartile_bins", "quartile_coverage", "sigma_quartile_table",
           "quartile_replicates"]

#: Where quartile edges may come from.
EDGES = ("test", "calibration")

#: Quartile labels, lowest sigma first, and the row over every test frame.
QUARTILE_LABELS = ("Q1", "Q2", "Q3", "Q4", "all")

#: Columns of :func:`sigma_quartile_table`.
QUARTILE_COLUMNS = ["split", "predictor", "k", "stratifier", "method", "quartile", "n", "coverage", "coverage_lo",
                    "coverage_hi", "vs_reference", "vs_reference_lo", "vs_reference_hi", "sigma_from", "sigma_to",
                    "coverage_se", "vs_reference_se", "block", "capped", "block_source", "cal_scheme", "test_scheme"]


def quartile_bins(values, calibration=None, n_bins: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The quartile of each value, with edges from the values themselves or from calibration values.

    Parameters
    ----------
    values : array_like of float, shape (N,)
        The stratifier of the frames to bin (test frames).
    calibration : array_like of float, shape (M,), optional
        The same stratifier on the calibration frames: the edges are their quartiles
        (:func:`egocp.conformal.fit_bin_edges`), so a bin may hold more or fewer than a quarter
        of ``values``. None: the edges are the values' own ranks, ties in row order
        (:func:`egocp.conformal.quantile_bins`: every bin a quarter).
    n_bins : int

    Returns
    -------
    bins : numpy.ndarray of int, shape (N,)
        ``0 .. n_bins - 1``.
    bounds : numpy.ndarray of float, shape (n_bins + 1,)
        The edges with ``-inf`` and ``inf`` at the ends (NaN inside where they are the values'
        ranks).
    """
    v = np.asarray(values, dtype=float)
    if calibration is None:
        return quantile_bins(v, n_bins), np.r_[-np.inf, np.full(n_bins - 1, np.nan), np.inf]
    edges = fit_bin_edges(np.asarray(calibration, dtype=float), n_bins)
    return assign_bins(v, edges), np.r_[-np.inf, edges, np.inf]


def quartile_coverage(rows: pd.DataFrame, stratifiers: dict, by=("participant", "predictor", "k"),
                      edges: str = "test", calibration: pd.DataFrame | None = None) -> pd.DataFrame:
    """Coverage per quartile of each stratifier, per group of rows.

    Parameters
    ----------
    rows : pandas.DataFrame
        Test rows with a boolean ``covered`` column (e.g. the test rows of
        :func:`egocp.study.tables.gap.within_participant_regions`).
    stratifiers : dict of str to str
        ``{label: column}``, e.g. :data:`egocp.study.protocol.STRATA`.
    by : sequence of str
        The grouping columns.
    edges : {"test", "calibration"}
        Where the quartile edges come from (:func:`quartile_bins`): the group's test rows
        themselves, or the group's rows of ``calibration``.
    calibration : pandas.DataFrame, optional
        The calibration rows (the same ``by`` and stratifier columns); needed with
        ``edges="calibration"``.

    Returns
    -------
    pandas.DataFrame
        ``*by, stratifier, quartile (1-4), n, coverage``.
    """
    if edges not in EDGES:
        raise ValueError(f"edges: expected one of {EDGES}, got {edges!r}")
    if edges == "calibration" and calibration is None:
        raise ValueError("calibration: the calibration rows are needed with edges='calibration'")
    by = list(by)
    cal_groups = dict(tuple(calibration.groupby(by, sort=False))) if edges == "calibration" else {}
    out = []
    for key, g in rows.groupby(by, sort=False):
        cal = cal_groups.get(key) if edges == "calibration" else None
        key = key if isinstance(key, tuple) else (key,)
        covered = g["covered"].to_numpy(bool)
        for label, col in stratifiers.items():
            if edges == "calibration" and (cal is None or not len(cal)):
                continue                                  # no calibration rows: no edges
            bins, _ = quartile_bins(g[col].to_numpy(float), None if cal is None else cal[col].to_numpy(float))
            for q in range(4):
                m = bins == q
                out.append({**dict(zip(by, key)), "stratifier": label, "quartile": q + 1, "n": int(m.sum()),
                            "coverage": float(covered[m].mean()) if m.any() else float("nan")})
    return pd.DataFrame(out, columns=[*by, "stratifier", "quartile", "n", "coverage"])


def quartile_replicates(covered, bins, idx: np.ndarray, n_bins: int = 4) -> np.ndarray:
    """Coverage within each bin of each resample.

    Parameters
    ----------
    covered : array_like of bool, shape (N,)
    bins : array_like of int, shape (N,)
        Bin of each row, ``0 .. n_bins - 1``.
    idx : numpy.ndarray of int, shape (R, N)
        Resampled row indices.

    Returns
    -------
    numpy.ndarray of float, shape (R, n_bins + 1)
        Column ``q`` the coverage of bin ``q`` (NaN where a resample has no row in it), the
        last column the coverage of every row.
    """
    c = np.asarray(covered, dtype=bool)
    b = np.asarray(bins, dtype=np.int64)
    if c.shape != b.shape or c.ndim != 1:
        raise ValueError(f"covered, bins: expected two arrays of shape (N,), got {c.shape} and {b.shape}")
    if b.size and (b.min() < 0 or b.max() >= n_bins):
        raise ValueError(f"bins: expected values in 0..{n_bins - 1}")
    r = idx.shape[0]
    # one pass: per resample, the count of rows and of covered rows in each bin
    flat = (np.arange(r)[:, None] * n_bins + b[idx]).ravel()
    rows = np.bincount(flat, minlength=r * n_bins).reshape(r, n_bins)
    hits = np.bincount(flat, weights=c[idx].ravel().astype(float), minlength=r * n_bins).reshape(r, n_bins)
    out = np.empty((r, n_bins + 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:, :n_bins] = hits / rows
        out[:, n_bins] = hits.sum(axis=1) / np.maximum(rows.sum(axis=1), 1)
    return out


def _point(covered: np.ndarray, bins: np.ndarray, n_bins: int) -> np.ndarray:
    return quartile_replicates(covered, bins, np.arange(len(covered))[None, :], n_bins)[0]


def _sigma_or_none(rows: pd.DataFrame):
    sig = rows["sigma"].to_numpy(float)
    return None if np.isnan(sig).all() else sig


#: ``block_source`` of the rows of a method whose sigma is not a normalized-CP scale.
NOT_RESAMPLED = "none: sigma is not a normalized-CP scale (zero somewhere), so no recalibrated interval"


def _unresampled_rows(split, pred, k: int, method: str, covered: np.ndarray, bins, bounds, counts) -> list:
    """A method's quartile rows with their stored coverage and no interval (:data:`NOT_RESAMPLED`)."""
    point = _point(covered, bins, 4)
    nan = float("nan")
    return [{"split": split, "predictor": pred, "k": k, "stratifier": method, "method": method, "quartile": label,
             "n": int(counts[q]), "coverage": float(point[q]), "coverage_lo": nan, "coverage_hi": nan,
             "vs_reference": nan, "vs_reference_lo": nan, "vs_reference_hi": nan,
             "sigma_from": float(bounds[q]) if q < 4 else -np.inf, "sigma_to": float(bounds[q + 1]) if q < 4 else np.inf,
             "coverage_se": nan, "vs_reference_se": nan, "block": nan, "capped": False, "block_source": NOT_RESAMPLED,
             "cal_scheme": "not resampled", "test_scheme": "not resampled"}
            for q, label in enumerate(QUARTILE_LABELS)]


def sigma_quartile_table(regions: pd.DataFrame, reference: str = "std-cp", score: str = "geodesic",
                         alpha: float = ALPHA, n_resamples: int = RESAMPLES, seed: int = 0) -> pd.DataFrame:
    """Coverage per calibration-edged quartile of each method's sigma, with intervals.

    Parameters
    ----------
    regions : pandas.DataFrame
        Stored regions: ``split, predictor, k, score, video, anchor, role, method, sigma,
        score_value, covered``. A method needs test rows (``role == "test"``, ``covered``
        known) and calibration rows with its sigma (the quartile edges and its threshold:
        normalized split CP on ``score_value / sigma``); methods without a sigma (the
        reference, standard CP on ``score_value``) are only compared.
    reference : str
        The method compared on the same frames and quartiles (standard CP).
    score : str
        The score kind of the cells.
    alpha : float
        The miscoverage level the regions were calibrated at (each replicate recalibrates).
    n_resamples, seed
        Of :func:`egocp.study.uncertainty.recalibrated_cell`.

    Returns
    -------
    pandas.DataFrame
        :data:`QUARTILE_COLUMNS`, per cell, ``stratifier`` (the sigma method whose quartiles
        stratify), ``method`` (the stratifier itself, or ``reference`` on its quartiles) and
        ``quartile`` (:data:`QUARTILE_LABELS`): ``n`` test frames, ``coverage`` (of the stored
        ``covered`` flags) with its 95% interval and ``coverage_se``, ``vs_reference`` the
        paired difference from ``reference`` with its interval and ``vs_reference_se`` (NaN for
        the reference's own rows, and where the reference's calibration rows are not the
        method's), ``sigma_from``/``sigma_to`` the quartile's calibration edges in sigma's unit
        (``-inf``/``inf`` at the ends); ``block`` (rows per block, chosen on the method's
        calibration rows and used for the reference too), ``capped``, ``block_source``,
        ``cal_scheme`` and ``test_scheme`` as
        :func:`egocp.study.uncertainty.cell_interval_columns` gives them.
    """
    from egocp.conformal.resampled import paired_difference
    from egocp.study.uncertainty import cell_interval_columns, recalibrated_cell

    need = {"split", "predictor", "k", "score", "video", "anchor", "role", "method", "sigma", "score_value",
            "covered"}
    missing = sorted(need - set(regions.columns))
    if missing:
        raise ValueError(f"regions: missing column(s) {missing}")
    keep = regions[regions["score"] == score]
    nan2 = (np.nan, np.nan)
    out = []
    for (split, pred, k), cell in keep.groupby(["split", "predictor", "k"], sort=False):
        test = cell[cell["role"] == "test"]
        cal = cell[cell["role"] == "calibration"]
        ref = test[test["method"] == reference].set_index(["video", "anchor"])
        ref_cal = cal[cal["method"] == reference].set_index(["video", "anchor"])
        for method, g in test.groupby("method", sort=False):
            own_cal = cal[cal["method"] == method]
            sig_cal = own_cal["sigma"].to_numpy(float)
            if method == reference or not g["sigma"].notna().all() or not len(sig_cal) \
                    or not np.isfinite(sig_cal).all():
                continue
            g = g.sort_values(["video", "anchor"], kind="stable")
            bins, bounds = quartile_bins(g["sigma"].to_numpy(float), calibration=sig_cal)
            counts = np.r_[np.bincount(bins, minlength=4), len(bins)]
            sig_test = g["sigma"].to_numpy(float)
            common = dict(cal_difficulty=sig_cal, test_difficulty=sig_test, cal_videos=own_cal["video"].to_numpy(),
                          test_videos=g["video"].to_numpy(), n_resamples=n_resamples, seed=seed)
            covered = {method: g["covered"].to_numpy(bool)}
            if not (np.all(sig_cal > 0) and np.all(sig_test > 0)):
                # a sigma that is not a normalized-CP scale (conditional calibration's threshold
                # function can be 0): its regions cannot be recalibrated from sigma, so its rows keep
                # their stored coverage and say that no interval was computed (flagged, not dropped)
                out += _unresampled_rows(split, pred, int(k), method, covered[method], bins, bounds, counts)
                continue
            res = {method: recalibrated_cell(own_cal["score_value"].to_numpy(float), g["score_value"].to_numpy(float),
                                             alpha, cal_sigma=sig_cal, test_sigma=sig_test, **common)}
            at = pd.MultiIndex.from_frame(g[["video", "anchor"]])
            at_cal = pd.MultiIndex.from_frame(own_cal[["video", "anchor"]])
            same_cal = len(ref_cal) == len(at_cal) and at_cal.isin(ref_cal.index).all()
            if len(ref) and at.isin(ref.index).all() and same_cal:
                block = res[method].cal.block or res[method].test.block or 1
                covered[reference] = ref.loc[at, "covered"].to_numpy(bool)
                res[reference] = recalibrated_cell(
                    ref_cal.loc[at_cal, "score_value"].to_numpy(float), ref.loc[at, "score_value"].to_numpy(float),
                    alpha, cal_sigma=_sigma_or_none(ref_cal), test_sigma=_sigma_or_none(ref), block=block, **common)
            facts = {c: v for c, v in cell_interval_columns(res[method]).items()
                     if c in ("block", "capped", "block_source", "cal_scheme", "test_scheme")}
            points = {m: _point(c, bins, 4) for m, c in covered.items()}
            for m in covered:
                paired = m != reference and reference in res
                for q, label in enumerate(QUARTILE_LABELS):
                    stratum = None if label == "all" else q + 1
                    stat = res[m].overall if stratum is None else res[m].strata[q]
                    diff = paired_difference(res[m], res[reference], stratum) if paired else None
                    out.append({"split": split, "predictor": pred, "k": int(k), "stratifier": method, "method": m,
                                "quartile": label, "n": int(counts[q]), "coverage": float(points[m][q]),
                                "coverage_lo": stat.lo, "coverage_hi": stat.hi,
                                "vs_reference": float(points[m][q] - points[reference][q]) if paired else np.nan,
                                "vs_reference_lo": diff.lo if paired else nan2[0],
                                "vs_reference_hi": diff.hi if paired else nan2[1],
                                "sigma_from": float(bounds[q]) if q < 4 else -np.inf,
                                "sigma_to": float(bounds[q + 1]) if q < 4 else np.inf,
                                "coverage_se": stat.se, "vs_reference_se": diff.se if paired else np.nan, **facts})
    return pd.DataFrame(out, columns=QUARTILE_COLUMNS)
