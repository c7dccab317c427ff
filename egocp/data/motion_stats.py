"""Head-motion statistics in physical units, for any video or trajectory.

These numbers say whether a recording moves like real egocentric or handheld video, and
they are what the synthetic kitchens are calibrated against (docs/data.md). They work on a
:class:`~egocp.data.Video` (synthetic or EPIC-Fields), a :class:`~egocp.data.Participant`,
a list of videos, a :class:`~egocp.data.Trajectory` or the path of a TUM file.

============================  ======  ===============================================================
statistic                     unit    definition
============================  ======  ===============================================================
``n_steps``                   --      adjacent registered frame pairs (frame numbers differ by 1)
``angular_median/p90/p99``    deg/s   rotation angle between adjacent frames times ``fps``
``linear_median/p90/p99``     mm/s    camera-centre displacement between adjacent frames times ``fps``
``cv_rot_median_k``, p90      deg     rotation error of constant velocity at horizon ``k`` frames
``cv_centre_median_k``, p90   mm      camera-centre error of constant velocity at horizon ``k``
``n_anchors_k``               --      anchors ``i`` with ``i - 1`` and ``i + k`` registered
``rho_displacement_score_k``  --      Spearman rank correlation, over those anchors, between the
                                      camera displacement ``||c_i - c_{i-1}||`` (known at the
                                      anchor) and const-vel's geodesic score at ``k`` (weights 1,
                                      lengths in mm, as :func:`displacement_coverage` scores)
============================  ======  ===============================================================

Constant velocity repeats the last one-frame motion ``k`` times on SE(3)
(``T_i exp(k log(T_{i-1}^{-1} T_i))``, as :class:`egocp.predictors.ConstantVelocity` does).

A trajectory sampled at another rate (TUM's motion capture: 100-300 Hz) is resampled at
``fps`` first (:func:`resample_trajectory`): centres linearly, rotations by slerp, and never
across a hole of the source longer than ``max_gap`` seconds (such frames stay unregistered,
so no speed or const-vel pair spans them).

Lengths: a video's are in its own units times ``length_unit_mm`` (1 for the synthetic
kitchens, which are in millimetres; a COLMAP reconstruction's scale is arbitrary, so its mm
are only as good as the scale given); trajectories (TUM, KITTI) are in metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING
from pathlib import Path

import numpy as np

from egocp._extras import require
from egocp.conformal import SplitCP, stratified_coverage
from egocp.geometry import Poses, compose, geodesic_score, relative_pose, rotation_angle, se3_power
from egocp.geometry.validation import check_int
from egocp.data.model import Participant, Video
from egocp.data.trajectories import Trajectory, read_tum

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["resample_trajectory", "as_videos", "const_vel_pairs", "motion_statistics", "motion_statistics_table",
           "displacement_coverage", "METRES"]

#: ``length_unit_mm`` of a trajectory in metres (TUM, KITTI, Aria).
METRES = 1000.0
DEFAULT_FPS = 30.0


def resample_trajectory(traj: Trajectory, fps: float = DEFAULT_FPS, max_gap: float = 0.1,
                        video_id: str = "trajectory") -> Video:
    """Poses of a timestamped trajectory at a fixed frame rate.

    Parameters
    ----------
    traj : Trajectory
        Timestamps in seconds. Repeated timestamps keep their first pose.
    fps : float
        Output frame rate (frames per second).
    max_gap : float
        Longest interval (s) between two source poses that is interpolated; frames inside a
        longer hole stay unregistered.
    video_id : str
        Id of the returned video.

    Returns
    -------
    Video
        Frame ``f`` (1-based) at time ``t_0 + (f - 1) / fps``; only frames bracketed by source
        poses at most ``max_gap`` apart are registered.
    """
    from scipy.spatial.transform import Rotation, Slerp

    if fps <= 0 or not np.isfinite(fps):
        raise ValueError(f"fps: must be a positive number, got {fps!r}")
    t = np.asarray(traj.timestamps, dtype=float)
    if len(t) < 2:
        raise ValueError(f"trajectory {video_id}: needs at least 2 poses to resample, got {len(t)}")
    order = np.argsort(t, kind="stable")
    t_sorted = t[order]
    first = np.concatenate([[True], np.diff(t_sorted) > 0])
    idx = order[first]
    t = t[idx]
    R, c = traj.poses.R[idx], traj.poses.c[idx]
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    times = t[0] + np.arange(n) / fps
    j = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    ok = (t[j + 1] - t[j]) <= max_gap
    # a frame exactly on a source pose needs no bracket; "exactly" within a microsecond, absolute:
    # np.isclose's relative tolerance (1e-5) is hours at Unix-epoch time stamps (TUM's 1.3e9 s),
    # which registered every frame of a 12 s motion-capture hole
    ok |= np.abs(times - t[j]) <= 1e-6
    frames = np.flatnonzero(ok)
    tt = np.clip(times[frames], t[0], t[-1])
    rot = Slerp(t, Rotation.from_matrix(R))(tt).as_matrix()
    jj = j[frames]
    w = ((tt - t[jj]) / np.maximum(t[jj + 1] - t[jj], 1e-12))[:, None]
    cc = (1 - w) * c[jj] + w * c[jj + 1]
    return Video(video_id, frames + 1, Poses(rot, cc, validate=False))


def as_videos(source, fps: float = DEFAULT_FPS, length_unit_mm: float | None = None,
              max_gap: float = 0.1) -> tuple[list[Video], float]:
    """The videos of ``source`` at ``fps`` and the length unit in mm.

    ``source`` is a Video, a Participant, a mapping or list of them, a Trajectory or a
    TUM file path. ``length_unit_mm`` defaults to 1 for videos and 1000 for trajectories.
    """
    if isinstance(source, (str, Path)):
        path = Path(source)
        return [resample_trajectory(read_tum(path), fps, max_gap, path.stem)], \
            METRES if length_unit_mm is None else float(length_unit_mm)
    if isinstance(source, Trajectory):
        return [resample_trajectory(source, fps, max_gap)], METRES if length_unit_mm is None else float(length_unit_mm)
    unit = 1.0 if length_unit_mm is None else float(length_unit_mm)
    if isinstance(source, Video):
        return [source], unit
    if isinstance(source, Participant):
        return list(source.videos), unit
    items = source.values() if isinstance(source, Mapping) else source
    videos = []
    for item in items:
        videos.extend(item.videos if isinstance(item, Participant) else [item])
    if not all(isinstance(v, Video) for v in videos):
        raise TypeError("source: expected a Video, Participant, Trajectory, TUM path or a collection of "
                        f"videos/participants, got {type(source).__name__}")
    return videos, unit


def const_vel_pairs(video: Video, k: int):
    """Constant-velocity forecasts at horizon ``k`` frames, and their targets.

    Parameters
    ----------
    video : Video
        Registered frames (sorted frame numbers) and their camera-to-world poses.
    k : int
        Horizon in frames (>= 1).

    Returns
    -------
    idx, pred, true : numpy.ndarray (A,), Poses or None, Poses or None
        Positions (into ``video.frames``) of the anchors ``i`` whose frames ``i - 1`` and
        ``i + k`` are registered; const-vel's forecast of frame ``i + k`` from frames ``i - 1``
        and ``i`` (``T_i exp(k log(T_{i-1}^{-1} T_i))``), and the pose of frame ``i + k``. ``pred``
        and ``true`` are None where no anchor exists. A forecast uses the poses up to its
        anchor only.
    """
    k = check_int(k, "k", minimum=1)
    f = video.frames
    idx = np.flatnonzero(np.isin(f - 1, f) & np.isin(f + int(k), f))
    if idx.size == 0:
        return idx, None, None
    tgt = np.searchsorted(f, f[idx] + int(k))
    P = video.poses
    pred = compose(P[idx], se3_power(relative_pose(P[idx - 1], P[idx]), float(k)))
    return idx, pred, P[tgt]


def _q(x: np.ndarray, q: float) -> float:
    return float(np.quantile(x, q)) if len(x) else float("nan")


def motion_statistics(source, fps: float = DEFAULT_FPS, horizons=(10, 20, 30),
                      length_unit_mm: float | None = None, max_gap: float = 0.1) -> dict:
    """Speed quantiles and constant-velocity errors of a recording (see the module table).

    Parameters
    ----------
    source : Video, Participant, collection of them, Trajectory, or TUM path
    fps : float
        Frame rate of the videos (and of the resampling of a trajectory).
    horizons : iterable of int
        Horizons k in frames.
    length_unit_mm : float, optional
        Millimetres per length unit (default 1 for videos, 1000 for trajectories).
    max_gap : float
        Longest source hole (s) interpolated when resampling a trajectory.

    Returns
    -------
    dict
        The statistics of the module table, pooled over all videos.
    """
    ks = [check_int(k, "horizons", minimum=1) for k in horizons]
    videos, unit = as_videos(source, fps, length_unit_mm, max_gap)
    ang, lin = [], []
    for v in videos:
        j = np.flatnonzero(np.diff(v.frames) == 1) + 1
        if j.size:
            P = v.poses
            ang.append(np.degrees(rotation_angle(P.R[j - 1], P.R[j], check=False)) * fps)
            lin.append(np.linalg.norm(P.c[j] - P.c[j - 1], axis=1) * unit * fps)
    ang = np.concatenate(ang) if ang else np.zeros(0)
    lin = np.concatenate(lin) if lin else np.zeros(0)
    out = {"n_steps": int(len(ang))}
    for name, x in (("angular", ang), ("linear", lin)):
        for label, q in (("median", 0.5), ("p90", 0.9), ("p99", 0.99)):
            out[f"{name}_{label}"] = _q(x, q)
    for k in ks:
        rot, cen, score, disp = [], [], [], []
        for v in videos:
            idx, pred, true = const_vel_pairs(v, k)
            if idx.size:
                rot.append(np.degrees(rotation_angle(true.R, pred.R, check=False)))
                cen.append(np.linalg.norm(true.c - pred.c, axis=1) * unit)
                score.append(geodesic_score(_in_mm(true, unit), _in_mm(pred, unit)))
                disp.append(np.linalg.norm(v.poses.c[idx] - v.poses.c[idx - 1], axis=1) * unit)
        rot = np.concatenate(rot) if rot else np.zeros(0)
        cen = np.concatenate(cen) if cen else np.zeros(0)
        out[f"n_anchors_{k}"] = int(len(rot))
        out[f"cv_rot_median_{k}"], out[f"cv_rot_p90_{k}"] = _q(rot, 0.5), _q(rot, 0.9)
        out[f"cv_centre_median_{k}"], out[f"cv_centre_p90_{k}"] = _q(cen, 0.5), _q(cen, 0.9)
        out[f"rho_displacement_score_{k}"] = _spearman(np.concatenate(disp) if disp else np.zeros(0),
                                                       np.concatenate(score) if score else np.zeros(0))
    return out


def _in_mm(poses: Poses, unit: float) -> Poses:
    return Poses(poses.R, poses.c * unit, validate=False)


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (average ranks for ties); NaN where fewer
    than 3 pairs or either side is constant."""
    from scipy.stats import rankdata

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(np.corrcoef(rankdata(x), rankdata(y))[0, 1])


def motion_statistics_table(sources: Mapping, fps: float = DEFAULT_FPS, horizons=(10, 20, 30),
                            units: Mapping | None = None) -> "pd.DataFrame":
    """:func:`motion_statistics` of several named sources, one row each.

    Parameters
    ----------
    sources : mapping of name to source
    units : mapping of name to float, optional
        ``length_unit_mm`` per source (missing: the default of its type).

    Returns
    -------
    pandas.DataFrame
        Column ``source`` then the statistics.
    """
    units = dict(units or {})
    rows = [{"source": name, **motion_statistics(src, fps, horizons, units.get(name))}
            for name, src in sources.items()]
    return require("pandas", what="motion_statistics_table").DataFrame(rows)


def displacement_coverage(source, k: int = 10, alpha: float = 0.1, n_splits: int = 20, seed: int = 0,
                          fps: float = DEFAULT_FPS, length_unit_mm: float | None = None,
                          n_bins: int = 4) -> "pd.DataFrame":
    """Standard split CP's coverage by displacement quartile, for constant velocity.

    The phenomenon of the study on one recording, with an exchangeable split: the anchors
    (const-vel at horizon ``k``, geodesic score with weights 1, 1 and lengths in mm) are split
    at random into halves ``n_splits`` times; each time the calibration half sets the
    threshold and the test half's coverage is measured in quantile bins of the ground-truth
    displacement ``||c_i - c_{i-1}||`` (known at the anchor). The bins' coverage is averaged
    over the splits.

    Returns
    -------
    pandas.DataFrame
        One row per bin: ``bin`` (1 slowest), ``coverage`` (mean over splits), ``n`` (test
        anchors per split), ``marginal`` (mean test coverage), ``n_anchors``.
    """
    k = check_int(k, "k", minimum=1)
    n_splits = check_int(n_splits, "n_splits", minimum=1)
    n_bins = check_int(n_bins, "n_bins", minimum=1)
    videos, unit = as_videos(source, fps, length_unit_mm)
    scores, disp = [], []
    for v in videos:
        idx, pred, true = const_vel_pairs(v, k)
        if idx.size:
            scores.append(geodesic_score(_in_mm(true, unit), _in_mm(pred, unit)))
            disp.append(np.linalg.norm(v.poses.c[idx] - v.poses.c[idx - 1], axis=1) * unit)
    if not scores or sum(len(s) for s in scores) < 2 * n_bins + 20:
        raise ValueError(f"source: too few const-vel anchors at k={k} for a split-CP coverage by quartile")
    s, d = np.concatenate(scores), np.concatenate(disp)
    rng = np.random.default_rng(seed)
    cov, marg = np.zeros((n_splits, n_bins)), np.zeros(n_splits)
    n_test = 0
    for r in range(n_splits):
        perm = rng.permutation(len(s))
        cal, test = perm[: len(s) // 2], perm[len(s) // 2:]
        covered = SplitCP(alpha=alpha).calibrate(s[cal]).covers(s[test])
        table = stratified_coverage(covered, d[test], n_bins=n_bins)
        cov[r] = table["coverage"].to_numpy()
        marg[r] = covered.mean()
        n_test = len(test)
    return require("pandas", what="displacement_coverage").DataFrame({"bin": np.arange(1, n_bins + 1), "coverage": cov.mean(0),
                         "n": n_test // n_bins, "marginal": marg.mean(), "n_anchors": len(s)})
