"""Evaluation protocols that turn scores into tidy result tables.

So far: random exchangeable resplits of one score set (the textbook check of a
finite-sample guarantee on real estimator errors). The study's within- and
cross-participant protocols join this module with the predictors.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from egocp.study.anchors import (anchor_cell, anchor_cells, anchor_errors, anchor_features, anchor_table,
                      score_values)
from egocp.conformal import SplitCP, coverage, expected_coverage
from egocp.geometry import balanced_rotation_weight, geodesic_score
from egocp.geometry.validation import as_scores
from egocp.predictors import get_predictor
from egocp.study.methods import calibrate_quietly, get_method

__all__ = ["anchor_table", "resplit_coverage", "chronological_scores", "motion_groups", "adaptive_table", "available_methods", "gap_table",
           "geo_vs_euclidean_table", "score_anatomy", "adaptive_regions", "within_participant_regions", "quartile_coverage", "GEO_SPLIT",
           "ADAPTIVE_SPLITS", "ADAPTIVE_METHODS", "METHOD_LABELS", "adaptive_study", "summarise_regions", "cell_regions",
           "REGION_BLOCK_FRAMES"]


def resplit_coverage(scores, alpha: float = 0.1, n_resplits: int = 1000, cal_fraction: float = 0.5,
                     seed: int = 0, progress: bool = False) -> pd.DataFrame:
    """Coverage of split CP over random calibration/test resplits of one score set.

    Random permutation makes the pairs exchangeable, so the mean coverage must lie in
    ``[1 - alpha, 1 - alpha + 1 / (n_cal + 1))`` up to sampling noise.

    Parameters
    ----------
    scores : array_like, shape (N,)
        Non-conformity scores of (estimate, truth) pairs.
    alpha : float
        Miscoverage level.
    n_resplits : int
        Number of random resplits.
    cal_fraction : float
        Share of the pairs used for calibration (the rest is test).
    seed : int
        Seed of the permutations.

    Returns
    -------
    pandas.DataFrame
        One row per resplit: ``resplit, n_cal, n_test, threshold, coverage,
        expected_coverage`` (the exact ``k / (n_cal + 1)``).
    """
    s = as_scores(scores, "scores")
    n_cal = int(round(cal_fraction * len(s)))
    if not 1 <= n_cal < len(s):
        raise ValueError(f"cal_fraction: {cal_fraction} leaves no calibration or no test pairs "
                         f"out of {len(s)}")
    rng = np.random.default_rng(seed)
    rows = []
    for r in tqdm(range(int(n_resplits)), desc="resplits", disable=not progress):
        perm = rng.permutation(len(s))
        cp = SplitCP(alpha).calibrate(s[perm[:n_cal]])
        rows.append({"resplit": r, "n_cal": n_cal, "n_test": len(s) - n_cal,
                     "threshold": cp.q_hat_, "coverage": coverage(cp.covers(s[perm[n_cal:]]))})
    table = pd.DataFrame(rows)
    table["expected_coverage"] = expected_coverage(n_cal, alpha)
    return table


def chronological_scores(participant, predictor, k: int, w_rot: float = 1.0,
                         w_trans: float = 1.0) -> np.ndarray:
    """Geodesic scores of a participant's anchors in chronological order.

    Videos in id order, anchors in frame order within each video (DESIGN §5), so that the
    first half of the array is the within-participant calibration set.

    Parameters
    ----------
    participant : Participant
    predictor : Predictor or str
        A predictor or its name for :func:`egocp.predictors.get_predictor`.
    k : int
        Horizon in frames.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    pred = get_predictor(predictor) if isinstance(predictor, str) else predictor
    parts = [geodesic_score(p.true, p.pred, w_rot, w_trans) for p in (pred.predict(v, k) for v in participant.videos)]
    return np.concatenate(parts) if parts else np.zeros(0)


def motion_groups(participants, k: int = 10, threshold: float = 50.0,
                  anchors: pd.DataFrame | None = None) -> pd.DataFrame:
    """The paper's motion-group rule: High if the median const-vel score (horizon ``k``)
    over the calibration half (first 50% of frames) exceeds ``threshold``.

    Parameters
    ----------
    participants : dict of str to Participant, or iterable of str
        The participants (their ids, where ``anchors`` holds their scores).
    anchors : pandas.DataFrame, optional
        The per-anchor table: the const-vel scores are read from it (its rows are in
        chronological order) instead of being predicted again.
    k : int
        Horizon in frames (10 in the paper).
    threshold : float
        Score threshold (50 in the paper's units).

    Returns
    -------
    pandas.DataFrame
        One row per participant: ``participant, n_scores, median_calibration_score, group``.
    """
    rows = []
    if anchors is not None:
        cv = anchors[(anchors["predictor"] == "const-vel") & (anchors["k"] == int(k))]
        by_pid = {pid: g["score_geodesic"].to_numpy(float) for pid, g in cv.groupby("participant", sort=False)}
    for pid in participants:
        s = by_pid.get(pid, np.zeros(0)) if anchors is not None else chronological_scores(participants[pid],
                                                                                           "const-vel", k)
        med = float(np.median(s[: len(s) // 2])) if len(s) >= 2 else float("nan")
        rows.append({"participant": pid, "n_scores": len(s), "median_calibration_score": med,
                     "group": "High" if med > threshold else "Low"})
    return pd.DataFrame(rows)


# -- adaptive CP (DESIGN §5) -------------------------------------------------------------

#: Cross-participant splits of the paper's adaptive section: (calibration, tests).
ADAPTIVE_SPLITS = {"cal-P06": ("P06", ("P07", "P08", "P10", "P12")),
                   "cal-P10": ("P10", ("P06", "P07", "P08", "P12"))}

#: Methods of the adaptive table, in display order.
ADAPTIVE_METHODS = ("std-cp", "speed", "knn", "loglinear", "leaky-loglinear", "conditional", "bridge", "kinematic", "pooled", "quantile", "weighted", "stage1", "mondrian", "oracle",
                    "oracle-calibration", "leaky")

#: What each method is, for captions and the index page.
METHOD_LABELS = {
    "std-cp": "standard split CP (one threshold)",
    "speed": "normalized CP, sigma = the camera's speed over the last step (one causal feature, no training: "
             "the baseline)",
    "knn": "normalized CP, sigma = the mean log score of the 25 nearest source anchors in the causal features "
           "(a nearest-neighbour difficulty estimate, as crepes' DifficultyEstimator), this predictor and k",
    "loglinear": "normalized CP, sigma = a power law in the causal features, non-decreasing in the speeds, fitted on "
                 "every source anchor of this predictor and k (extrapolates monotonically)",
    "leaky-loglinear": "ABLATION: the log-linear model on features that see poses up to i+k, fitted on the same rows",
    "conditional": "conditional calibration (Gibbs, Cherian and Candes 2023) over (1, log centre speed, log rotation "
                   "speed): each frame's threshold is the calibration scores' 0.9-quantile regression on them",
    "bridge": "normalized CP, sigma from the Bridge (kinematics only at test time)",
    "kinematic": "normalized CP, sigma regressed on source scores from kinematics (no images)",
    "pooled": "normalized CP, the kinematic sigma trained on the source and the participants no split uses",
    "quantile": "normalized CP with sigma = the 0.9-quantile of the score regressed on kinematics (pinball loss; "
                "conformalized quantile regression, Romano et al. 2019), on the pooled rows where there are some",
    "weighted": "weighted normalized CP for covariate shift (Tibshirani et al. 2019): the pooled (else kinematic) "
                "sigma, calibration scores weighted by a classifier's estimate of dP_test/dP_cal from the features",
    "stage1": "normalized CP, sigma from Stage 1 (images at test time)",
    "mondrian": "Mondrian CP on Bridge-sigma quartiles (per-quartile coverage guaranteed only where calibration "
                "and test frames are exchangeable, not across participants)",
    "oracle": "normalized CP with sigma = the true score (an upper bound, not a method)",
    "oracle-calibration": "REFERENCE: standard CP calibrated on the first half of each test participant's own "
                          "frames, evaluated on the second halves (no shift between participants)",
    "leaky": "ABLATION: the kinematic model on features that see poses up to i+k (leaks the target)",
}


def _backends(predictions, anchors: pd.DataFrame) -> dict:
    """``{(predictor, k): backend}`` from the predictions (the first one's at that k), or from
    the anchor table's ``backend`` column where ``predictions`` holds names only."""
    if isinstance(predictions, dict) and all(isinstance(p, dict) for p in predictions.values()):
        return {(name, int(kk)): p.backend for name, preds in predictions.items()
                for (vid, kk), p in reversed(list(preds.items()))}
    return {(name, int(k)): ", ".join(sorted(set(g))) for (name, k), g in
            anchors.groupby(["predictor", "k"], sort=False)["backend"]}


def _names(values, anchors: pd.DataFrame, column: str) -> list:
    """The keys of ``values`` (a dict or a list), or every value of the anchor table's column in
    its order where ``values`` is None."""
    return [str(v) for v in pd.unique(anchors[column])] if values is None else list(values)


def _unusable(n_cal: int, n_test: int) -> str:
    """Why an evaluation cell cannot be computed ("" when it can).

    A predictor may leave a participant without anchors (a strided predictor on very short
    videos): such a cell is kept as a row of NaN with this note, never dropped.
    """
    if n_cal == 0:
        return "no calibration anchors"
    if n_test == 0:
        return "no test anchors"
    return ""


_calibrate = calibrate_quietly


def _infinite_note(cp, alpha: float) -> str:
    """The note of a row whose threshold (or a Mondrian bin's) is infinite ("" otherwise):
    too few calibration scores for ``alpha``, so every test region is the whole space and the
    coverage of 1 means nothing."""
    from egocp.conformal import alpha_fraction

    need = int(np.ceil(1 / float(alpha_fraction(alpha)))) - 1
    if getattr(cp, "q_by_bin_", None):
        bad = {b: cp.n_by_bin_[b] for b, q in cp.q_by_bin_.items() if np.isinf(q)}
        if bad:
            return (f"infinite threshold in Mondrian bin(s) {', '.join(map(str, bad))} "
                    f"({', '.join(map(str, bad.values()))} calibration scores; alpha={alpha:g} needs {need})")
        return ""
    if cp.q_hat_ is not None and np.isinf(cp.q_hat_):
        return (f"infinite threshold: {cp.n_cal_} calibration scores are too few for alpha={alpha:g} "
                f"(needs {need}); coverage 1 is vacuous")
    return ""


def _notes(*notes) -> str:
    return "; ".join(n for n in notes if n)


def _no_fallback_coverage(covered, fallback) -> float:
    """Coverage over the test frames where the predictor did not fall back (NaN if none)."""
    keep = ~np.asarray(fallback, dtype=bool)
    return float(np.asarray(covered, dtype=bool)[keep].mean()) if keep.any() else float("nan")


def _quartile_note(n_test: int) -> str:
    """The note of a computed row whose test frames are too few for a top quartile."""
    return "fewer than 4 test anchors: the top quartile is empty (Q4 is NaN)" if n_test < 4 else ""


def _nan_row(columns, **known) -> dict:
    return {**{c: float("nan") for c in columns}, **known}


#: The metric columns of one adaptive-table row (see :func:`_cp_row`).
_CP_METRICS = ("coverage", "q4_own", "q4_identity", "q4_sigma", "q4_displacement", "radius_median",
               "radius_deg_median", "radius_trans_median")


def _split_arrays(participants: dict, cells: dict, pids, name: str, k: int, features: bool = True) -> dict:
    """Per-anchor arrays of the given participants for one predictor and horizon, from the
    anchor table's cells: ``score`` (geodesic), ``disp``, and the kinematic ``feat`` and
    ``leaky`` features (with ``features``); ``rows`` is the anchor-table slice itself."""
    rows = anchor_cell(cells, pids, name, k)
    out = {"rows": rows, "score": rows["score_geodesic"].to_numpy(float),
           "disp": rows["displacement"].to_numpy(float)}
    if features:
        out["feat"] = anchor_features(participants, rows)
        out["leaky"] = anchor_features(participants, rows, leaky=True)
    return out


def _models_for(models, predictor: str):
    """The difficulty models of one predictor: ``models`` itself, or its entry where ``models``
    is ``{predictor: DifficultyModels}`` (models trained on each predictor's own scores)."""
    if not isinstance(models, dict):
        return models
    if predictor not in models:
        raise KeyError(f"models: none trained for predictor {predictor!r} (have {sorted(models)})")
    return models[predictor]


def available_methods(models) -> tuple:
    """:data:`ADAPTIVE_METHODS` that ``models`` can run: ``pooled`` only where the models
    were trained with ``pooled_sources``, ``quantile`` only where with a ``quantile_level`` (every entry's, for one model set per predictor)."""
    sets = list(models.values()) if isinstance(models, dict) else [models]
    have = {name: all(getattr(m, name, None) is not None for m in sets) for name in ("pooled", "quantile")}
    return tuple(m for m in ADAPTIVE_METHODS if have.get(m, True))


def _check_methods(methods, backbone):
    from egocp.study.methods import METHODS

    unknown = set(methods) - set(METHODS)
    if unknown:
        raise ValueError(f"methods: unknown {sorted(unknown)}; choose from {tuple(METHODS)}")
    if "stage1" in methods and backbone is None:
        raise ValueError("backbone: the stage1 method needs the image backbone")


def _with_score(cal: dict, test: dict, kind: str) -> tuple[dict, dict, float]:
    """``cal`` and ``test`` of :func:`_split_arrays` with ``score`` of the given kind, and its
    ``w_rot``: 1 for the geodesic score, :func:`egocp.geometry.balanced_rotation_weight` fitted on the
    calibration rows for ``"balanced"``."""
    if kind == "geodesic":
        return cal, test, 1.0
    if kind != "balanced":
        raise ValueError(f"scores: the adaptive methods take 'geodesic' or 'balanced', got {kind!r}")
    w = balanced_rotation_weight(*anchor_errors(cal["rows"]))
    return ({**cal, "score": score_values(cal["rows"], kind, w)},
            {**test, "score": score_values(test["rows"], kind, w)}, w)


def _calibration_rows(method: str, kind: str, w_rot: float, cal: dict, obj, bridge_cal) -> pd.DataFrame:
    """The calibration rows one method used, with the sigma it gave them (no region: ``radius``
    NaN, ``covered`` missing)."""
    idx = obj.calibration_positions
    sub = cal["rows"].iloc[idx]
    sigma = obj.calibration_sigma
    nan = np.full(len(idx), np.nan)
    return pd.DataFrame({
        "method": method, "role": "calibration", "score": kind, "w_rot": w_rot,
        "participant": sub["participant"].to_numpy(), "video": sub["video"].to_numpy(),
        "anchor": sub["anchor"].to_numpy(), "fallback": sub["fallback"].to_numpy(bool),
        "score_geodesic": sub["score_geodesic"].to_numpy(float), "score_value": cal["score"][idx],
        "displacement": cal["disp"][idx], "bridge_sigma": bridge_cal[idx],
        "sigma": nan if sigma is None else np.asarray(sigma, float), "radius": nan, "radius_deg": nan,
        "radius_trans": nan, "covered": pd.array([pd.NA] * len(idx), dtype="boolean")})


def _source_rows(participants: dict, cells: dict, models, predictor: str, k: int) -> dict | None:
    """The source participant's rows of one predictor and horizon (what the methods that fit
    their own sigma model train on), or None where the data do not hold it."""
    source = getattr(models, "source", None)
    if source is None or source not in participants:
        return None
    try:
        rows = _split_arrays(participants, cells, [source], predictor, k)
    except (KeyError, ValueError):
        return None
    return rows if len(rows["score"]) else None


def _split_regions(participants, cal, test, models, backbone, methods, alpha, stage1_stride, k, kind="geodesic",
                   calibration: bool = False, train: dict | None = None):
    """Every method's per-frame regions on one split, as one DataFrame (``role`` ``"test"``;
    with ``calibration`` also the calibration rows each method used, ``role``
    ``"calibration"``), and per-method facts."""
    from egocp.conformal import region_size

    cal, test, w_rot = _with_score(cal, test, kind)
    rows = test["rows"]
    bridge_test = models.bridge.sigma(test["feat"])
    bridge_cal = models.bridge.sigma(cal["feat"]) if calibration else None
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
            "score_value": test["score"][idx],
            "displacement": test["disp"][idx], "bridge_sigma": bridge_test[idx],
            "sigma": np.full(len(idx), np.nan) if sigma is None else sigma,
            "radius": radius, "radius_deg": np.broadcast_to(size.rotation_deg, idx.shape).astype(float),
            "radius_trans": np.broadcast_to(size.translation, idx.shape).astype(float),
            "covered": pd.array(test["score"][idx] <= radius, dtype="boolean")}))
        if calibration and len(obj.calibration_positions):   # the oracle calibration uses none of them
            parts.append(_calibration_rows(method, kind, w_rot, cal, obj, bridge_cal))
        n_cal = region.n_cal
        note = _infinite_note(cp, alpha)
        unbounded = int(np.isinf(radius).sum())
        if unbounded and not note:   # per-frame thresholds (weighted CP): some regions are the whole space
            note = f"{method}: unbounded region for {unbounded} of {len(radius)} test frames"
        facts[method] = {"n_cal": n_cal, "w_rot": w_rot, "note": note, "provenance": obj.provenance, **extra}
    return pd.concat(parts, ignore_index=True), facts


def adaptive_regions(participants: dict, predictions: dict, models, split, predictor: str, k: int,
                     backbone=None, methods=None, alpha: float = 0.1, stage1_stride: int = 1,
                     anchors: pd.DataFrame | None = None, score: str = "geodesic") -> pd.DataFrame:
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
    why = _unusable(len(cal["score"]), len(test["score"]))
    if why:
        raise ValueError(f"split {split}, {predictor} k={k}: {why}")
    m = _models_for(models, predictor)
    train = _source_rows(participants, cells, m, predictor, int(k))
    return _split_regions(participants, cal, test, m, backbone, methods, alpha, stage1_stride, int(k),
                          score, train=train)[0].assign(sigma_from=getattr(m, "predictor", "const-vel"))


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
           "coverage_no_fallback": _no_fallback_coverage(covered, regions["fallback"]),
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


def adaptive_table(participants: dict, predictions: dict, models, backbone=None, splits=None, ks=(10, 20, 30),
                   methods=None, alpha: float = 0.1, stage1_stride: int = 1,
                   progress: bool = True, anchors: pd.DataFrame | None = None,
                   scores=("geodesic",)) -> pd.DataFrame:
    """The adaptive-CP table: one row per (split, predictor, k, method, score).

    The table of :func:`adaptive_study` (which also returns the per-frame regions it
    summarises); the parameters and columns are documented there.
    """
    return adaptive_study(participants, predictions, models, backbone, splits, ks, methods, alpha, stage1_stride,
                          progress, anchors, scores)[0]


def adaptive_study(participants: dict, predictions: dict, models, backbone=None, splits=None, ks=(10, 20, 30),
                   methods=None, alpha: float = 0.1, stage1_stride: int = 1,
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
        Subset of :data:`ADAPTIVE_METHODS`; default every method the models can run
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
            why = _unusable(len(cal["score"]), len(test["score"]))
            if not why and kind == "balanced":
                try:
                    balanced_rotation_weight(*anchor_errors(cal["rows"]))
                except ValueError as exc:
                    why = str(exc)
            if why:
                rows += [_nan_row(_CP_METRICS, split=split, predictor=pname, backend=backend, k=k, method=m,
                                  score=kind, n_cal=len(cal["score"]), n_test=len(test["score"]), note=why)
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
                if "mondrian_bins" in fact:
                    row["mondrian_bins"] = fact["mondrian_bins"]
                rows.append({"split": split, "predictor": pname, "backend": backend, "k": k, **row,
                             "note": _notes(fact["note"], _quartile_note(row["n_test"])), "w_rot": fact["w_rot"],
                             "sigma_from": getattr(m, "predictor", "const-vel")})
    table = pd.DataFrame(rows)
    if "mondrian_bins" not in table:            # one column set and order whichever methods ran
        table["mondrian_bins"] = np.nan
    for col in ("w_rot", "sigma_from", "fallback_rate", "coverage_no_fallback", "unbounded_fraction"):
        if col not in table:
            table[col] = np.nan
    first = ["split", "predictor", "backend", "k", "method", "score", "n_cal", "n_test", *_CP_METRICS, "note"]
    last = ["w_rot", "sigma_from", "mondrian_bins", "fallback_rate", "coverage_no_fallback", "unbounded_fraction"]
    spread = [c for c in table.columns if c.endswith(("_lo", "_hi")) or c.startswith(("q4c_", "vs_std_"))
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
        fallback_rate, coverage_no_fallback``.
    """
    cal_disp = None
    if "role" in regions:
        cal_disp = regions.loc[regions["role"] == "calibration", "displacement"].to_numpy(float)
        regions = regions[regions["role"] == "test"]
    method = str(regions["method"].iloc[0]) if method is None else method
    return _summary_row(method, regions, int(regions["n_cal"].iloc[0]), cal_disp)


# -- the coverage gap (within participant) and geodesic vs Euclidean scores ------------

_GAP_METRICS = ("threshold", "coverage", "q4_own", "q4_identity", "q4_displacement", "radius_trans")


def gap_table(participants, predictions, ks=(10, 20, 30), alpha: float = 0.1,
              progress: bool = True, anchors: pd.DataFrame | None = None) -> pd.DataFrame:
    """Within-participant standard CP: one row per (participant, predictor, k).

    ``participants`` and ``predictions`` may be names only (or ``None``: every one the table
    holds) where ``anchors`` is given: the table then is a group-by over the stored spine,
    the backends read from its ``backend`` column.

    Each participant's anchors in chronological order (videos in id order); the first half
    calibrates, the second half tests (DESIGN §5), with the test anchors within ``k`` frames
    of the last calibration anchor left out (``role == "guard"``, counted in ``n_guard``): the
    ``role`` column of the anchor table, which ``anchors`` passes in when the caller has it
    (computed otherwise, with the guard).

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, backend, k, n_cal, n_test, n_fallback, threshold,
        coverage, q4_own, q4_identity, q4_displacement, radius_trans`` (the region's
        translation bound, scene units), ..., ``radius_deg`` (its rotation bound, degrees; with
        the paper's weights 180 wherever the threshold exceeds pi scene units): ``q4_own`` is the
        paper's Q4 (top quartile of test frames by their own score; for standard CP it
        equals ``q4_identity``), ``q4_displacement`` the honest conditional coverage in the
        top quartile of true camera displacement, known before the outcome. ``note`` is empty,
        or says why values are NaN (``"no calibration anchors"``, ``"no test anchors"``) or
        that the threshold is infinite (a coverage of 1 that means nothing).
        ``fallback_rate`` is the fraction of the cell's anchors where the predictor fell back
        to const-vel, ``coverage_no_fallback`` the test coverage over the frames where it did
        not (what the predictor's own estimates achieve). ``<metric>_lo``/``<metric>_hi``:
        the 95% block-bootstrap interval of ``coverage``, ``q4_own`` and ``q4_displacement``
        (blocks of ``block_frames`` video frames of the test half, the calibration fixed:
        :mod:`egocp.study.uncertainty`); ``q4c_displacement`` the coverage of the test frames
        above the calibration frames' 75th percentile of displacement (edges known before any
        test outcome), with its interval. ``coverage_resplit_mean/_lo/_hi`` and
        ``q4c_displacement_resplit_mean/_lo/_hi``: the mean and the central 95% of the same
        statistics over ``n_resplits`` random halves made of whole blocks of video frames
        (:func:`egocp.study.uncertainty.block_resplits`, a ``k``-frame guard at every
        boundary between the halves): how much the one chronological split's numbers depend
        on where the halves fall.
    """
    from egocp.conformal import SplitCP, q4_identity, region_size, stratified_coverage
    from egocp.study.uncertainty import CellResamples, resplit_spread

    anchors = anchor_table(participants, predictions, ks) if anchors is None else anchors
    cells, backends = anchor_cells(anchors), _backends(predictions, anchors)
    rows = []
    names = _names(predictions, anchors, "predictor")
    jobs = [(pid, name, int(k)) for pid in _names(participants, anchors, "participant") for name in names for k in ks]
    for pid, name, k in tqdm(jobs, desc="gap table", disable=not progress):
        cell = anchor_cell(cells, pid, name, k)
        is_cal = (cell["role"] == "calibration").to_numpy()
        is_test = (cell["role"] == "test").to_numpy()          # guard anchors are in neither half
        s = cell["score_geodesic"].to_numpy(float)
        disp = cell["displacement"].to_numpy(float)
        fb = cell["fallback"].to_numpy(bool)
        n_fallback = int(fb.sum())
        cal, test = s[is_cal], s[is_test]
        backend = backends.get((name, k))
        why = _unusable(len(cal), len(test))
        if why:
            rows.append(_nan_row(_GAP_METRICS, participant=pid, predictor=name, backend=backend, k=k,
                                 n_cal=len(cal), n_test=len(test), n_fallback=n_fallback,
                                 note=why, fallback_rate=n_fallback / max(len(s), 1),
                                 coverage_no_fallback=float("nan"), n_guard=int((~is_cal & ~is_test).sum())))
            continue
        cp = _calibrate(SplitCP(alpha), cal)
        covered = cp.covers(test)
        cov = float(covered.mean())
        spread = CellResamples(cell["anchor"].to_numpy()[is_test], cell["video"].to_numpy()[is_test],
                               {"own": test, "displacement": disp[is_test]},
                               {"displacement": float(np.quantile(disp[is_cal], 0.75))})
        rows.append({
            "participant": pid, "predictor": name, "backend": backend, "k": k, "n_cal": len(cal),
            "n_test": len(test), "n_fallback": n_fallback, "threshold": cp.q_hat_,
            "coverage": cov, "q4_own": float(stratified_coverage(covered, test).coverage.iloc[-1]),
            "q4_identity": q4_identity(cov),
            "q4_displacement": float(stratified_coverage(covered, disp[is_test]).coverage.iloc[-1]),
            "radius_trans": float(region_size(cp.q_hat_).translation),
            "note": _notes(_infinite_note(cp, alpha), _quartile_note(len(test))),
            "fallback_rate": n_fallback / max(len(s), 1),
            "coverage_no_fallback": _no_fallback_coverage(covered, fb[is_test]),
            "n_guard": int((~is_cal & ~is_test).sum()),
            "radius_deg": float(region_size(cp.q_hat_).rotation_deg),
            **spread.intervals(covered), "block_frames": spread.block_frames,
            **resplit_spread(s, disp, cell["anchor"].to_numpy(), cell["video"].to_numpy(), k, alpha),
        })
    table = pd.DataFrame(rows)
    if "radius_deg" not in table:
        table["radius_deg"] = np.nan
    return table


def within_participant_regions(anchors: pd.DataFrame, alpha: float = 0.1) -> pd.DataFrame:
    """Every anchor with the threshold of its within-participant standard CP and its covered flag.

    Parameters
    ----------
    anchors : pandas.DataFrame
        An anchor table (:func:`anchor_table`).
    alpha : float

    Returns
    -------
    pandas.DataFrame
        ``anchors`` plus ``threshold`` (the cell's conformal threshold on the geodesic score,
        calibrated on its ``role == "calibration"`` rows; ``inf`` where they are too few, NaN
        where there are none) and ``covered`` (``score_geodesic <= threshold``; meaningful on
        the test rows, which :func:`gap_table` summarises).
    """
    from egocp.conformal import SplitCP

    out = anchors.copy()
    out["threshold"] = np.nan
    for _, rows in anchors.groupby(["participant", "predictor", "k"], sort=False):
        cal = rows.loc[rows.role == "calibration", "score_geodesic"].to_numpy(float)
        if len(cal):
            with warnings.catch_warnings():   # an infinite threshold is reported by the tables' notes
                warnings.simplefilter("ignore")
                out.loc[rows.index, "threshold"] = SplitCP(alpha).calibrate(cal).q_hat_
    out["covered"] = out["score_geodesic"] <= out["threshold"]
    return out


def quartile_coverage(rows: pd.DataFrame, stratifiers: dict, by=("participant", "predictor", "k")) -> pd.DataFrame:
    """Coverage per quartile of each stratifier, per group of rows.

    Parameters
    ----------
    rows : pandas.DataFrame
        Rows with a boolean ``covered`` column (e.g. the test rows of
        :func:`within_participant_regions`).
    stratifiers : dict of str to str
        ``{label: column}``, e.g. ``{"own score": "score_geodesic", "displacement": "displacement"}``.
    by : sequence of str
        The grouping columns.

    Returns
    -------
    pandas.DataFrame
        ``*by, stratifier, quartile (1-4), n, coverage``.
    """
    from egocp.conformal import stratified_coverage

    out = []
    for key, g in rows.groupby(list(by), sort=False):
        key = key if isinstance(key, tuple) else (key,)
        for label, col in stratifiers.items():
            sc = stratified_coverage(g["covered"].to_numpy(bool), g[col].to_numpy(float))
            out += [{**dict(zip(by, key)), "stratifier": label, "quartile": int(r.bin), "n": int(r.n),
                     "coverage": float(r.coverage)} for r in sc.itertuples()]
    return pd.DataFrame(out, columns=[*by, "stratifier", "quartile", "n", "coverage"])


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


GEO_SPLIT = ("P06", ("P07", "P08"))
#: The scores of Table 2: the paper's three, and the geodesic score with the balanced rotation weight.
GEO_SCORES = ("geodesic", "balanced", "chordal", "vector")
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


def _geo_intervals(test_rows: pd.DataFrame, cal_rows: pd.DataFrame, test: dict, kinds):
    """The intervals of one Table 2 cell: a function ``(kind, covered) -> dict`` of the
    block-bootstrap intervals of that score's row, every score on the same resamples."""
    from egocp.study.uncertainty import CellResamples, interval_of

    disp = test["displacement"]
    res = CellResamples(test_rows["anchor"].to_numpy(), test_rows["video"].to_numpy(),
                        {**{f"own_{kind}": test[kind] for kind in kinds}, "displacement": disp},
                        {"displacement": float(np.quantile(cal_rows["displacement"].to_numpy(float), 0.75))})
    geo_top, geo_mean = res.top("own_geodesic"), res.top_means("own_geodesic", disp)

    def spread(kind: str, covered) -> dict:
        ci = res.intervals(covered)
        out = {"coverage_lo": ci["coverage_lo"], "coverage_hi": ci["coverage_hi"],
               "q4_own_lo": ci[f"q4_own_{kind}_lo"], "q4_own_hi": ci[f"q4_own_{kind}_hi"],
               "q4_displacement_lo": ci["q4_displacement_lo"], "q4_displacement_hi": ci["q4_displacement_hi"],
               "q4c_displacement": ci["q4c_displacement"], "q4c_displacement_lo": ci["q4c_displacement_lo"],
               "q4c_displacement_hi": ci["q4c_displacement_hi"]}
        mine = res.top(f"own_{kind}")
        with np.errstate(invalid="ignore", divide="ignore"):
            overlap = (mine & geo_top).sum(axis=1) / geo_top.sum(axis=1)
            ratio = geo_mean / res.top_means(f"own_{kind}", disp)
        out["overlap_with_geodesic_lo"], out["overlap_with_geodesic_hi"] = interval_of(overlap)
        out["q4_mean_displacement_lo"], out["q4_mean_displacement_hi"] = interval_of(res.top_means(f"own_{kind}", disp))
        out["geodesic_displacement_ratio_lo"], out["geodesic_displacement_ratio_hi"] = interval_of(ratio)
        out["block_frames"] = res.block_frames
        return out

    return spread


def geo_vs_euclidean_table(participants: dict, predictions: dict, ks=(10, 20, 30), alpha: float = 0.1,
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
        ``<metric>_lo``/``<metric>_hi``: 95% block-bootstrap intervals (blocks of
        ``block_frames`` video frames of the test rows within each video, the calibration
        fixed, every score of a cell on the same resamples) of ``coverage, q4_own,
        q4_displacement, q4c_displacement`` (frames above the calibration frames' 75th
        percentile of displacement), ``overlap_with_geodesic``, ``q4_mean_displacement`` and
        ``geodesic_displacement_ratio`` (the ratio within each resample: paired).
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
    jobs = [(name, int(k)) for name in _names(predictions, anchors, "predictor") for k in ks]
    for name, k in tqdm(jobs, desc="geodesic vs euclidean", disable=not progress):
        cal_rows = anchor_cell(cells, cal_pid, name, k)
        test_rows = anchor_cell(cells, list(test_pids), name, k)
        why = _unusable(len(cal_rows), len(test_rows))
        weights = {kind: 1.0 for kind in kinds}
        if not why and "balanced" in kinds:
            try:
                weights["balanced"] = balanced_rotation_weight(*anchor_errors(cal_rows))
            except ValueError as exc:
                why = str(exc)
        if why:
            rows += [_nan_row(_GEO_METRICS + _EXTENT_COLUMNS, predictor=name, k=k, score=kind, n_cal=len(cal_rows),
                              n_test=len(test_rows), note=why) for kind in kinds]
            continue
        cal = {kind: score_values(cal_rows, kind, weights[kind]) for kind in kinds}
        test = {kind: score_values(test_rows, kind, weights[kind]) for kind in kinds}
        test["displacement"] = test_rows["displacement"].to_numpy(float)
        top = {kind: quantile_bins(test[kind], 4) == 3 for kind in kinds}
        spread = _geo_intervals(test_rows, cal_rows, test, kinds)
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
                "note": _notes(_infinite_note(cp, alpha), _quartile_note(len(test[kind])), extent_note),
                "fallback_rate": float(test_rows["fallback"].to_numpy(bool).mean()),
                "coverage_no_fallback": _no_fallback_coverage(covered, test_rows["fallback"].to_numpy(bool)),
                "threshold": threshold, "radius_deg": deg, "radius_trans": trans, "w_rot": weights[kind],
                **spread(kind, covered),
            })
            bins = quantile_bins(test[kind], 4)
            for q in range(4):
                m = bins == q
                qrows.append({"predictor": name, "k": k, "score": kind, "quartile": q + 1,
                              "mean_displacement": float(test["displacement"][m].mean()) if m.any() else float("nan"),
                              "n": int(m.sum())})
    return pd.DataFrame(rows), pd.DataFrame(qrows)
