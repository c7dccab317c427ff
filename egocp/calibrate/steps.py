"""The steps of ``egocp calibrate``, one function each (see :mod:`egocp.calibrate`).

numpy and scipy only: the per-pair rows are a :class:`~egocp.calibrate.frames.FrameTable`
of numpy columns, written to CSV and drawn by :mod:`egocp.calibrate.outputs`.
"""

from __future__ import annotations

import errno
import os
import stat
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from egocp.calibrate.splits import SPLITS, Split, cal_blocks, split_mask, split_pairs
from egocp.data.formats import FORMATS, detect_format, read_trajectory
from egocp.data.trajectories import Trajectory
from egocp.geometry import Poses, rotation_angle, score
from egocp.geometry.align import ALIGN_METHODS, align, alignment_hint
from egocp.pairing import match_poses

__all__ = ["FORMATS", "ALIGN_METHODS", "TRANSLATION_UNITS", "SPLITS", "PER_FRAME_COLUMNS", "PosePairs", "Split",
           "read_input", "read_group_input", "pair_poses", "split_pairs", "split_mask", "align_estimates",
           "score_pairs", "score_weights", "units", "check_input_path", "errors", "cal_blocks"]


#: Translation unit of each format: (short name for printed lines, description for JSON).
TRANSLATION_UNITS = {
    "tum": ("metres", "metres (TUM)"),
    "kitti": ("metres", "metres (KITTI)"),
    "euroc": ("metres", "metres (EuRoC)"),
    "aria": ("metres", "metres (Aria MPS)"),
    "csv": ("file units", "the CSV's own units"),
    "epic": ("scene units", "scene units (EPIC-Fields/COLMAP: arbitrary scale per video)"),
}


#: Columns of the per-pair CSV (``egocp calibrate --per-frame``).
PER_FRAME_COLUMNS = ("set", "timestamp", "score", "rotation_error_deg", "centre_error", "radius", "covered",
                     "difficulty", "quartile")

#: Pairing tolerance by format: KITTI has no times (pair by index), EPIC-Fields pairs
#: equal frame numbers exactly; other formats use the ``max_diff`` given.
_FORMAT_MAX_DIFF = {"kitti": None, "epic": 0.0}


def pairing_format(est_fmt: str, gt_fmt: str, columns=None, gt_columns=None) -> tuple[str, str | None]:
    """How an (estimate, ground truth) pair of files is paired, and a note where that is not
    by time.

    Returns ``("kitti", note)`` (by row index, equal lengths required) where either file has
    no times (KITTI, a ``csv`` without a ``t`` column; ``columns`` the estimate's, ``gt_columns``
    the ground truth's where they differ), ``("epic", None)`` (equal frame
    numbers) where both are EPIC-Fields, else ``("tum", None)`` (nearest timestamp).

    Raises
    ------
    ValueError
        Where an EPIC-Fields file (timed by frame number) meets a file timed in seconds.
    """
    if est_fmt == gt_fmt == "epic":
        return "epic", None
    if "epic" in (est_fmt, gt_fmt):
        raise ValueError(f"read.fmt: an EPIC-Fields file is paired by frame number, so its partner must be one "
                         f"too (here a {est_fmt} estimate and a {gt_fmt} ground truth)")
    timed = (is_timed(est_fmt, columns), is_timed(gt_fmt, columns if gt_columns is None else gt_columns))
    if not all(timed):
        note = None
        if any(timed):
            untimed = "estimate" if not timed[0] else "ground truth"
            note = (f"the {untimed} ({(est_fmt, gt_fmt)[0 if untimed == 'estimate' else 1]}) has no times, so the "
                    f"pairs are made by row index and the other file's timestamps are ignored: both files must "
                    f"hold the same frames in the same order")
        return "kitti", note
    return "tum", None


# --- 1. files ---------------------------------------------------------------------------


def read_input(path, fmt: str = "auto", columns=None, time_unit: str | None = None,
               option: str = "file", graph_uid: str | None = None) -> tuple[Trajectory, str]:
    """Read one trajectory file and say which format it was read as.

    Parameters
    ----------
    path : str or Path
    fmt : str
        One of :data:`~egocp.data.formats.FORMATS`; ``auto`` detects it from the file
        (:func:`~egocp.data.formats.detect_format`).
    columns : mapping or str, optional
        The ``csv`` column mapping (:func:`~egocp.data.formats.read_csv_poses`); used where
        the file is read as ``csv`` (with ``auto``, only a file that is not detected as one
        of the other formats).
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column of a ``csv`` or ``tum`` file (ORB-SLAM3 writes TUM lines
        with nanosecond times); default seconds.
    option : str
        The name of the file's parameter, for messages (``cal_est``; a name ending in ``gt``
        marks a ground truth).
    graph_uid : str, optional
        The world frame to keep from an Aria MPS file whose rows carry several.

    Returns
    -------
    trajectory, fmt : Trajectory, str
        ``fmt`` the format read (never ``auto``); timestamps in seconds (frame numbers or row
        indices for untimed formats).

    Raises
    ------
    ValueError
        Naming the file where it does not exist, is a folder or is malformed.
    """
    from egocp.data.formats import TIME_UNITS, read_aria

    if fmt not in FORMATS:
        raise ValueError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    p = check_input_path(path, option)
    if fmt == "auto":
        try:
            resolved = detect_format(p, time_unit)
        except ValueError as exc:
            if columns is None:
                raise ValueError(_time_unit_hint(str(exc), option)) from None
            resolved = "csv"     # a header of its own: the columns the user named
    else:
        resolved = fmt
    if resolved == "aria" and graph_uid is not None:
        return read_aria(p, graph_uid=graph_uid), resolved
    if resolved == "csv":
        return read_trajectory(p, "csv", columns=columns, time_unit=time_unit), resolved
    traj = read_trajectory(p, resolved)
    if resolved == "tum" and time_unit not in (None, "s"):
        traj = Trajectory(traj.timestamps / 10.0 ** TIME_UNITS[time_unit], traj.poses)
    return traj, resolved


def read_group_input(path, fmt: str, columns, time_unit: str | None, option: str,
                     column: str) -> tuple[Trajectory, str, np.ndarray]:
    """Read a CSV trajectory file and, from the same rows, its group column.

    Parameters
    ----------
    path, fmt, columns, time_unit, option
        As :func:`read_input`; the file must be read as ``csv`` (``fmt`` ``csv``, or ``auto``
        with ``columns`` given).
    column : str
        The header name of the group column (any values: strings or integers, kept as text).

    Returns
    -------
    trajectory, fmt, groups : Trajectory, str, numpy.ndarray of str, shape (N,)
        ``groups[i]`` the group of pose ``i``.

    Raises
    ------
    ValueError
        Naming ``groups``: a file not read as csv, a header without ``column`` (the file and
        its columns named).
    """
    from egocp.data.formats import read_csv_columns

    p = check_input_path(path, option)
    resolved = fmt
    if fmt == "auto":
        try:
            resolved = detect_format(p)
        except ValueError:
            resolved = "csv" if columns is not None else "unknown"
    if resolved != "csv" or columns is None:
        raise ValueError(f"groups: only for csv input read with read.columns; {option} {path} is read as "
                         f"{resolved}, which has no group column")
    try:
        traj, values = read_csv_columns(p, columns, (column,), time_unit or "s")
    except ValueError as exc:
        if f"no column {column!r}" in str(exc):
            raise ValueError(f"groups {column}: {exc}") from None
        raise
    return traj, "csv", values[column]


def check_input_path(path, option: str = "file") -> Path:
    """``path`` as a :class:`~pathlib.Path` where it names a regular file, else a ``ValueError``
    that names ``option`` and the real cause.

    The causes told apart: an empty name (``''`` would otherwise be read as the current
    folder), no such file, a symbolic link to nothing, a symbolic-link loop, a folder, a
    device, pipe or socket (``/dev/null``, a FIFO that would block the read forever), and a
    path that cannot be looked at (permissions). ``option`` empty: the message starts with the path.
    """
    text = str(path)
    if text == "":
        raise ValueError(f"{option or 'file'}: an empty file name; give the path of a trajectory file")
    where = f"{option} {path}" if option else text
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            raise ValueError(f"{where}: a symbolic link to {os.readlink(p)}, which does not exist") from None
        raise ValueError(f"{where}: no such file") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ValueError(f"{where}: a symbolic-link loop (the links point at each other, never at "
                             "a file)") from None
        raise ValueError(f"{where}: cannot look at the file ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{where}: is a folder, not a trajectory file")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a character device" if stat.S_ISCHR(st.st_mode) else "a block device" if stat.S_ISBLK(st.st_mode)
                else "a named pipe (FIFO)" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise ValueError(f"{where}: is {kind}, not a regular trajectory file")
    return p


def _time_unit_hint(message: str, option: str) -> str:
    """The format detector's nanosecond hint (``--time-unit ns``) for the file of ``option``: a
    ground truth's unit is ``read.gt_time_unit``, and ``read.time_unit`` also applies to a ground
    truth that has no unit of its own."""
    if "--time-unit ns" not in message:
        return message
    if option.endswith("gt"):
        return message.replace("--time-unit ns", "read.gt_time_unit ns")
    return (message + "; read.time_unit applies to the ground truth too, so where its times are in seconds also "
            "give read.gt_time_unit s")


def is_timed(fmt: str, columns=None) -> bool:
    """Whether a file of ``fmt`` carries times: KITTI and a ``csv`` without a ``t`` column are
    timed by row index, EPIC-Fields by frame number (both paired by position, not time)."""
    from egocp.data.formats import parse_columns

    if fmt == "kitti":
        return False
    if fmt == "csv":
        return "t" in parse_columns(columns)
    return fmt != "epic"


# --- 2. pairs ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PosePairs:
    """Paired camera-to-world poses: ``est[i]`` estimates ``gt[i]``.

    Parameters
    ----------
    est, gt : Poses, length N
        Estimated and ground-truth poses of the pairs.
    timestamps : numpy.ndarray, shape (N,)
        The estimate's times (seconds for TUM, frame index for KITTI, frame number for
        EPIC-Fields).
    source : str
        Where the pairs come from (the estimate file), for messages.
    n_estimate : int
        Estimate poses in the source file (matched or not).
    n_matched : int
        Pairs the source file gave (``n_estimate - n_matched`` estimate poses found no
        ground truth); a subset made by :meth:`take` keeps the source's counts.
    notes : tuple of str
        What the pairing must tell the user (estimate poses that competed for one
        ground-truth pose, :meth:`egocp.pairing.Pairing.note`).
    n_competing : int
        Estimate poses within the tolerance of a ground-truth pose that a nearer estimate
        pose took (:attr:`egocp.pairing.Pairing.n_competing`).
    columns : mapping of str to numpy.ndarray, optional
        Further per-pair values, each of shape (N,) (a CSV's group column, a causal
        difficulty), carried along by :meth:`take` and :meth:`with_columns`.
    """

    est: Poses
    gt: Poses
    timestamps: np.ndarray
    source: str
    n_estimate: int
    n_matched: int
    notes: tuple = ()
    n_competing: int = 0
    columns: Mapping = field(default_factory=dict)

    def __post_init__(self):
        for key, values in self.columns.items():
            if np.shape(values) != (len(self.est),):
                raise ValueError(f"columns[{key!r}]: expected shape ({len(self.est)},), got {np.shape(values)}")

    def __len__(self) -> int:
        return len(self.est)

    @property
    def n_unmatched(self) -> int:
        """Estimate poses of the source file with no ground-truth partner."""
        return self.n_estimate - self.n_matched

    def take(self, index) -> "PosePairs":
        """The pairs at ``index`` (an integer array), in that order."""
        idx = np.asarray(index, dtype=np.int64)
        return replace(self, est=self.est[idx], gt=self.gt[idx], timestamps=self.timestamps[idx],
                       columns={k: np.asarray(v)[idx] for k, v in self.columns.items()})

    def with_columns(self, **columns) -> "PosePairs":
        """The same pairs with further per-pair columns (each of shape (N,)) added or replaced."""
        return replace(self, columns={**self.columns, **{k: np.asarray(v) for k, v in columns.items()}})

    def with_estimate(self, est: Poses) -> "PosePairs":
        """The same pairs with other estimate poses (for example aligned ones)."""
        if len(est) != len(self):
            raise ValueError(f"est: expected {len(self)} poses, got {len(est)}")
        return replace(self, est=est)


def pair_poses(est: Trajectory, gt: Trajectory, fmt: str = "tum", max_diff: float | None = 0.02,
               name: str = "estimate", columns: Mapping | None = None) -> PosePairs:
    """Pair an estimated trajectory with its ground truth, one-to-one.

    Parameters
    ----------
    est, gt : Trajectory
    fmt : str
        The files' format: KITTI pairs by index (equal lengths required), EPIC-Fields by
        equal frame number; otherwise nearest timestamp within ``max_diff``, each
        ground-truth pose used at most once (:func:`egocp.pairing.match_poses`, as evo).
    max_diff : float or None
        Time tolerance in seconds (TUM).
    name : str
        The estimate's label in error messages.
    columns : mapping of str to numpy.ndarray, optional
        Per-estimate-pose values, each of shape (len(est),) (a CSV's group column): the pairs
        carry each at their estimate pose (:attr:`PosePairs.columns`).
    """
    tol = _FORMAT_MAX_DIFF.get(fmt, max_diff)
    m = match_poses(est, gt, max_diff=tol, name=name)
    ia, ib = m.est_index, m.gt_index
    note = m.note(name)
    return PosePairs(est.poses[ia], gt.poses[ib], est.timestamps[ia].copy(), str(name), len(est), len(ia),
                     () if note is None else (note,), m.n_competing,
                     {k: np.asarray(v)[ia] for k, v in (columns or {}).items()})


# --- 3. split: egocp.calibrate.splits (split_pairs, split_mask, Split) ------------------


# --- 4. alignment -------------------------------------------------------------------------


def align_estimates(cal: PosePairs, test: PosePairs | None, alignment: str = "none",
                    n_to_align: int | None = None) -> tuple[PosePairs, PosePairs | None, dict, str | None]:
    """Fit an alignment on the calibration pairs only and apply it to every estimate pose.

    An estimator that works in its own world frame (SLAM, visual odometry) must be aligned
    to the ground truth before its errors mean anything. The alignment is part of the
    predictor: it is fitted on the calibration pairs alone (``cal.est`` against ``cal.gt``)
    and the same transform is applied to the calibration and the test estimates, so that
    no test ground truth reaches the threshold. Scores are computed after this step.

    Parameters
    ----------
    cal, test : PosePairs, PosePairs or None
    alignment : {"none", "origin", "se3", "sim3"}
        See :func:`egocp.geometry.align`.
    n_to_align : int, optional
        Fit on the first ``n_to_align`` calibration pairs in time only (evo's ``--n_to_align``).

    Returns
    -------
    cal, test, info, hint : PosePairs, PosePairs or None, dict, str or None
        ``info`` is the JSON summary's ``"alignment"`` object (the fitted transform, the pairs
        it used and the RMS centre error of the calibration pairs before and after);
        ``hint`` a warning where ``alignment`` is ``none`` and a Sim(3) fit would cut that RMS
        tenfold or more (the two files look like two frames), else None.
    """
    method, n = alignment, n_to_align
    if method not in ALIGN_METHODS:
        raise ValueError(f"alignment: expected one of {', '.join(ALIGN_METHODS)}, got {method!r}")
    if method == "none":
        if n is not None:
            raise ValueError("n_to_align: only with alignment origin, se3 or sim3")
        hint = alignment_hint(cal.est, cal.gt)
        return cal, test, {"method": "none"}, hint
    try:
        fit = align(cal.est, cal.gt, method, n)
    except ValueError as exc:
        raise ValueError(f"alignment {method}" + (f" with n_to_align {n}" if n is not None else "")
                         + f": cannot fit on the {len(cal)} calibration pairs ({exc})") from None
    cal_aligned = cal.with_estimate(fit.apply(cal.est))
    test_aligned = None if test is None else test.with_estimate(fit.apply(test.est))
    before, after = _median_rotation_deg(cal), _median_rotation_deg(cal_aligned)
    info = {**fit.as_dict(), "fitted_on": "calibration pairs" + ("" if n is None else f" (the first {fit.n_pairs})"),
            "rms_centre_error_before": _rms_centre(cal), "rms_centre_error_after": _rms_centre(cal_aligned),
            "median_rotation_error_deg_before": before, "median_rotation_error_deg_after": after}
    hint = None
    if after > 1.5 * before and after - before > 0.25:
        # the fit uses camera centres only (as evo does): files already in one frame can come
        # out with worse rotations, and a larger region
        hint = (f"--align {method}: the alignment (fitted on camera centres) raised the median rotation error of "
                f"the calibration pairs from {before:.3g} to {after:.3g} deg; if the files already share a frame, "
                "--align none gives the smaller region")
    return cal_aligned, test_aligned, info, hint


def _rms_centre(p: PosePairs) -> float:
    """RMS camera-centre distance of the pairs (the ground truth's units)."""
    return float(np.sqrt(np.mean(np.sum((p.est.c - p.gt.c) ** 2, axis=1))))


def _median_rotation_deg(p: PosePairs) -> float:
    return float(np.median(np.degrees(rotation_angle(p.gt.R, p.est.R, check=False))))


def frame_gap_note(test: PosePairs, threshold: float = 10.0) -> str | None:
    """A warning where separate test files look like another frame than the calibration's:
    their RMS centre error falls ``threshold``-fold under a Sim(3) fit on the test pairs
    themselves (the region calibrated in one frame does not apply in another)."""
    try:
        fit = align(test.est, test.gt, "sim3")
    except ValueError:
        return None
    raw, fitted = _rms_centre(test), _rms_centre(test.with_estimate(fit.apply(test.est)))
    if not raw >= threshold * max(fitted, 1e-300):
        return None
    return (f"{test.source}: the test pairs look like another frame than the calibration pairs (RMS centre error "
            f"{raw:.4g}, {fitted:.4g} after a Sim(3) fit on the test pairs themselves); the region does not apply "
            "to them as they are")


# --- 5. scores --------------------------------------------------------------------------


def score_pairs(pairs: PosePairs, kind: str = "geodesic", w_rot: float = 1.0,
                w_trans: float = 1.0) -> np.ndarray:
    """Non-conformity scores (N,) of the pairs (ground truth first, as in :func:`egocp.geometry.score`)."""
    return score(pairs.gt, pairs.est, kind=kind, w_rot=w_rot, w_trans=w_trans)


def score_weights(w_rot, w_trans: float, kind: str, cal: PosePairs) -> dict:
    """The score's weights: ``w_rot`` fixed, or ``"balanced"`` fitted on the calibration pairs ``cal`` only.

    Returns
    -------
    dict
        ``w_rot``, ``w_trans`` (floats) and ``w_rot_method`` (``"fixed"`` or ``"balanced"``); a
        balanced one also ``balanced_length_scale`` (:func:`egocp.pose_cp.balanced_weight`'s l,
        the files' length unit per radian).

    Raises
    ------
    ValueError
        ``w_rot balanced: ...`` where the calibration pairs cannot balance it.
    """
    if w_rot != "balanced":
        return {"w_rot": float(w_rot), "w_trans": float(w_trans), "w_rot_method": "fixed"}
    from egocp.pose_cp import balanced_weight

    try:
        value, length = balanced_weight(cal.gt, cal.est, kind, float(w_trans))
    except ValueError as exc:
        reason = str(exc).removeprefix("w_rot='balanced': ")
        raise ValueError(f"w_rot balanced: {reason}") from None
    return {"w_rot": float(value), "w_trans": float(w_trans), "w_rot_method": "balanced",
            "balanced_length_scale": float(length)}


def errors(pairs: PosePairs) -> tuple[np.ndarray, np.ndarray]:
    """Rotation error (degrees) and centre error (the files' units) of each pair."""
    rot = np.degrees(rotation_angle(pairs.gt.R, pairs.est.R, check=False))
    return np.atleast_1d(rot), np.linalg.norm(pairs.est.c - pairs.gt.c, axis=1)


def units(fmt: str, kind: str) -> dict:
    """The JSON summary's ``"units"`` object for a file format and a score kind."""
    short, long = TRANSLATION_UNITS.get(fmt, ("file units", "the files' units"))
    formula = {
        "geodesic": f"sqrt(w_rot*rad^2 + w_trans*{short}^2), rad the rotation angle",
        "chordal": f"sqrt(w_rot*|R - R_hat|_F^2 + w_trans*{short}^2)",
        "vector": f"L2 distance of the stored 7-vectors [q_wxyz, t] (unit quaternion mixed with {short})",
    }[kind]
    return {"translation": long, "rotation": "deg", "score": f"score units: {formula}"}
