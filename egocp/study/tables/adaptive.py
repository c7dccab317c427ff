"""Table 3: every adaptive method's regions across participants, and the table over them.

- :func:`adaptive_study`: the adaptive table (one row per split, predictor, k, method and
  score) and the per-frame regions it summarises (``results/regions.parquet``);
  :func:`adaptive_table` the table alone, :func:`adaptive_regions` one cell's regions;
- :func:`summarise_regions`, :func:`cell_regions`: a stored cell's metrics and rows;
- :func:`available_methods`: the registered methods a set of difficulty models can run.

The methods are the registry's (:func:`egocp.study.methods.method_names`), read when a table
runs; each receives the rows of its split as a :class:`egocp.study.methods.SplitRows`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from egocp.geometry import balanced_rotation_weight
from egocp.study.anchors import anchor_cell, anchor_cells, anchor_errors, anchor_table, score_values
from egocp.study.methods import SplitRows, get_method, method_names
from egocp.study.protocol import ADAPTIVE_SPLITS, ALPHA, HORIZONS
from egocp.study.tables.adaptive_intervals import INTERVAL_COLUMNS, cell_intervals
from egocp.study.tables.common import (calibrate_quietly, infinite_note, nan_row,
                                        no_fallback_coverage, join_notes, quartile_note, unusable)

__all__ = ["adaptive_table", "adaptive_study", "adaptive_regions", "summarise_regions", "cell_regions",
           "available_methods", "region_resamples", "ADAPTIVE_SPLITS", "REGION_BLOCK_FRAMES", "VERSUS_STANDARD"]

_calibrate = calibrate_quietly


#: The metric columns of one adaptive-table row (see :func:`_cp_row`).
_CP_METRICS = ("coverage", "q4_own", "q4_identity", "q4_sigma", "q4_displacement", "radius_median",
               "radius_deg_median", "radius_trans_median")


def _split_arrays(participants: dict, cells: dict, pids, name: str, k: int, features: bool = True) -> SplitRows:
    """The rows of the given participants for one predictor and horizon, from the anchor
    table's cells, as the methods receive them (:class:`egocp.study.methods.SplitRows`)."""
    return SplitRows.from_anchors(participants, anchor_cell(cells, pids, name, k), features)


def _models_for(models, predictor: str):
    """The difficulty models of one predictor: ``models`` itself, or its entry where ``models``
    is ``{predictor: DifficultyModels}`` (models trained on each predictor's own scores)."""
    if not isinstance(models, dict):
        return models
    if predictor not in models:
        raise KeyError(f"models: none trained for predictor {predictor!r} (have {sorted(models)})")
    return models[predictor]


def available_methods(models) -> tuple:
    """The registered methods (:func:`egocp.study.methods.method_names`) that ``models`` can run: ``pooled`` only where the models
    were trained with ``pooled_sources``, ``quantile`` only where with a ``quantile_level`` (every entry's, for one model set per predictor)."""
    sets = list(models.values()) if isinstance(models, dict) else [models]
    have = {name: all(getattr(m, name, None) is not None for m in sets) for name in ("pooled", "quantile")}
    return tuple(m for m in method_names() if have.get(m, True))


def _check_methods(methods, backbone):
    unknown = set(methods) - set(method_names())
    if unknown:
        raise ValueError(f"methods: unknown {sorted(unknown)}; choose from {method_names()}")
    if "stage1" in methods and backbone is None:
        raise ValueError("backbone: the stage1 method needs the image backbone")


def _with_score(cal: SplitRows, test: SplitRows, kind: str) -> tuple[SplitRows, SplitRows, float]:
    """``cal`` and ``test`` of :func:`_split_arrays` with ``score`` of the given kind, and its
    ``w_rot``: 1 for the geodesic score, :func:`egocp.geometry.balanced_rotation_weight` fitted on the
    calibration rows for ``"balanced"``."""
    if kind == "geodesic":
        return cal, test, 1.0
    if kind != "balanced":
        raise ValueError(f"scores: the adaptive methods take 'geodesic' or 'balanced', got {kind!r}")
    w = balanced_rotation_weight(*anchor_errors(cal.rows))
    return cal.with_score(score_values(cal.rows, kind, w)), test.with_score(score_values(test.rows, kind, w)), w


def _calibration_rows(method: str, kind: str, w_rot: float, cal: SplitRows, obj, bridge_cal) -> pd.DataFrame:
    """The calibration rows one method used, with the sigma it gave them (no region: ``radius``
    NaN, ``covered`` missing)."""
    idx = obj.calibration_positions
    sub = cal.rows.iloc[idx]
    sigma = obj.calibration_sigma
    nan = np.full(len(idx), np.nan)
    return pd.DataFrame({
        "method": method, "role": "calibration", "score": kind, "w_rot": w_rot,
        "participant": sub["participant"].to_numpy(), "video": sub["video"].to_numpy(),
        "anchor": sub["anchor"].to_numpy(), "fallback": sub["fallback"].to_numpy(bool),
        "score_geodesic": sub["score_geodesic"].to_numpy(float), "score_value": cal.score[idx],
        "displacement": cal.disp[idx], "bridge_sigma": bridge_cal[idx],
        "sigma": nan if sigma is None else np.asarray(sigma, float), "radius": nan, "radius_deg": nan,
        "radius_trans": nan, "covered": pd.array([pd.NA] * len(idx), dtype="boolean")})


def _source_rows(participants: dict, cells: dict, models, predictor: str, k: int) -> SplitRows | None:
    """The source participant's rows of one predictor and horizon (what the methods that fit
    their own sigma model train on), or None where the data do not hold it."""
    source = getattr(models, "source", None)
    if source is None or source not in participants:
        return None
    try:
        rows = _split_arrays(participants, cells, [source], predictor, k)
    except (KeyError, ValueError):
        return None
    return rows if len(rows) else None


def _split_regions(participants, cal, test, models, backbone, methods, alpha, stage1_stride, k, kind="geodesic",
                   calibration: bool = False, train: SplitRows | None = None):
    """Every method's per-frame regions on one split, as one DataFrame (``role`` ``"test"``;
    with ``calibration`` also the calibration rows each method used, ``role``
    ``"calibration"``), and per-method facts."""
    from egocp.conformal import region_size

    cal, test, w_rot = _with_score(cal, test, kind)
    rows = test.rows
    bridge_test = models.bridge.sigma(test.feat)
    bridge_cal = models.bridge.sigma(cal.feat) if calibration else None
    parts, facts = [], {}
    for method in methods:
        obj = get_method(method, alpha).fit(models, k=k, participants=participants, backbone=backbone,
                                            stage1_stride=stage1_stride, train=train)
        region = obj.calibrate(cal).predict(test)
        idx, sigma, cp, extra = region.positions, region.sigma, region.cp, region.extra
        radius = np.broadcast_to(np.asarray(region.radius, float), idx.shape)
        size = region_size(radius, "geodesic", w_rot, 1.0)
        sub = rows.iloc[idx]
        parts.append(pd.DataFrame({
            "method": method, "role": "test", "score": kind, "w_rot": w_rot,
            "participant": sub["participant"].to_numpy(),
            "video": sub["video"].to_numpy(), "anchor": sub["anchor"].to_numpy(),
            "fallback": sub["fallback"].to_numpy(bool), "score_geodesic": sub["score_geodesic"].to_numpy(float),
            "score_value": test.score[idx],
            "displacement": test.disp[idx], "bridge_sigma": bridge_test[idx],
            "sigma": np.full(len(idx), np.nan) if sigma is None else sigma,
            "radius": radius, "radius_deg": np.broadcast_to(size.rotation_deg, idx.shape).astype(float),
            "radius_trans": np.broadcast_to(size.translation, idx.shape).astype(float),
            "covered": pd.array(test.score[idx] <= radius, dtype="boolean")}))
        if calibration and len(obj.calibration_positions):   # the oracle calibration uses none of them
            parts.append(_calibration_rows(method, kind, w_rot, cal, obj, bridge_cal))
        n_cal = region.n_cal
        note = infinite_note(cp, alpha)
        unbounded = int(np.isinf(radius).sum())
        if unbounded and not note:   # per-frame thresholds (weighted CP): some regions are the whole space
            note = f"{method}: unbounded region for {unbounded} of {len(radius)} test frames"
        facts[method] = {"n_cal": n_cal, "w_rot": w_rot, "note": note, "provenance": obj.provenance, **extra}
    return pd.concat(parts, ignore_index=True), facts


def adaptive_regions(participants: dict, predictions: dict, models, split, predictor: str, k: int,
                     backbone=None, methods=None, alpha: float = ALPHA, stage1_stride: int = 1,
                     anchors: pd.DataFrame | None = None, score: str = "geodesic",
                     calibration: bool = False) -> pd.DataFrame:
    """Each test frame's region under every adaptive method, on one split, predictor and horizon.

    Parameters
    ----------
    participants, predictions, models, backbone, methods, alpha, stage1_stride, anchors
        As :func:`adaptive_table`.
    split : tuple
        ``(calibration participant, test participants)``, e.g. ``ADAPTIVE_SPLITS["cal-P06"]``.
    predictor : str
    k : int
    score : {"geodesic", "balanced"}
        The score the regions bound: the geodesic score with the paper's weights, or with the
        balanced rotation weight fitted on the calibration participant's rows
        (:func:`egocp.geometry.balanced_rotation_weight`).
    calibration : bool
        Also return the calibration rows each method used (``role`` ``"calibration"``, with
        their sigma; no region), as the stored regions hold them.

    Returns
    -------
    pandas.DataFrame
        One row per (method, test anchor): ``method, role`` (``"test"``), ``score`` (the kind), ``w_rot``,
        ``participant, video, anchor, fallback, score_geodesic`` (paper's weights),
        ``score_value`` (the score the region bounds), ``displacement, bridge_sigma`` (the
        Bridge's sigma, the strata of ``q4_sigma``), ``sigma`` (the method's own sigma; NaN
        for standard and Mondrian CP), ``radius`` (threshold on ``score_value``, scene units),
        ``radius_deg`` and ``radius_trans`` (the region's rotation bound in degrees at an
        exact centre and translation bound in scene units at an exact rotation) and
        ``covered`` (``score_value <= radius``).
        Test anchors in chronological order; the ``stage1`` rows on its strided subset.
        :func:`adaptive_table` summarises exactly these rows.

    Raises
    ------
    ValueError
        Where the split has no calibration or no test anchors for this predictor and horizon.
    """
    methods = available_methods(models) if methods is None else tuple(methods)
    _check_methods(methods, backbone)
    cells = anchor_cells(anchor_table(participants, predictions, [k]) if anchors is None else anchors)
    cal_pid, test_pids = split
    cal = _split_arrays(participants, cells, [cal_pid], predictor, k)
    test = _split_arrays(participants, cells, list(test_pids), predictor, k)
    why = unusable(len(cal.score), len(test.score))
    if why:
        raise ValueError(f"split {split}, {predictor} k={k}: {why}")
    m = _models_for(models, predictor)
    train = _source_rows(participants, cells, m, predictor, int(k))
    return _split_regions(participants, cal, test, m, backbone, methods, alpha, stage1_stride, int(k),
                          score, calibration=calibration,
                          train=train)[0].assign(sigma_from=getattr(m, "predictor", "const-vel"))


def _summary_row(method: str, regions: pd.DataFrame, n_cal: int, cal_displacement=None, resamples=None) -> dict:
    """One adaptive-table row from one method's per-frame regions (test rows, in time order
    within each video), with the block-bootstrap interval of each coverage metric and of the
    median radius (:class:`egocp.study.uncertainty.CellResamples`; ``resamples`` shares one
    cell's resamples between its methods) and the calibration-edged displacement Q4
    (``q4c_displacement``: frames above the 75th percentile of ``cal_displacement``)."""
    from egocp.conformal import q4_identity, stratified_coverage

    covered = regions["covered"].to_numpy(bool)
    cov = float(covered.mean())
    kind = str(regions["score"].iloc[0]) if len(regions) else "geodesic"

    def top(col):
        return float(stratified_coverage(covered, regions[col].to_numpy(float)).coverage.iloc[-1])

    row = {"method": method, "score": kind, "n_cal": int(n_cal), "n_test": len(regions), "coverage": cov,
           "q4_own": top("score_value"), "q4_identity": q4_identity(cov), "q4_sigma": top("bridge_sigma"),
           "q4_displacement": top("displacement"), "radius_median": float(regions["radius"].median()),
           "radius_deg_median": float(regions["radius_deg"].median()),
           "radius_trans_median": float(regions["radius_trans"].median()),
           "fallback_rate": float(regions["fallback"].mean()),
           "coverage_no_fallback": no_fallback_coverage(covered, regions["fallback"]),
           # regions that are the whole space: covered, and infinite in the radius median
           "unbounded_fraction": float(np.isinf(regions["radius"].to_numpy(float)).mean())}
    if resamples is None:
        resamples = region_resamples(regions, cal_displacement)
    row.update(resamples.intervals(covered, regions["radius"].to_numpy(float)))
    for col in ("q4c_displacement", "q4c_displacement_lo", "q4c_displacement_hi"):
        row.setdefault(col, float("nan"))       # no calibration rows given: no calibration edge
    row["block_frames"] = resamples.block_frames
    return row


#: The statistics compared with standard CP on the same frames (``vs_std_<stat>`` columns).
VERSUS_STANDARD = ("coverage", "q4_own", "q4_sigma", "q4_displacement", "q4c_displacement")


def _covered_by_frame(rows: pd.DataFrame) -> pd.Series:
    """Covered flags indexed by (video, anchor)."""
    return pd.Series(rows["covered"].to_numpy(bool), index=pd.MultiIndex.from_arrays(
        [rows["video"].to_numpy(), rows["anchor"].to_numpy()]))


def _versus_standard(group: pd.DataFrame, standard: pd.Series, resamples) -> dict:
    """``vs_std_<stat>`` with ``_lo``/``_hi``: one method's statistic minus standard CP's on the
    same test frames (Stage 1: its strided subset), the paired interval from the same
    resamples; NaN where standard CP has no region for one of the frames."""
    keys = pd.MultiIndex.from_arrays([group["video"].to_numpy(), group["anchor"].to_numpy()])
    out = {f"vs_std_{stat}{end}": float("nan") for stat in VERSUS_STANDARD for end in ("", "_lo", "_hi")}
    if len(standard) == 0 or not keys.isin(standard.index).all():
        return out
    diffs = resamples.differences(group["covered"].to_numpy(bool), standard.reindex(keys).to_numpy(bool))
    out.update({f"vs_std_{k}": v for k, v in diffs.items() if f"vs_std_{k}" in out})
    return out


def region_resamples(regions: pd.DataFrame, cal_displacement=None):
    """The :class:`~egocp.study.uncertainty.CellResamples` of one cell's test rows (those of
    one method): stratifiers ``own`` (``score_value``), ``sigma`` (``bridge_sigma``) and
    ``displacement``, the latter also edged by the calibration frames' 75th percentile."""
    from egocp.study.uncertainty import CellResamples

    edges = {}
    if cal_displacement is not None and len(cal_displacement):
        edges["displacement"] = float(np.quantile(np.asarray(cal_displacement, float), 0.75))
    return CellResamples(regions["anchor"].to_numpy(), regions["video"].to_numpy(),
                         {"own": regions["score_value"].to_numpy(float),
                          "sigma": regions["bridge_sigma"].to_numpy(float),
                          "displacement": regions["displacement"].to_numpy(float)}, edges)


#: Frames of a resampling block of the stored regions: ``(video, anchor // REGION_BLOCK_FRAMES)``.
REGION_BLOCK_FRAMES = 100


def adaptive_table(participants: dict, predictions: dict, models, backbone=None, splits=None, ks=HORIZONS,
                   methods=None, alpha: float = ALPHA, stage1_stride: int = 1,
                   progress: bool = True, anchors: pd.DataFrame | None = None,
                   scores=("geodesic",)) -> pd.DataFrame:
    """The adaptive-CP table: one row per (split, predictor, k, method, score).

    The table of :func:`adaptive_study` (which also returns the per-frame regions it
    summarises); the parameters and columns are documented there.
    """
    return adaptive_study(participants, predictions, models, backbone, splits, ks, methods, alpha, stage1_stride,
                          progress, anchors, scores)[0]


def adaptive_study(participants: dict, predictions: dict, models, backbone=None, splits=None, ks=HORIZONS,
                   methods=None, alpha: float = ALPHA, stage1_stride: int = 1,
                   progress: bool = True, anchors: pd.DataFrame | None = None,
                   scores=("geodesic",)) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The adaptive-CP table (one row per split, predictor, k, method, score) and the per-frame
    regions it summarises (what ``egocp reproduce`` stores as ``results/regions.parquet``).

    Parameters
    ----------
    participants : dict of str to Participant
    predictions : dict of str to dict
        ``{predictor name: {(video id, k): Prediction}}`` (from
        :func:`egocp.predictors.predict_dataset`).
    models : DifficultyModels or dict of str to DifficultyModels
        Trained on the source participant (:func:`egocp.difficulty.fit_difficulty_models`):
        one set for every predictor (the paper: trained on const-vel's scores), or one per
        predictor, trained on that predictor's own scores (``sigma_from`` says which ran).
    backbone : Backbone, optional
        The image backbone of Stage 1; needed for the ``stage1`` method only.
    splits : dict, optional
        ``{name: (calibration participant, test participants)}``; default
        :data:`ADAPTIVE_SPLITS`.
    ks : iterable of int
    methods : iterable of str, optional
        Registered method names; default every method the models can run
        (:func:`available_methods`).
    alpha : float
    stage1_stride : int
        The ``stage1`` method (images at test time) runs on the calibration and test anchors
        whose frame number is a multiple of ``stage1_stride`` (the same frames at every
        horizon); its ``n_cal``/``n_test`` say so.
    anchors : pandas.DataFrame, optional
        The anchor table of ``participants`` and ``predictions`` (:func:`anchor_table`),
        when the caller has it already; computed otherwise.
    scores : iterable of {"geodesic", "balanced"}
        The scores the regions bound (:func:`adaptive_regions`); the sigma models are the same.

    Returns
    -------
    table : pandas.DataFrame
        Columns ``split, predictor, backend, k, method, score, n_cal, n_test, coverage, q4_own,
        q4_identity, q4_sigma, q4_displacement, radius_median, radius_deg_median,
        radius_trans_median, note, w_rot, mondrian_bins, fallback_rate, coverage_no_fallback``.
        ``radius_deg_median`` and ``radius_trans_median`` are the median region's rotation
        bound (degrees, at an exact centre; 180 where the rotation is unbounded) and
        translation bound (scene units, at an exact rotation); ``w_rot`` the score's rotation
        weight (1 for the geodesic score, fitted on the calibration rows for ``balanced``);
        ``sigma_from`` the predictor whose scores the sigma models learned.
        ``q4_own`` is the paper's metric (top quartile of test frames by their own score), ``q4_identity = (coverage - 0.75) / 0.25`` (what ``q4_own`` of
        standard CP must equal), ``q4_sigma`` the top quartile of Bridge sigma (the same
        strata for every method) and ``q4_displacement`` the top quartile of the true camera
        displacement ``||c_i - c_{i-1}||``. ``note`` says why values are NaN (no calibration or
        no test anchors for that predictor and horizon); it is empty otherwise.
        ``mondrian_bins`` is the number of sigma bins Mondrian CP used after merging bins
        left empty by tied sigmas (at most 4; missing for the other methods).
        ``fallback_rate`` is the fraction of the test frames where the predictor fell back to
        const-vel, ``coverage_no_fallback`` the coverage over the others.
        ``unbounded_fraction`` the share of test frames whose region is the whole space
        (weighted CP's per-frame thresholds can be infinite): they count as covered in
        ``coverage`` and as infinite in ``radius_median``, included in both.
        ``<metric>_lo``/``<metric>_hi``: the 95% block-bootstrap interval of ``coverage``,
        ``q4_own``, ``q4_sigma``, ``q4_displacement`` and ``radius_median`` (blocks of
        ``block_frames`` video frames of the test rows, within each video, the calibration
        fixed; every method of a cell on the same resamples); ``q4c_displacement`` the
        coverage above the calibration frames' 75th percentile of displacement, with its
        interval. ``vs_std_<stat>`` (``coverage, q4_own, q4_sigma, q4_displacement,
        q4c_displacement``) with ``_lo``/``_hi``: the method's statistic minus standard CP's on
        the same test frames, with the paired interval (the same resamples).
        Where the stored rows recompute the method's threshold (``interval_kind``
        ``"recalibrated"``: standard, normalized and Mondrian CP), ``coverage_lo/hi`` and
        ``q4c_displacement_lo/hi`` are replaced by intervals that resample calibration and test
        together (:mod:`egocp.study.tables.adaptive_intervals`), with ``_se``, the quartiles
        ``q1c_displacement`` .. ``q3c_displacement`` beside them, and ``vs_std_coverage`` and
        ``vs_std_q4c_displacement`` paired on the same resamples (``vs_std_interval_kind``);
        ``block, capped, block_source, cal_scheme, test_scheme`` say how; every row keeps its
        calibration-fixed ``coverage_fixed_lo/hi`` and ``q4c_displacement_fixed_lo/hi``; a
        flagged row's ``interval_kind`` is ``"calibration fixed: <why>"``.
    regions : pandas.DataFrame
        One row per (split, predictor, k, score, method, role, anchor): the test rows of
        :func:`adaptive_regions` and the calibration rows each method used (``role``
        ``"calibration"``: its ``sigma`` and ``bridge_sigma``, no region: ``radius`` NaN and
        ``covered`` missing), with the columns of :func:`adaptive_regions` plus ``split,
        predictor, backend, k``,
        ``n_cal``, ``sigma_from``, ``unbounded`` (an infinite radius: the whole space,
        counted as covered), ``block`` (``anchor // REGION_BLOCK_FRAMES``: with ``video``,
        a contiguous block for resampling) and ``provenance`` (JSON: the method's inputs,
        training participants and rows). Every metric of ``table`` is a group-by over these
        rows (:func:`summarise_regions`); cells without anchors have no rows (their table
        row says why).
    """
    import json

    splits = ADAPTIVE_SPLITS if splits is None else splits
    methods = available_methods(models) if methods is None else tuple(methods)
    _check_methods(methods, backbone)
    cells = anchor_cells(anchor_table(participants, predictions, ks) if anchors is None else anchors)
    rows, stored, source_rows = [], [], {}
    jobs = [(s, p, int(k)) for s in splits for p in predictions for k in ks]
    for split, pname, k in tqdm(jobs, desc="adaptive table", disable=not progress):
        cal_pid, test_pids = splits[split]
        cal = _split_arrays(participants, cells, [cal_pid], pname, k)
        test = _split_arrays(participants, cells, list(test_pids), pname, k)
        backend = next(p.backend for (vid, kk), p in predictions[pname].items() if kk == k)
        for kind in scores:
            why = unusable(len(cal.score), len(test.score))
            if not why and kind == "balanced":
                try:
                    balanced_rotation_weight(*anchor_errors(cal.rows))
                except ValueError as exc:
                    why = str(exc)
            if why:
                rows += [nan_row(_CP_METRICS, split=split, predictor=pname, backend=backend, k=k, method=m,
                                  score=kind, n_cal=len(cal.score), n_test=len(test.score), note=why)
                         for m in methods]
                continue
            m = _models_for(models, pname)
            if (pname, k) not in source_rows:   # the same source rows for every split and score
                source_rows[(pname, k)] = _source_rows(participants, cells, m, pname, k)
            regions, facts = _split_regions(participants, cal, test, m, backbone, methods, alpha,
                                            stage1_stride, k, kind, calibration=True, train=source_rows[(pname, k)])
            per_method = regions["method"]
            stored.append(regions.assign(
                split=split, predictor=pname, backend=backend, k=k,
                n_cal=per_method.map({mm: f["n_cal"] for mm, f in facts.items()}).astype(np.int64),
                sigma_from=getattr(m, "predictor", "const-vel"), unbounded=np.isinf(regions["radius"].to_numpy()),
                block=regions["anchor"].to_numpy(np.int64) // REGION_BLOCK_FRAMES,
                provenance=per_method.map({mm: json.dumps(f["provenance"], sort_keys=True)
                                           for mm, f in facts.items()})))
            recalibrated = cell_intervals(regions, alpha)   # calibration and test resampled together
            shared = {}   # methods on the same test rows share one cell's resamples
            is_cal = regions["role"] == "calibration"
            is_test = regions["role"] == "test"
            standard = _covered_by_frame(regions[is_test & (regions["method"] == "std-cp")])
            for method, group in regions[is_test].groupby("method", sort=False):
                fact = facts[method]
                cal_disp = regions.loc[is_cal & (regions["method"] == method), "displacement"].to_numpy(float)
                same = (len(group), group["anchor"].to_numpy().tobytes(), len(cal_disp), cal_disp.tobytes())
                if same not in shared:
                    shared[same] = region_resamples(group, cal_disp)
                row = _summary_row(method, group, fact["n_cal"], resamples=shared[same])
                row.update(_versus_standard(group, standard, shared[same]))
                row.update({f"{stat}_fixed{end}": row[f"{stat}{end}"] for stat in ("coverage", "q4c_displacement")
                            for end in ("_lo", "_hi")})
                row.update(recalibrated[method])
                if "mondrian_bins" in fact:
                    row["mondrian_bins"] = fact["mondrian_bins"]
                rows.append({"split": split, "predictor": pname, "backend": backend, "k": k, **row,
                             "note": join_notes(fact["note"], quartile_note(row["n_test"])), "w_rot": fact["w_rot"],
                             "sigma_from": getattr(m, "predictor", "const-vel")})
    table = pd.DataFrame(rows)
    if "mondrian_bins" not in table:            # one column set and order whichever methods ran
        table["mondrian_bins"] = np.nan
    for col in ("w_rot", "sigma_from", "fallback_rate", "coverage_no_fallback", "unbounded_fraction"):
        if col not in table:
            table[col] = np.nan
    for col in INTERVAL_COLUMNS:                # cells without anchors: no interval of either kind
        if col not in table:
            table[col] = np.nan
    first = ["split", "predictor", "backend", "k", "method", "score", "n_cal", "n_test", *_CP_METRICS, "note"]
    last = ["w_rot", "sigma_from", "mondrian_bins", "fallback_rate", "coverage_no_fallback", "unbounded_fraction"]
    spread = [c for c in table.columns if c.endswith(("_lo", "_hi")) or c.startswith(("q4c_", "vs_std_"))
              or c in INTERVAL_COLUMNS
              or c == "block_frames"]      # the intervals and paired differences, after the numbers
    table = table[first + [c for c in table.columns if c not in first + last + spread] + last + spread]
    lead = ["split", "predictor", "backend", "k", "score", "method", "role", "participant", "video", "anchor", "block"]
    regions = pd.concat(stored, ignore_index=True) if stored else pd.DataFrame(columns=lead)
    return table, regions[lead + [c for c in regions.columns if c not in lead]]


def cell_regions(regions: pd.DataFrame, split: str, predictor: str, k: int, score: str = "geodesic",
                 role: str = "test") -> pd.DataFrame:
    """The stored regions of one (split, predictor, k, score) cell, every method, in the order
    :func:`adaptive_regions` gives them (the same rows, without recomputing them): the test
    rows, or with ``role="calibration"`` the calibration rows each method used.

    Raises
    ------
    ValueError
        Where the regions hold no rows of that cell.
    """
    keep = ((regions["split"] == split) & (regions["predictor"] == predictor) & (regions["k"] == int(k))
            & (regions["score"] == score) & (regions["role"] == role))
    if not keep.any():
        raise ValueError(f"regions: no rows for split {split}, {predictor}, k={k}, score {score}")
    return regions[keep].reset_index(drop=True)


def summarise_regions(regions: pd.DataFrame, method: str | None = None) -> dict:
    """The adaptive table's metrics of one cell's stored regions (one split, predictor, k,
    score and method), as :func:`adaptive_study` computed them: a group-by over
    ``results/regions.parquet``.

    Parameters
    ----------
    regions : pandas.DataFrame
        The rows of one cell (columns of :func:`adaptive_study`'s ``regions``).
    method : str, optional
        The method's name (default: the rows' own).

    Returns
    -------
    dict
        ``method, score, n_cal, n_test, coverage, q4_own, q4_identity, q4_sigma,
        q4_displacement, radius_median, radius_deg_median, radius_trans_median,
        fallback_rate, coverage_no_fallback`` and the calibration-fixed intervals (the table's
        ``coverage_fixed_lo/hi``, ``q4c_displacement_fixed_lo/hi`` and its test-edged ones); the
        recalibrated intervals of every method of a cell come from
        :func:`egocp.study.tables.adaptive_intervals.cell_intervals` on the cell's rows.
    """
    cal_disp = None
    if "role" in regions:
        cal_disp = regions.loc[regions["role"] == "calibration", "displacement"].to_numpy(float)
        regions = regions[regions["role"] == "test"]
    method = str(regions["method"].iloc[0]) if method is None else method
    return _summary_row(method, regions, int(regions["n_cal"].iloc[0]), cal_disp)
