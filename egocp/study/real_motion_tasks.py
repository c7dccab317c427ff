"""The two tasks of the real-motion arm, as arrays: forecasting a ground truth, tracking an estimate.

Every task is a set of rows in time order, each with a non-conformity score (the geodesic score
``sqrt(theta^2 + ||c - c_hat||^2)``, theta in radians and centres in metres), the camera
displacement known before the outcome, the causal speed and the causal kinematic features of
:mod:`egocp.difficulty.adaptive`, and three disjoint time-ordered parts: *fit* (the first
:data:`PARTS` ``[0]`` of the sequence's time span: fits the sigma models), *calibration* (up to
:data:`PARTS` ``[1]``: sets the thresholds, and the edges of every calibration-edged stratum)
and *test* (the rest).

Forecasting (:func:`forecast_task`)
    The ground truth resampled at the sequence's forecasting rate (30 frames/s; an untimed file
    such as KITTI at its own rate), const-vel's forecast of frame ``a + k`` from frames ``a - 1``
    and ``a`` (:func:`egocp.data.motion_stats.const_vel_pairs`). **The guard rule**: the frame
    range is cut at two boundary frames; a forecast belongs to a part only when every frame it
    touches, ``a - 1`` through its target ``a + k``, lies inside that part's frames. A forecast
    whose history or target lies on the other side of a boundary (an anchor within ``k`` frames
    before it, or its history frame on the boundary) belongs to no part. So no frame of one part
    is read by a forecast of another, and the last anchor of a part lies more than ``k`` frames
    before the first anchor of the next (:func:`egocp.study.protocol.guard_after` finds none to
    drop). The displacement is ``||c_a - c_(a-1)||`` of the ground truth, the step const-vel
    repeats (the study's ``displacement`` column); the causal speed and features are computed
    from the poses up to the anchor.

Tracking (:func:`tracking_task`)
    An estimate paired with its ground truth by nearest timestamp (within :data:`PAIR_MAX_DIFF`
    s, each ground-truth pose used once), SE(3)-aligned on the calibration pairs only (the fit
    applied to every estimate pose), the score that of each aligned estimate against its ground
    truth. Parts by the same time fractions; the pairs within :data:`TRACKING_GUARD_S` s after a
    boundary belong to no part (the k = 10 guard at 30 frames/s). The displacement known before
    the outcome is the *estimate's* camera step from its previous pose (``||c_j - c_(j-1)||`` of
    the estimate stream, never the ground truth; invariant under the alignment); the causal speed
    and features come from the estimate's own poses up to the pair's time.

numpy only (scipy through the resampling).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["PARTS", "TRACKING_GUARD_S", "PAIR_MAX_DIFF", "MotionTask", "forecast_parts", "forecast_task",
           "tracking_task"]

#: Where the fit part ends and the calibration part ends (fractions of the sequence's time span).
PARTS = (0.25, 0.5)
#: Seconds after a part boundary whose tracking pairs belong to no part.
TRACKING_GUARD_S = 10 / 30.0
#: Largest time difference (s) of an estimate/ground-truth pair.
PAIR_MAX_DIFF = 0.02


@dataclass(frozen=True)
class MotionTask:
    """One task's rows (time order) and parts.

    Attributes
    ----------
    sequence : str
    task : str
        ``"forecast"`` or ``"tracking"``.
    k : int
        Horizon in frames (0 for tracking).
    fps : float
        Frames per second of the rows' frames (forecasting; the ground truth's pairs for tracking).
    times : numpy.ndarray, shape (N,)
        Seconds: the anchor's time (forecasting) or the pair's (tracking).
    scores : numpy.ndarray, shape (N,)
        Geodesic scores (radians and metres).
    displacement : numpy.ndarray, shape (N,)
        Metres (NaN: undefined).
    speed : numpy.ndarray, shape (N,)
        Causal angular speed (rad/s; :class:`egocp.difficulty.causal.CausalSpeed`), NaN where undefined.
    features : numpy.ndarray, shape (N, 7)
        :func:`egocp.difficulty.adaptive.causal_kinematic_features`.
    fit, cal, test : numpy.ndarray of int
        Row positions of the three parts, each in time order.
    frames : numpy.ndarray of int, shape (N, 2)
        First and last frame each row touches (forecasting: ``a - 1`` and ``a + k``; tracking:
        the row's index twice).
    info : dict
        What a run record keeps (the alignment, the pairs, the boundaries).
    """

    sequence: str
    task: str
    k: int
    fps: float
    times: np.ndarray
    scores: np.ndarray
    displacement: np.ndarray
    speed: np.ndarray
    features: np.ndarray
    fit: np.ndarray
    cal: np.ndarray
    test: np.ndarray
    frames: np.ndarray
    info: dict = field(default_factory=dict)


def _boundaries(first: float, last: float, bounds) -> tuple[float, float]:
    a, b = (float(x) for x in bounds)
    if not 0 < a < b < 1:
        raise ValueError(f"bounds: expected 0 < fit end < calibration end < 1, got {bounds!r}")
    span = last - first
    return first + a * span, first + b * span


def forecast_parts(anchors, k: int, first_frame: int, last_frame: int, bounds=PARTS):
    """The parts of forecasts anchored at ``anchors`` (frame numbers) under the guard rule.

    Parameters
    ----------
    anchors : array_like of int, shape (N,)
        Anchor frames ``a`` (the forecast reads ``a - 1`` and ``a``, its target is ``a + k``).
    k : int
        Horizon in frames (>= 1).
    first_frame, last_frame : int
        The sequence's frame range.
    bounds : (float, float)
        Where the fit and the calibration parts end (fractions of the frame range).

    Returns
    -------
    fit, cal, test : numpy.ndarray of int
        Positions into ``anchors``: a forecast is in a part where ``a - 1`` and ``a + k`` both lie
        in ``[start, end)`` of that part's frames (the boundary frames
        ``first + round(fraction * (last - first + 1))``); the others are in none.
    boundaries : tuple of int
        The first frame of the calibration and of the test part.
    """
    a = np.asarray(anchors, dtype=np.int64)
    k = int(k)
    n = int(last_frame) - int(first_frame) + 1
    lo, hi = (float(x) for x in bounds)
    if not 0 < lo < hi < 1:
        raise ValueError(f"bounds: expected 0 < fit end < calibration end < 1, got {bounds!r}")
    b1, b2 = int(first_frame) + int(round(lo * n)), int(first_frame) + int(round(hi * n))
    edges = [(int(first_frame), b1), (b1, b2), (b2, int(last_frame) + 1)]
    parts = [np.flatnonzero((a - 1 >= s) & (a + k < e)) for s, e in edges]
    return parts[0], parts[1], parts[2], (b1, b2)


def forecast_task(sequence: str, groundtruth, k: int, fps: float, bounds=PARTS, untimed: bool = False) -> MotionTask:
    """Const-vel forecasting at horizon ``k`` on a ground truth resampled at ``fps``.

    Parameters
    ----------
    sequence : str
    groundtruth : Trajectory
        Seconds and metres.
    k : int
        Horizon in frames at ``fps``.
    fps : float
        The forecasting rate (frames/s).
    bounds : (float, float)
        :data:`PARTS`.
    untimed : bool
        The file had no timestamps (its rows at ``fps``): the resampling bridges one missing row
        at most (1.5 frame intervals), as the study's real-data row does for KITTI.

    Returns
    -------
    MotionTask
    """
    from egocp.data.motion_stats import const_vel_pairs, resample_trajectory
    from egocp.difficulty.adaptive import causal_kinematic_features
    from egocp.difficulty.causal import CausalSpeed
    from egocp.geometry import geodesic_score

    video = resample_trajectory(groundtruth, fps, max_gap=1.5 / fps if untimed else 0.1, video_id=sequence)
    frame_times = (video.frames - 1) / float(fps)
    idx, pred, true = const_vel_pairs(video, int(k))
    anchors = video.frames[idx]
    times = frame_times[idx]
    if idx.size:
        scores = np.asarray(geodesic_score(true, pred, 1.0, 1.0), dtype=float)
        disp = np.linalg.norm(video.poses.c[idx] - video.poses.c[idx - 1], axis=1)
        speed = CausalSpeed().values(frame_times, video.poses, at=times)
        feats = causal_kinematic_features(frame_times, video.poses, at=times)
    else:
        scores = disp = speed = np.empty(0)
        feats = np.empty((0, 7))
    fit, cal, test, (b1, b2) = forecast_parts(anchors, k, int(video.frames[0]), int(video.frames[-1]), bounds)
    frames = np.column_stack([anchors - 1, anchors + int(k)]) if idx.size else np.empty((0, 2), dtype=np.int64)
    info = {"frames": int(len(video.frames)), "anchors": int(idx.size), "boundary_frames": [b1, b2],
            "fps": float(fps)}
    return MotionTask(sequence, "forecast", int(k), float(fps), times, scores, disp, speed, feats, fit, cal, test,
                      frames, info)


def tracking_task(sequence: str, groundtruth, estimate, bounds=PARTS, guard_s: float = TRACKING_GUARD_S,
                  max_diff: float = PAIR_MAX_DIFF) -> MotionTask:
    """An estimate against its ground truth, SE(3)-aligned on the calibration pairs only.

    Parameters
    ----------
    sequence : str
    groundtruth, estimate : Trajectory
        Seconds and metres.
    bounds : (float, float)
        :data:`PARTS` (fractions of the pairs' time span).
    guard_s : float
        Seconds after each boundary whose pairs belong to no part.
    max_diff : float
        Largest time difference of a pair (s).

    Returns
    -------
    MotionTask
        ``k = 0``; ``info`` holds the alignment (fitted on the calibration pairs) and the pairs.

    Raises
    ------
    ValueError
        Where fewer than 3 calibration pairs are left to align on, naming the sequence.
    """
    from egocp.calibrate.steps import align_estimates, pair_poses
    from egocp.difficulty.adaptive import causal_kinematic_features
    from egocp.difficulty.causal import CausalSpeed
    from egocp.geometry import geodesic_score

    pairs = pair_poses(estimate, groundtruth, "tum", max_diff=max_diff, name=f"{sequence} estimate")
    order = np.argsort(pairs.timestamps, kind="stable")
    pairs = pairs.take(order)
    t = np.asarray(pairs.timestamps, dtype=float)
    n = len(t)
    fit = cal = test = np.empty(0, dtype=np.int64)
    b1 = b2 = float("nan")
    if n >= 2:
        b1, b2 = _boundaries(float(t[0]), float(t[-1]), bounds)
        g = float(guard_s)
        fit = np.flatnonzero(t < b1)
        cal = np.flatnonzero((t >= b1 + g) & (t < b2))
        test = np.flatnonzero(t >= b2 + g)
    if len(cal) < 3:
        raise ValueError(f"{sequence}: {len(cal)} calibration pairs of {n}: too few to fit an SE(3) alignment")
    _, aligned, align_info, _ = align_estimates(pairs.take(cal), pairs, "se3")
    scores = np.asarray(geodesic_score(aligned.gt, aligned.est, 1.0, 1.0), dtype=float)
    est_order = np.argsort(estimate.timestamps, kind="stable")
    et, ep = estimate.timestamps[est_order], estimate.poses[est_order]
    j = np.searchsorted(et, t, side="right") - 1
    disp = np.full(n, np.nan)
    ok = j >= 1
    disp[ok] = np.linalg.norm(ep.c[j[ok]] - ep.c[j[ok] - 1], axis=1)
    speed = CausalSpeed().values(et, ep, at=t)
    feats = causal_kinematic_features(et, ep, at=t)
    rate = float((n - 1) / (t[-1] - t[0])) if n > 1 and t[-1] > t[0] else float("nan")
    info = {"pairs": int(n), "estimate_poses": int(len(estimate)), "groundtruth_poses": int(len(groundtruth)),
            "boundary_times": [b1, b2], "guard_s": float(guard_s),
            "alignment": {"method": "se3", "fitted_on": f"{len(cal)} calibration pairs",
                          "rms_centre_error_before": align_info.get("rms_centre_error_before"),
                          "rms_centre_error_after": align_info.get("rms_centre_error_after")}}
    rows = np.arange(n)
    return MotionTask(sequence, "tracking", 0, rate, t, scores, disp, speed, feats, fit, cal, test,
                      np.column_stack([rows, rows]), info)
