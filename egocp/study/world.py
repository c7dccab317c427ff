"""Is the synthetic world a fair stand-in for real video? Its statistics against measured targets.

A synthetic kitchen is only worth studying where it moves and looks like real egocentric
video. This module holds the targets, measured on real recordings at 30 frames/s (docs/data.md),
and the checks that ``egocp reproduce`` writes into ``results/run.json`` and that
``notebooks/00_data.ipynb`` shows:

=====================  ==========================================================================
check                  target
=====================  ==========================================================================
motion (High)          angular speed median 10-40 deg/s, p99 <= 300; const-vel rotation error at
                       k = 10 median 2.5-12 deg
motion (Low)           angular speed median 4-20 deg/s; const-vel rotation error at k = 10 median
                       1-5 deg
head-worn reference    every participant's p90 angular speed (consecutive frames, all its videos
                       pooled) within [0.5x, 2x] of the Quest traj1 OptiTrack ground truth's
                       (45.7 deg/s, so 22.9-91.4 deg/s)
ordering               median const-vel calibration score at k = 10: P06 the highest of all, then
                       P08, then P07 (the paper's named values 141.1, 112.7, 86.2); every High
                       median at least twice every Low one; "High if > 50" gives the paper's groups
fallbacks              LightGlue <= 10% of anchors at k = 10 and <= 20% at k = 30; SIFT <= 15% and
                       <= 30%; MonoDepth2 no more than LightGlue at each k
accuracy               median rotation error where a visual predictor did not fall back <= 1 deg
                       at k = 10
=====================  ==========================================================================

Every check is a row ``check, subject, value, target, ok`` so that a table, a sentence of the
notebook or a line of ``run.json`` is computed from the same numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from egocp.data.motion_stats import motion_statistics, resample_trajectory
from egocp.data.trajectories import Trajectory, read_kitti, read_tum
from egocp.geometry import rotation_angle

__all__ = ["MOTION_TARGETS", "FALLBACK_TARGETS", "ROTATION_TARGET_DEG", "PAPER_ORDER", "REAL_TRAJECTORIES",
           "HEAD_WORN_REFERENCE", "HEAD_WORN_P90_DEG_S", "HEAD_WORN_BAND", "head_worn_checks",
           "real_trajectories", "participant_motion", "motion_checks", "ordering_checks", "predictor_accuracy",
           "predictor_checks", "world_checks", "checks_summary", "motion_comparison", "head_motion_table", "HEAD_MOTION_COLUMNS", "displacement_coverage_table",
           "fallback_by_activity"]

#: Per group: statistic of :func:`~egocp.data.motion_stats.motion_statistics` -> (low, high).
#: The p90 angular speed of every participant is held against the real head-worn reference
#: instead (:data:`HEAD_WORN_P90_DEG_S`, :func:`head_worn_checks`).
MOTION_TARGETS = {
    "High": {"angular_median": (10.0, 40.0), "angular_p99": (0.0, 300.0), "cv_rot_median_10": (2.5, 12.0)},
    "Low": {"angular_median": (4.0, 20.0), "cv_rot_median_10": (1.0, 5.0)},
}
#: Per predictor and horizon: the largest fallback fraction over all participants' anchors.
FALLBACK_TARGETS = {"lightglue": {10: 0.10, 30: 0.20}, "sift": {10: 0.15, 30: 0.30}}
#: Per horizon: the largest median rotation error (deg) of a visual predictor's non-fallback anchors.
ROTATION_TARGET_DEG = {10: 1.0}
#: The paper's three hardest participants, hardest first (median scores 141.1, 112.7, 86.2).
PAPER_ORDER = ("P06", "P08", "P07")
#: The paper's High group (the rest are Low).
PAPER_HIGH = ("P01", "P06", "P07", "P08", "P10", "P12")

#: Real trajectories of ``shared/data/real`` used for comparison: file -> (label, reader, rate in Hz).
REAL_TRAJECTORIES = {
    "tum_fr1_xyz_groundtruth.txt": ("TUM fr1/xyz (handheld)", "tum", None),
    "tum_fr2_desk_groundtruth.txt": ("TUM fr2/desk (handheld)", "tum", None),
    "quest_traj1_groundtruth.txt": ("Quest traj1 gt (head-worn)", "tum", None),
    "kitti_00_groundtruth.txt": ("KITTI 00 (car, 10 Hz)", "kitti", 10.0),
}

#: The real head-worn trajectory the synthetic participants' head speed is held against: the
#: OptiTrack ground truth of the Quest 2 traj1 run (an industrial robot replaying a recorded human
#: VR-game head trajectory), a file of :data:`REAL_TRAJECTORIES`.
HEAD_WORN_REFERENCE = "quest_traj1_groundtruth.txt"
#: p90 angular speed (deg/s) of :data:`HEAD_WORN_REFERENCE` between consecutive frames at 30
#: frames/s (:func:`~egocp.data.motion_stats.motion_statistics` of its resampling by
#: :func:`real_trajectories`).
HEAD_WORN_P90_DEG_S = 45.7
#: Every participant's p90 angular speed must lie within these factors of :data:`HEAD_WORN_P90_DEG_S`.
HEAD_WORN_BAND = (0.5, 2.0)

_MOTION_LABELS = {"angular_median": "angular speed median [deg/s]", "angular_p90": "angular speed p90 [deg/s]",
                  "angular_p99": "angular speed p99 [deg/s]", "cv_rot_median_10": "const-vel rotation error k=10 [deg]"}


def real_trajectories(folder, fps: float = 30.0, files=None) -> dict:
    """The real trajectories of :data:`REAL_TRAJECTORIES` found in ``folder``, at ``fps``.

    Parameters
    ----------
    folder : str or Path
        Where the files are (``shared/data/real`` in the project workspace).
    fps : float
        Rate they are resampled to.
    files : iterable of str, optional
        Only these file names of :data:`REAL_TRAJECTORIES` (default every one).

    Returns
    -------
    dict of str to Video
        Label -> resampled video (metres); empty where the folder or the files are absent.
    """
    folder = Path(folder)
    out = {}
    chosen = set(REAL_TRAJECTORIES) if files is None else set(files)
    for name, (label, kind, rate) in REAL_TRAJECTORIES.items():
        path = folder / name
        if name not in chosen:
            continue
        if not path.is_file():
            continue
        traj = read_tum(path) if kind == "tum" else read_kitti(path)
        if rate is not None:
            traj = Trajectory(np.arange(len(traj)) / rate, traj.poses)
        out[label] = resample_trajectory(traj, fps, max_gap=0.1 if rate is None else 1.5 / rate, video_id=label)
    return out


def participant_motion(dataset: dict, groups: dict, fps: float = 30.0, length_unit_mm: float = 1.0,
                       horizons=(10, 20, 30)) -> pd.DataFrame:
    """:func:`~egocp.data.motion_stats.motion_statistics` of every participant, one row each.

    Parameters
    ----------
    dataset : dict of str to Participant
    groups : dict of str to str
        Participant -> ``"High"`` or ``"Low"``.
    length_unit_mm : float
        Millimetres per scene unit (the synthetic set's ``score_unit_mm``).

    Returns
    -------
    pandas.DataFrame
        ``source, group`` and the statistics (deg/s, mm/s, deg, mm).
    """
    rows = [{"source": pid, "group": groups.get(pid), **motion_statistics(part, fps, horizons, length_unit_mm)}
            for pid, part in dataset.items()]
    return pd.DataFrame(rows)


def _row(check, subject, value, target, ok) -> dict:
    return {"check": check, "subject": subject, "value": value, "target": target,
            "ok": bool(ok) if ok is not None else None}


def motion_checks(motion: pd.DataFrame) -> pd.DataFrame:
    """One row per (participant, targeted statistic) of :data:`MOTION_TARGETS`."""
    rows = []
    for r in motion.itertuples(index=False):
        for stat, (lo, hi) in MOTION_TARGETS.get(r.group, {}).items():
            v = float(getattr(r, stat))
            target = f"<= {hi:g}" if lo == 0 else f"{lo:g}-{hi:g}"
            rows.append(_row(f"motion: {_MOTION_LABELS[stat]}", f"{r.source} ({r.group})", v, target,
                             np.isfinite(v) and lo <= v <= hi))
    return pd.DataFrame(rows, columns=["check", "subject", "value", "target", "ok"])


def head_worn_checks(motion: pd.DataFrame) -> pd.DataFrame:
    """One row per participant: its p90 angular speed within :data:`HEAD_WORN_BAND` of the real
    head-worn reference (:data:`HEAD_WORN_P90_DEG_S`).

    Parameters
    ----------
    motion : pandas.DataFrame
        :func:`participant_motion` (``source, group, angular_p90`` in deg/s over consecutive
        frames at 30 frames/s, every video of the participant pooled).
    """
    lo, hi = (f * HEAD_WORN_P90_DEG_S for f in HEAD_WORN_BAND)
    rows = [_row("motion: p90 angular speed within [0.5x, 2x] of the head-worn reference [deg/s]",
                 f"{r.source} ({r.group})", float(r.angular_p90), f"{lo:.1f}-{hi:.1f}",
                 bool(np.isfinite(r.angular_p90) and lo <= r.angular_p90 <= hi))
            for r in motion.itertuples(index=False) if r.group != "real"]
    return pd.DataFrame(rows, columns=["check", "subject", "value", "target", "ok"])


def ordering_checks(rule: pd.DataFrame) -> pd.DataFrame:
    """The participants' ordering by median const-vel calibration score, as in the paper.

    Parameters
    ----------
    rule : pandas.DataFrame
        :func:`egocp.study.protocol.motion_groups` (``participant, median_calibration_score, group``).
    """
    med = rule.set_index("participant").median_calibration_score.astype(float)
    rows = []
    present = [p for p in PAPER_ORDER if p in med.index]
    if len(present) == len(PAPER_ORDER) and len(med) == 12:
        ranked = med.sort_values(ascending=False).index.tolist()
        for rank, pid in enumerate(PAPER_ORDER, start=1):
            mine = ranked.index(pid) + 1
            rows.append(_row("ordering: rank by median const-vel score (k=10)", pid, float(mine), f"{rank}",
                             mine == rank))
    high = [p for p in PAPER_HIGH if p in med.index]
    low = [p for p in med.index if p not in PAPER_HIGH]
    if high and low:
        ratio = float(med[high].min() / med[low].max())
        rows.append(_row("ordering: lowest High median / highest Low median", "all", ratio, ">= 2", ratio >= 2))
    rule_high = set(rule.loc[rule.group == "High", "participant"])
    rows.append(_row("ordering: 'High if median > 50' gives the paper's groups", "all",
                     float(len(rule_high ^ set(high))), "0 disagreements", rule_high == set(high)))
    return pd.DataFrame(rows, columns=["check", "subject", "value", "target", "ok"])


def predictor_accuracy(predictions) -> pd.DataFrame:
    """Fallback rate and accuracy of every predictor at every horizon, over all its anchors.

    Parameters
    ----------
    predictions : dict or pandas.DataFrame
        ``{predictor: {(video id, k): Prediction}}``, or the per-anchor table that summarises
        them (``results/anchors.parquet``: its ``rot_err_deg``, ``centre_err`` and
        ``fallback`` columns), which gives the same numbers without the predictions.

    Returns
    -------
    pandas.DataFrame
        ``predictor, backend, k, anchors, fallback`` (fraction), ``rot_median_deg`` and
        ``centre_median`` (scene units) over the non-fallback anchors, ``rot_median_all_deg``
        over all anchors.
    """
    if isinstance(predictions, pd.DataFrame):
        return _accuracy_of_anchors(predictions)
    rows = []
    for name, preds in predictions.items():
        by_k: dict = {}
        for (_, k), p in preds.items():
            by_k.setdefault(int(k), []).append(p)
        for k in sorted(by_k):
            ps = by_k[k]
            fb = np.concatenate([p.fallback for p in ps]) if ps else np.zeros(0, bool)
            rot = np.concatenate([np.degrees(rotation_angle(p.true.R, p.pred.R, check=False)) for p in ps if len(p)]
                                 or [np.zeros(0)])
            cen = np.concatenate([np.linalg.norm(p.true.c - p.pred.c, axis=1) for p in ps if len(p)] or [np.zeros(0)])
            ok = ~fb
            rows.append({"predictor": name, "backend": ", ".join(sorted({p.backend for p in ps})), "k": k,
                         "anchors": int(len(fb)), "fallback": float(fb.mean()) if len(fb) else float("nan"),
                         "rot_median_deg": float(np.median(rot[ok])) if ok.any() else float("nan"),
                         "centre_median": float(np.median(cen[ok])) if ok.any() else float("nan"),
                         "rot_median_all_deg": float(np.median(rot)) if len(rot) else float("nan")})
    return pd.DataFrame(rows, columns=["predictor", "backend", "k", "anchors", "fallback", "rot_median_deg",
                                       "centre_median", "rot_median_all_deg"])


def _accuracy_of_anchors(anchors: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (name, k), g in anchors.groupby(["predictor", "k"], sort=False):
        fb = g["fallback"].to_numpy(bool)
        rot, cen, ok = g["rot_err_deg"].to_numpy(float), g["centre_err"].to_numpy(float), ~fb
        rows.append({"predictor": name, "backend": ", ".join(sorted(set(g["backend"]))), "k": int(k),
                     "anchors": int(len(fb)), "fallback": float(fb.mean()) if len(fb) else float("nan"),
                     "rot_median_deg": float(np.median(rot[ok])) if ok.any() else float("nan"),
                     "centre_median": float(np.median(cen[ok])) if ok.any() else float("nan"),
                     "rot_median_all_deg": float(np.median(rot)) if len(rot) else float("nan")})
    return pd.DataFrame(rows, columns=["predictor", "backend", "k", "anchors", "fallback", "rot_median_deg",
                                       "centre_median", "rot_median_all_deg"])


def predictor_checks(accuracy: pd.DataFrame) -> pd.DataFrame:
    """Fallback and accuracy targets for the predictors in ``accuracy`` (:func:`predictor_accuracy`)."""
    rows = []
    acc = accuracy.set_index(["predictor", "k"])
    for r in accuracy.itertuples(index=False):
        if r.predictor == "const-vel":
            continue
        limit = FALLBACK_TARGETS.get(r.predictor, {}).get(int(r.k))
        if limit is not None:
            rows.append(_row("fallbacks: fraction of anchors", f"{r.predictor} k={r.k}", r.fallback,
                             f"<= {limit:.0%}", r.fallback <= limit))
        if r.predictor == "monodepth2" and ("lightglue", r.k) in acc.index:
            lg = float(acc.loc[("lightglue", r.k), "fallback"])
            rows.append(_row("fallbacks: MonoDepth2 no more than LightGlue", f"monodepth2 k={r.k}", r.fallback,
                             f"<= {lg:.1%} (LightGlue)", r.fallback <= lg + 1e-12))
        rot_limit = ROTATION_TARGET_DEG.get(int(r.k))
        if rot_limit is not None:
            rows.append(_row("accuracy: median rotation error without fallback [deg]", f"{r.predictor} k={r.k}",
                             r.rot_median_deg, f"<= {rot_limit:g}",
                             bool(np.isfinite(r.rot_median_deg) and r.rot_median_deg <= rot_limit)))
    return pd.DataFrame(rows, columns=["check", "subject", "value", "target", "ok"])


def world_checks(motion: pd.DataFrame | None = None, rule: pd.DataFrame | None = None,
                 accuracy: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every check that applies to what is given, one row each (see the module table)."""
    parts = [f(x) for f, x in ((motion_checks, motion), (head_worn_checks, motion), (ordering_checks, rule),
                                (predictor_checks, accuracy)) if x is not None]
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame(columns=["check", "subject", "value", "target", "ok"])
    return pd.concat(parts, ignore_index=True)


def checks_summary(checks: pd.DataFrame) -> dict:
    """JSON-ready summary of :func:`world_checks`: counts, the failed checks and every row."""
    records = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()}
               for r in checks.to_dict(orient="records")]
    failed = [r for r in records if r["ok"] is False]
    return {"n_checks": len(records), "n_passed": sum(r["ok"] is True for r in records), "n_failed": len(failed),
            "failed": failed, "checks": records}


def motion_comparison(dataset: dict, groups: dict, real: dict | None = None, length_unit_mm: float = 1.0,
                      fps: float = 30.0, horizons=(10, 20, 30)) -> pd.DataFrame:
    """The participants' motion statistics beside those of real trajectories, one row per source.

    Parameters
    ----------
    dataset : dict of str to Participant
    groups : dict of str to str
    real : dict of str to Video, optional
        :func:`real_trajectories` (metres); their rows get the group ``"real"``.
    length_unit_mm : float
        Millimetres per scene unit of ``dataset``.

    Returns
    -------
    pandas.DataFrame
        ``source, group`` and the statistics of :func:`~egocp.data.motion_stats.motion_statistics`.
    """
    rows = participant_motion(dataset, groups, fps, length_unit_mm, horizons)
    if real:
        extra = pd.DataFrame([{"source": name, "group": "real",
                               **motion_statistics(v, fps, horizons, length_unit_mm=1000.0)}
                              for name, v in real.items()])
        rows = pd.concat([rows, extra], ignore_index=True)
    return rows


#: Columns of :func:`head_motion_table` (speeds between consecutive frames at 30 frames/s; rho at
#: each horizon k of the table).
HEAD_MOTION_COLUMNS = ("source", "group", "angular_median", "angular_p90", "linear_median", "linear_p90")


def head_motion_table(motion: pd.DataFrame, horizons=(10, 20, 30)) -> pd.DataFrame:
    """The synthetic participants beside the real trajectories: speed quantiles and how well the
    displacement known at the anchor ranks const-vel's score.

    Parameters
    ----------
    motion : pandas.DataFrame
        :func:`motion_comparison` (participants, then the real trajectories with group ``"real"``).
    horizons : iterable of int
        The horizons k (frames) whose ``rho_displacement_score_<k>`` columns are kept.

    Returns
    -------
    pandas.DataFrame
        :data:`HEAD_MOTION_COLUMNS` (deg/s, mm/s), ``rho_displacement_score_<k>`` per horizon
        (Spearman, :func:`~egocp.data.motion_stats.motion_statistics`) and ``p90_vs_head_worn``
        (``angular_p90 / HEAD_WORN_P90_DEG_S``); one row per source, in ``motion``'s order.
    """
    cols = list(HEAD_MOTION_COLUMNS) + [f"rho_displacement_score_{int(k)}" for k in horizons]
    missing = [c for c in cols if c not in motion.columns]
    if missing:
        raise ValueError(f"motion: missing columns {missing}")
    out = motion[cols].reset_index(drop=True)
    return out.assign(p90_vs_head_worn=out["angular_p90"] / HEAD_WORN_P90_DEG_S)


def displacement_coverage_table(sources: dict, horizons=(10, 30), alpha: float = 0.1, n_splits: int = 20,
                                seed: int = 0, units: dict | None = None) -> pd.DataFrame:
    """Standard CP's coverage by displacement quartile (const-vel, random exchangeable splits)
    for several sources: :func:`~egocp.data.motion_stats.displacement_coverage` in one table.

    Parameters
    ----------
    sources : dict of str to source
        A Participant, Video or list of them per name.
    units : dict of str to float, optional
        ``length_unit_mm`` per source (default 1).

    Returns
    -------
    pandas.DataFrame
        ``source, k, marginal, n_anchors, Q1, Q2, Q3, Q4`` (Q1: the slowest quarter of anchors by
        ground-truth displacement ``||c_i - c_{i-1}||``); sources with too few anchors are left out.
    """
    from egocp.data.motion_stats import displacement_coverage

    units = dict(units or {})
    rows = []
    for name, src in sources.items():
        for k in horizons:
            try:
                cov = displacement_coverage(src, k=int(k), alpha=alpha, n_splits=n_splits, seed=seed,
                                            length_unit_mm=units.get(name, 1.0))
            except ValueError:
                continue
            rows.append({"source": name, "k": int(k), "marginal": float(cov.marginal.iloc[0]),
                         "n_anchors": int(cov.n_anchors.iloc[0]),
                         **{f"Q{int(b)}": float(c) for b, c in zip(cov.bin, cov.coverage)}})
    return pd.DataFrame(rows, columns=["source", "k", "marginal", "n_anchors", "Q1", "Q2", "Q3", "Q4"])


def fallback_by_activity(predictions, meta: dict | None, k: int = 10) -> pd.DataFrame:
    """Where the visual predictors fall back, by the synthetic frames' activity label.

    Parameters
    ----------
    predictions : dict or pandas.DataFrame
        ``{predictor: {(video id, k): Prediction}}``, or the per-anchor table (its
        ``activity`` column; ``meta`` is then not read).
    meta : dict or None
        The synthetic metadata (activity labels: for analysis only, never a model input).
    k : int
        Horizon.

    Returns
    -------
    pandas.DataFrame
        One row per (predictor, activity): ``anchors``, ``fallback`` (fraction) and
        ``share_of_fallbacks`` (this activity's part of the predictor's fallbacks).
    """
    from egocp.data.synthetic import activity_labels

    if isinstance(predictions, pd.DataFrame):
        rows_k = predictions[predictions["k"] == int(k)]
        per_predictor = [(name, g["activity"].to_numpy(), g["fallback"].to_numpy(bool))
                         for name, g in rows_k.groupby("predictor", sort=False)]
    else:
        per_predictor = []
        for name, preds in predictions.items():
            labels, fb = [], []
            for (vid, kk), p in preds.items():
                if int(kk) == int(k) and len(p):
                    labels.append(activity_labels(meta, vid, p.anchors))
                    fb.append(p.fallback)
            if labels:
                per_predictor.append((name, np.concatenate(labels), np.concatenate(fb)))
    rows = []
    for name, lab, f in per_predictor:
        if name == "const-vel":
            continue
        total = max(int(f.sum()), 1)
        for a in sorted(set(lab)):
            m = lab == a
            rows.append({"predictor": name, "activity": a, "anchors": int(m.sum()), "fallback": float(f[m].mean()),
                         "share_of_fallbacks": float(f[m].sum() / total)})
    return pd.DataFrame(rows, columns=["predictor", "activity", "anchors", "fallback", "share_of_fallbacks"])
