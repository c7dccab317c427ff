"""``run_forecast``: a conformal region for constant-velocity forecasts of a lone trajectory.

The steps, one line each:

1. read the trajectory (:func:`~egocp.calibrate.steps.read_input`); a file without times
   (KITTI, a CSV without ``t``) is timed ``row / fps`` and refused without ``fps``;
2. resample it at its own rate (the inverse of its median frame interval, or ``fps``;
   :func:`~egocp.data.motion_stats.resample_trajectory`: never across a hole longer than
   ``max_gap``);
3. forecast each frame ``i + k`` from frames ``i - 1`` and ``i`` by constant velocity
   (:func:`~egocp.data.motion_stats.const_vel_pairs`), and score each forecast against the
   pose of frame ``i + k`` with the geodesic score;
4. the causal difficulty of each anchor: the trajectory's own speed over the window up to
   frame ``i`` (:func:`~egocp.difficulty.causal.causal_speed`), known when the forecast is made;
5. split the forecasts (:func:`~egocp.calibrate.steps.split_pairs`), fit a balanced weight on
   the calibration forecasts where asked, and calibrate standard split CP; with ``adaptive``,
   also an adaptive region fitted on the first ``fit_fraction`` of the calibration forecasts in
   time and calibrated on the rest (:func:`~egocp.calibrate.adaptive.adaptive_region`);
6. coverage of the test forecasts, overall and per calibration-edged quartile of the
   difficulty, every region (standard, adaptive, online) on the same edges and bootstrap
   block (:func:`~egocp.calibrate.conditional.conditional_reports`);
7. with ``online``: :class:`~egocp.forecast.online_pose.OnlinePoseCP` started from the
   calibration scores and run along the test forecasts in time order, each truth handed in
   when its target frame arrives.

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp import __version__
from egocp.calibrate.checks import split_warning
from egocp.calibrate.conditional import STANDARD, conditional_reports, strata_of
from egocp.calibrate.frames import FrameTable
from egocp.calibrate.steps import (PosePairs, errors, is_timed, read_input, score_pairs, score_weights,
                                   split_pairs)
from egocp.conformal import SplitCP, coverage
from egocp.conformal.strata import calibration_edges
from egocp.data.motion_stats import const_vel_pairs, resample_trajectory
from egocp.data.trajectories import Trajectory
from egocp.difficulty.causal import CausalSpeed
from egocp.forecast.options import ForecastOptions, untimed_message
from egocp.forecast.result import ForecastResult, OnlineSummary

__all__ = ["run_forecast", "frame_rate"]


def frame_rate(timestamps) -> float:
    """The rate (frames per second) of a timed trajectory: 1 / the median interval between its
    distinct sorted timestamps.

    >>> frame_rate([0.0, 0.1, 0.2, 0.2, 0.4])
    10.0
    """
    t = np.unique(as_real_array(timestamps, "timestamps"))
    dt = np.diff(t)
    if dt.size == 0 or not np.median(dt) > 0:
        raise ValueError("traj: fewer than two distinct timestamps, so the trajectory has no frame rate")
    return float(1.0 / np.median(dt))


def _read(o: ForecastOptions) -> tuple[Trajectory, str, float, str]:
    r = o.read
    traj, fmt = read_input(o.traj, r.fmt, r.columns, r.time_unit, option="traj", graph_uid=r.graph_uid)
    if r.graph_uid is not None and fmt != "aria":
        raise ValueError(f"read.graph_uid: only for Aria MPS files, but traj {o.traj} is read as {fmt}")
    if not is_timed(fmt, r.columns):
        if r.fps is None:
            raise ValueError(untimed_message(fmt))
        return Trajectory(np.arange(len(traj), dtype=np.float64) / r.fps, traj.poses), fmt, float(r.fps), "fps"
    if r.fps is not None:
        return traj, fmt, float(r.fps), "fps"
    return traj, fmt, frame_rate(traj.timestamps), "median frame interval"


def _online(o: ForecastOptions, cal: PosePairs, test: PosePairs, w: dict):
    """The delayed-feedback online region along the test forecasts (time order), its summary (whose
    conditional coverage :func:`run_forecast` fills in, on the standard region's edges and block)
    and rows."""
    from egocp.conformal.online_delayed import delayed_aci_error_bound, delayed_pid_error_bound
    from egocp.forecast.online_pose import OnlinePoseCP

    k, delay = int(o.horizon), int(o.horizon) - 1
    cp = OnlinePoseCP(o.alpha, o.online, delay, w["w_rot"], w["w_trans"], gamma=o.gamma, lr=o.lr,
                      n_steps=len(test)).calibrate(cal.gt, cal.est)
    frames = test.columns["frame"]
    n = len(test)
    radius, rot, trans = np.empty(n), np.empty(n), np.empty(n)
    covered = np.zeros(n, dtype=bool)
    waiting: list[int] = []
    for j in range(n):
        while waiting and frames[waiting[0]] + k <= frames[j]:     # its target frame has arrived
            i = waiting.pop(0)
            covered[i] = cp.update(test.gt[i:i + 1])
        radius[j], rot[j], trans[j] = cp.predict_region(test.est[j:j + 1])
        waiting.append(j)
    for i in waiting:
        covered[i] = cp.update(test.gt[i:i + 1])
    if o.online == "aci":
        params = {"gamma": o.gamma}
        bound = delayed_aci_error_bound(o.alpha, o.gamma, n, delay)
    else:
        c_sat = cp.online_.default_c_sat(n)
        params = {"lr": o.lr, "c_sat": c_sat}
        bound = delayed_pid_error_bound(n, c_sat, delay)
    finite = np.isfinite(radius) & (radius >= 0)
    q = (lambda x, p: float(np.quantile(x[finite], p)) if finite.any() else None)
    summary = {"rotation_deg": {"median": q(rot, 0.5), "p10": q(rot, 0.1), "p90": q(rot, 0.9)},
               "translation": {"median": q(trans, 0.5), "p10": q(trans, 0.1), "p90": q(trans, 0.9)},
               "n_infinite": int(np.sum(np.isposinf(radius))), "n_empty": int(np.sum(radius < 0))}
    result = OnlineSummary(o.online, delay, params, n, coverage(covered), bound, summary, None)
    return result, {"online_radius": radius, "online_rotation_deg": rot, "online_translation": trans,
                    "online_covered": covered.astype(int)}


def _rows(name: str, pairs: PosePairs, scores, radius, k: int, fps: float, edges, online=None) -> FrameTable:
    rot, centre = errors(pairs)
    n = len(pairs)
    cols = {"set": np.full(n, name), "frame": pairs.columns["frame"], "timestamp": pairs.timestamps,
            "target_timestamp": pairs.timestamps + k / fps, "score": scores, "rotation_error_deg": rot,
            "centre_error": centre, "radius": np.full(n, float(radius)), "covered": (scores <= radius).astype(int),
            "difficulty": pairs.columns["difficulty"], "quartile": strata_of(pairs.columns["difficulty"], edges),
            "gt_x": pairs.gt.c[:, 0], "gt_y": pairs.gt.c[:, 1], "gt_z": pairs.gt.c[:, 2]}
    if online is not None:
        cols.update(online)
    return FrameTable(cols)


def run_forecast(options: ForecastOptions) -> ForecastResult:
    """Const-vel forecasts of one trajectory at a horizon, and their conformal region(s).

    Parameters
    ----------
    options : ForecastOptions

    Returns
    -------
    ForecastResult

    Raises
    ------
    ValueError
        Naming the field: a file that cannot be read, a file without times and no
        ``read.fps``, a ``horizon`` longer than the trajectory or leaving too few forecasts, a
        split that leaves a set empty.
    """
    if not isinstance(options, ForecastOptions):
        raise TypeError(f"options: expected a ForecastOptions, got {type(options).__name__}")
    o, k = options, int(options.horizon)
    traj, fmt, fps, fps_source = _read(o)
    max_gap = float(o.max_gap) if o.max_gap is not None else 3.0 / fps
    video = resample_trajectory(traj, fps, max_gap, video_id=Path(o.traj).stem)
    n_grid = int(video.frames[-1])
    if k + 1 >= n_grid:
        raise ValueError(f"horizon {k}: longer than the trajectory ({n_grid} frames at {fps:.6g} fps, "
                         f"{n_grid / fps:.4g} s)")
    idx, pred, true = const_vel_pairs(video, k)
    if idx.size < 4:
        raise ValueError(f"horizon {k}: leaves {idx.size} forecasts (frames i - 1, i and i + {k} all registered) "
                         f"on {len(video.frames)} frames at {fps:.6g} fps; give a shorter horizon or a larger max_gap")
    times = float(np.min(traj.timestamps)) + (video.frames - 1) / fps
    speed = CausalSpeed(o.difficulty, o.difficulty_window)
    difficulty = speed.values(times, video.poses, at=times[idx])
    pairs = PosePairs(pred, true, times[idx], str(o.traj), len(idx), len(idx),
                      columns={"difficulty": difficulty, "frame": video.frames[idx]})
    adaptive = None
    if o.adaptive != "none":           # its inputs: the trajectory's own motion up to each anchor frame
        from egocp.calibrate.adaptive import attach_inputs
        from egocp.difficulty.adaptive import make_difficulty

        adaptive = make_difficulty(o.adaptive, CausalSpeed(o.difficulty, o.difficulty_window))
        pairs = attach_inputs(pairs, times, video.poses, times[idx], adaptive)
    cal, test, how = split_pairs(pairs, o.split, o.cal_fraction, o.seed, o.segments)
    w = score_weights(o.w_rot, o.w_trans, "geodesic", cal)
    fixed = {"w_rot": w["w_rot"], "w_trans": w["w_trans"]}
    cal_s, test_s = score_pairs(cal, "geodesic", **fixed), score_pairs(test, "geodesic", **fixed)
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="conformal_quantile: .* too few", category=UserWarning)
        cp = SplitCP(alpha=o.alpha).calibrate(cal_s)
    radius = float(cp.threshold())
    size = cp.region_size(kind="geodesic", **fixed)
    definition = speed.definition()
    edges = calibration_edges(cal.columns["difficulty"])
    covered = {STANDARD: cp.covers(test_s)}
    region = None
    if adaptive is not None:
        from egocp.calibrate.adaptive import adaptive_region
        from egocp.difficulty.adaptive import DEFAULT_FIT_FRACTION

        fraction = DEFAULT_FIT_FRACTION if o.fit_fraction is None else float(o.fit_fraction)
        region = adaptive_region(o.adaptive, adaptive, fraction, o.alpha, "geodesic", w["w_rot"], w["w_trans"],
                                 cal, test, cal_s, test_s, radius, o.seed if how.method == "random" else None)
        covered[o.adaptive] = region.test_covered
    online, online_cols = (None, None)
    if o.online is not None:
        online, online_cols = _online(o, cal, test, w)
        covered[f"online {o.online}"] = online_cols["online_covered"].astype(bool)
    # every region on the same test forecasts, edges and bootstrap block (the standard region's)
    regions = conditional_reports(covered, test.columns["difficulty"], test.timestamps, edges, definition, o.seed)
    cond = regions[STANDARD]
    if online is not None:            # one number for one thing: the table's column
        online = replace(online, conditional=regions[f"online {o.online}"])
    cal_online = None if online_cols is None else {
        key: np.full(len(cal), -1 if key == "online_covered" else np.nan) for key in online_cols}
    frames = FrameTable.concat([_rows("cal", cal, cal_s, radius, k, fps, edges, cal_online),
                                _rows("test", test, test_s, radius, k, fps, edges, online_cols)])
    if region is not None:
        frames = FrameTable({**{c: frames[c] for c in frames.columns}, **region.frame_columns})
    notes = [] if split_warning(how.method) is None else [split_warning(how.method)]
    if math.isinf(radius):
        notes.append(f"n_cal = {len(cal)} calibration forecasts are too few for alpha = {o.alpha}: the threshold is "
                     "infinite")
    return ForecastResult(
        alpha=o.alpha, horizon=k, fps=fps, fps_source=fps_source, max_gap=max_gap, **w, format=fmt,
        file=str(o.traj),
        resampling={"n_source_poses": len(traj), "n_frames": len(video.frames), "n_grid": n_grid},
        n_forecasts=len(pairs), n_cal=len(cal), n_test=len(test), split=how, threshold=radius,
        region_rotation_deg=float(size.rotation_deg), region_translation=float(size.translation),
        cal_coverage=coverage(cal_s <= radius), test_coverage=coverage(cp.covers(test_s)), conditional=cond,
        frames=frames, egocp_version=__version__, online=online, warnings=notes, adaptive=region, regions=regions)
