"""Table 2: the geodesic score against the Euclidean ones on a cross-participant split, and
what each score is made of.

- :func:`geo_vs_euclidean_table`: coverage, top-quartile coverage and overlaps per
  (predictor, k, score) (``results/geo_vs_euclidean.csv``), with the mean displacement per
  own-score quartile;
- :func:`score_anatomy`: rotation share, rank correlations and top-quartile overlaps of the
  scores per (participant, predictor, k).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from egocp.geometry import balanced_rotation_weight
from egocp.study.anchors import anchor_cell, anchor_cells, anchor_errors, anchor_table, score_values
from egocp.study.protocol import ALPHA, GEO_SCORES, GEO_SPLIT, HORIZONS
from egocp.study.tables.common import (calibrate_quietly, infinite_note, names_in, nan_row,
                                        no_fallback_coverage, join_notes, quartile_note, unusable)

__all__ = ["geo_vs_euclidean_table", "score_anatomy", "GEO_SPLIT", "GEO_SCORES"]

_calibrate = calibrate_quietly


def score_anatomy(anchors: pd.DataFrame) -> pd.DataFrame:
    """What each score is made of and which frames it calls hard, per (participant, predictor, k).

    Parameters
    ----------
    anchors : pandas.DataFrame
        An anchor table (:func:`anchor_table`), all anchors (no calibration/test split).

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, k, n, theta_deg_median`` (rotation error), ``centre_err_median``,
        ``rot_share_median`` (median of theta^2 / geodesic score^2 with theta in radians: the
        rotation's share of the squared score), ``spearman_chordal`` and ``spearman_vector``
        (rank correlation of each score with the geodesic one), ``overlap_chordal`` and
        ``overlap_vector`` (``|A ∩ G| / |G|`` of the top-quartile frame sets) and
        ``overlap_rotation_only`` (the same for the rotation terms alone: the chordal one,
        ``2 sqrt(2) sin(theta / 2)``, against the geodesic one, ``theta``).
    """
    from scipy.stats import spearmanr

    from egocp.conformal import quantile_bins

    def top(v):
        return quantile_bins(np.asarray(v, float), 4) == 3

    def overlap(a, g):
        return float((a & g).sum() / g.sum()) if g.any() else float("nan")

    rows = []
    for (pid, name, k), g in anchors.groupby(["participant", "predictor", "k"], sort=False):
        theta = np.radians(g["rot_err_deg"].to_numpy(float))
        geo = g["score_geodesic"].to_numpy(float)
        t_geo, t_chord, t_vec = top(geo), top(g["score_chordal"]), top(g["score_vector"])
        rows.append({
            "participant": pid, "predictor": name, "k": int(k), "n": len(g),
            "theta_deg_median": float(np.degrees(np.median(theta))),
            "centre_err_median": float(g["centre_err"].median()),
            "rot_share_median": float(np.median(theta ** 2 / np.maximum(geo ** 2, 1e-300))),
            "spearman_chordal": float(spearmanr(geo, g["score_chordal"]).statistic),
            "spearman_vector": float(spearmanr(geo, g["score_vector"]).statistic),
            "overlap_chordal": overlap(t_chord, t_geo), "overlap_vector": overlap(t_vec, t_geo),
            "overlap_rotation_only": overlap(top(2 * np.sqrt(2) * np.sin(theta / 2)), top(theta)),
        })
    return pd.DataFrame(rows)


_GEO_METRICS = ("coverage", "q4_own", "q4_identity", "q4_displacement", "overlap_with_geodesic",
                "q4_mean_displacement")
_EXTENT_COLUMNS = ("threshold", "radius_deg", "radius_trans", "w_rot")


def _extent(threshold: float, kind: str, w_rot: float) -> tuple[float, float, str]:
    """Rotation bound (deg), translation bound (scene units) of a score threshold, and a note
    where a bound does not exist."""
    from egocp.geometry import radius_to_extent

    if not np.isfinite(threshold):
        return float("nan"), float("nan"), ""
    if kind == "vector":   # the world-to-camera translation moves with the rotation: no rotation bound
        return float("nan"), float(threshold), "vector: no rotation bound (its translation part moves with rotation)"
    deg, trans = radius_to_extent(threshold, "chordal" if kind == "chordal" else "geodesic", w_rot, 1.0)
    return float(deg), float(trans), ""


def _geo_intervals(test_rows: pd.DataFrame, cal_rows: pd.DataFrame, test: dict, kinds, alpha: float):
    """The intervals of one Table 2 cell: a function ``(kind, covered, cal_scores) -> dict`` of
    that score's row. The coverage and the calibration-edged displacement Q4 recalibrate in
    every replicate (:func:`egocp.study.uncertainty.recalibrated_cell`); the statistics ranked on
    the test frames themselves (own-score and displacement Q4, the overlap, the top quartile's
    mean displacement and the ratio) resample the test frames, every score on the same
    resamples (the ratio's interval and ``_se`` are paired)."""
    from egocp.study.uncertainty import CellResamples, cell_interval_columns, interval_of, recalibrated_cell

    disp = test["displacement"]
    res = CellResamples(test_rows["anchor"].to_numpy(), test_rows["video"].to_numpy(),
                        {**{f"own_{kind}": test[kind] for kind in kinds}, "displacement": disp})
    geo_top, geo_mean = res.top("own_geodesic"), res.top_means("own_geodesic", disp)
    cal_disp, cal_videos = cal_rows["displacement"].to_numpy(float), cal_rows["video"].to_numpy()

    def spread(kind: str, covered, cal_scores) -> dict:
        ci = res.intervals(covered)
        both = recalibrated_cell(cal_scores, test[kind], alpha, cal_difficulty=cal_disp, test_difficulty=disp,
                                 cal_videos=cal_videos, test_videos=test_rows["video"].to_numpy())
        out = {"q4_own_lo": ci[f"q4_own_{kind}_lo"], "q4_own_hi": ci[f"q4_own_{kind}_hi"],
               "q4_displacement_lo": ci["q4_displacement_lo"], "q4_displacement_hi": ci["q4_displacement_hi"],
               **cell_interval_columns(both, {4: "q4c_displacement"})}
        mine = res.top(f"own_{kind}")
        with np.errstate(invalid="ignore", divide="ignore"):
            overlap = (mine & geo_top).sum(axis=1) / geo_top.sum(axis=1)
            ratio = geo_mean / res.top_means(f"own_{kind}", disp)
        out["overlap_with_geodesic_lo"], out["overlap_with_geodesic_hi"] = interval_of(overlap)
        out["q4_mean_displacement_lo"], out["q4_mean_displacement_hi"] = interval_of(res.top_means(f"own_{kind}", disp))
        out["geodesic_displacement_ratio_lo"], out["geodesic_displacement_ratio_hi"] = interval_of(ratio)
        finite = ratio[np.isfinite(ratio)]
        out["geodesic_displacement_ratio_se"] = float(finite.std(ddof=1)) if finite.size > 1 else float("nan")
        out["block_frames"] = res.block_frames
        return out

    return spread


def geo_vs_euclidean_table(participants: dict, predictions: dict, ks=HORIZONS, alpha: float = ALPHA,
                           split=GEO_SPLIT, progress: bool = True,
                           anchors: pd.DataFrame | None = None,
                           scores=GEO_SCORES) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Geodesic against chordal and raw-vector scores on a cross-participant split.

    ``anchors``: the anchor table (:func:`anchor_table`) when the caller has it; then
    ``participants`` and ``predictions`` may be names only (``predictions=None``: every
    predictor it holds), and the table is a group-by over the stored spine. ``scores``:
    a subset of :data:`GEO_SCORES`; ``balanced`` is the geodesic score with the rotation
    weight fitted on the calibration participant's rows (:func:`egocp.geometry.balanced_rotation_weight`).

    Returns
    -------
    summary : pandas.DataFrame
        One row per (predictor, k, score): ``n_cal, n_test, coverage, q4_own, q4_identity,
        q4_displacement, overlap_with_geodesic`` (``|A ∩ G| / |G|`` of the top-quartile frame
        sets by this score and by the geodesic score on the test frames) and
        ``q4_mean_displacement`` (mean true displacement of this score's top quartile),
        ``geodesic_displacement_ratio`` (the geodesic top quartile's mean displacement over
        this score's: the paper's "2-3x"),
        ``note`` (why values are NaN, e.g. ``"no test anchors"``, or that the threshold is
        infinite; else empty), ``fallback_rate`` (test frames where the predictor fell back),
        ``coverage_no_fallback``, and the region: ``threshold`` (score units), ``radius_deg``
        (its rotation bound in degrees at an exact centre; 180 where rotation is unbounded;
        NaN for ``vector``, whose translation part moves with rotation), ``radius_trans`` (its
        translation bound in scene units at an exact rotation) and ``w_rot``.
        ``coverage`` and ``q4c_displacement`` (frames above the calibration frames' 75th
        percentile of displacement) have ``_lo``/``_hi`` (95%) and ``_se`` with calibration and
        test resampled together (:func:`egocp.study.uncertainty.recalibrated_cell`; ``block``,
        ``capped``, ``block_source``, ``cal_scheme``, ``test_scheme`` say how).
        ``<metric>_lo``/``<metric>_hi`` of ``q4_own, q4_displacement``,
        ``overlap_with_geodesic``, ``q4_mean_displacement`` and ``geodesic_displacement_ratio``
        (with ``_se``; the ratio within each resample: paired): 95% block-bootstrap
        intervals of the test rows (blocks of ``block_frames`` video frames within each
        video, the calibration fixed: these rank the test frames and need no threshold), every
        score of a cell on the same resamples.
    quartiles : pandas.DataFrame
        Mean true displacement per own-score quartile: ``predictor, k, score, quartile,
        mean_displacement, n``.
    """
    from egocp.conformal import SplitCP, q4_identity, quantile_bins, stratified_coverage

    cal_pid, test_pids = split
    kinds = tuple(scores)
    if not set(kinds) <= set(GEO_SCORES) or "geodesic" not in kinds:
        raise ValueError(f"scores: expected 'geodesic' and others of {GEO_SCORES}, got {kinds}")
    anchors = anchor_table(participants, predictions, ks) if anchors is None else anchors
    cells = anchor_cells(anchors)
    rows, qrows = [], []
    jobs = [(name, int(k)) for name in names_in(predictions, anchors, "predictor") for k in ks]
    for name, k in tqdm(jobs, desc="geodesic vs euclidean", disable=not progress):
        cal_rows = anchor_cell(cells, cal_pid, name, k)
        test_rows = anchor_cell(cells, list(test_pids), name, k)
        why = unusable(len(cal_rows), len(test_rows))
        weights = {kind: 1.0 for kind in kinds}
        if not why and "balanced" in kinds:
            try:
                weights["balanced"] = balanced_rotation_weight(*anchor_errors(cal_rows))
            except ValueError as exc:
                why = str(exc)
        if why:
            rows += [nan_row(_GEO_METRICS + _EXTENT_COLUMNS, predictor=name, k=k, score=kind, n_cal=len(cal_rows),
                              n_test=len(test_rows), note=why) for kind in kinds]
            continue
        cal = {kind: score_values(cal_rows, kind, weights[kind]) for kind in kinds}
        test = {kind: score_values(test_rows, kind, weights[kind]) for kind in kinds}
        test["displacement"] = test_rows["displacement"].to_numpy(float)
        top = {kind: quantile_bins(test[kind], 4) == 3 for kind in kinds}
        spread = _geo_intervals(test_rows, cal_rows, test, kinds, alpha)
        for kind in kinds:
            cp = _calibrate(SplitCP(alpha), cal[kind])
            covered = cp.covers(test[kind])
            cov = float(covered.mean())
            threshold = float(cp.threshold())
            deg, trans, extent_note = _extent(threshold, kind, weights[kind])
            rows.append({
                "predictor": name, "k": k, "score": kind, "n_cal": len(cal[kind]), "n_test": len(test[kind]),
                "coverage": cov, "q4_own": float(stratified_coverage(covered, test[kind]).coverage.iloc[-1]),
                "q4_identity": q4_identity(cov),
                "q4_displacement": float(stratified_coverage(covered, test["displacement"]).coverage.iloc[-1]),
                "overlap_with_geodesic": (float((top[kind] & top["geodesic"]).sum() / top["geodesic"].sum())
                                          if top["geodesic"].any() else float("nan")),
                "q4_mean_displacement": (float(test["displacement"][top[kind]].mean())
                                         if top[kind].any() else float("nan")),
                "geodesic_displacement_ratio": (float(test["displacement"][top["geodesic"]].mean()
                                                      / test["displacement"][top[kind]].mean())
                                                if top[kind].any() and top["geodesic"].any() else float("nan")),
                "note": join_notes(infinite_note(cp, alpha), quartile_note(len(test[kind])), extent_note),
                "fallback_rate": float(test_rows["fallback"].to_numpy(bool).mean()),
                "coverage_no_fallback": no_fallback_coverage(covered, test_rows["fallback"].to_numpy(bool)),
                "threshold": threshold, "radius_deg": deg, "radius_trans": trans, "w_rot": weights[kind],
                **spread(kind, covered, cal[kind]),
            })
            bins = quantile_bins(test[kind], 4)
            for q in range(4):
                m = bins == q
                qrows.append({"predictor": name, "k": k, "score": kind, "quartile": q + 1,
                              "mean_displacement": float(test["displacement"][m].mean()) if m.any() else float("nan"),
                              "n": int(m.sum())})
    return pd.DataFrame(rows), pd.DataFrame(qrows)
