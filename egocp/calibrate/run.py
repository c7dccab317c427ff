"""``run_calibrate``: the steps of :mod:`egocp.calibrate.steps` chained, with the checks of
:mod:`egocp.calibrate.checks`, into one :class:`~egocp.calibrate.steps.CalibrationResult`.

numpy and scipy only.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from egocp import __version__
from egocp.calibrate import checks
from egocp.calibrate.frames import FrameTable
from egocp.calibrate.stats import pair_error_statistics
from egocp.calibrate.steps import (
    TRANSLATION_UNITS,
    CalibrationResult,
    PosePairs,
    Split,
    align_estimates,
    errors,
    frame_gap_note,
    min_calibration_pairs,
    pair_poses,
    pairing_format,
    read_input,
    score_pairs,
    split_pairs,
    units,
)
from egocp.conformal import SplitCP, coverage

__all__ = ["run_calibrate", "SCHEMA_VERSION", "ReadOptions"]

#: Version of the JSON summary's layout; ``egocp compare`` refuses files of another version.
#: 1: ``schema_version``, ``pairing``, ``weights``, ``error_statistics`` and ``outputs`` added
#: (files without a ``schema_version`` come from before).
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ReadOptions:
    """How the input files are read: format, CSV columns and time unit of each role.

    ``gt_*`` left None take the estimate's value (``--gt-format`` defaults to ``--format``).
    """

    fmt: str = "auto"
    columns: object = None
    time_unit: str | None = None
    gt_format: str | None = None
    gt_columns: object = None
    gt_time_unit: str | None = None
    graph_uid: str | None = None

    def for_role(self, gt: bool) -> tuple[str, object, str | None]:
        """``(format, columns, time_unit)`` of the ground truth (``gt``) or the estimate."""
        if not gt:
            return self.fmt, self.columns, self.time_unit
        return (self.fmt if self.gt_format is None else self.gt_format,
                self.columns if self.gt_columns is None else self.gt_columns,
                self.time_unit if self.gt_time_unit is None else self.gt_time_unit)


def _parsed(columns):
    from egocp.data.formats import parse_columns

    return None if columns is None else parse_columns(columns)


def _pair_files(est_option: str, gt_option: str, est_path, gt_path, opts: ReadOptions, max_diff: float,
                read: dict, notes: list) -> PosePairs:
    """Read one (estimate, ground truth) pair of files and pair their poses (steps 1-2)."""
    loaded = {}
    for option, path, gt in ((est_option, est_path, False), (gt_option, gt_path, True)):
        f, cols, unit = opts.for_role(gt)
        loaded[option], read[option] = read_input(path, f, cols, unit, option=option, graph_uid=opts.graph_uid)
    est, gt = loaded[est_option], loaded[gt_option]
    est_cols, gt_cols = opts.for_role(False)[1], opts.for_role(True)[1]
    if checks.same_path(est_path, gt_path):
        csv_both = read[est_option] == read[gt_option] == "csv"
        checks.same_input(est_option, gt_option, est_path, _parsed(est_cols) if csv_both else None,
                          _parsed(gt_cols) if csv_both else None)
        # one file holding both (absolute-pose-regression results): each row is a pair
        return pair_poses(est, gt, "kitti", None, name=f"{est_option} {est_path}")
    how, note = pairing_format(read[est_option], read[gt_option], est_cols, gt_cols)
    if note is not None and note not in notes:
        notes.append(note)
    dup = len(est) - len(np.unique(est.timestamps)) if how == "tum" else 0
    pairs = pair_poses(est, gt, how, max_diff, name=f"{est_option} {est_path}")
    if dup:
        notes.append(f"{est_path}: {dup} estimate poses repeat an earlier timestamp; a ground-truth pose is "
                     "paired once, so only one pose of each repeated time is paired and scored")
    if pairs.notes and not (dup and pairs.n_estimate <= len(gt)):   # repeats alone: said above
        notes.extend(pairs.notes)
    return pairs


def _pairing_info(read: dict, same_file: bool, opts: ReadOptions, max_diff: float, sets: dict) -> dict:
    """The JSON summary's ``"pairing"`` object: how estimate and ground-truth poses were paired, and for
    each pair of files (``sets``: ``{"cal": PosePairs, "test": ...}``) the estimate poses that lost
    their ground-truth pose to a nearer one (``n_competing``)."""
    info = _pairing_method(read, same_file, opts, max_diff)
    info["n_competing"] = {k: int(p.n_competing) for k, p in sets.items() if p is not None}
    return info


def _pairing_method(read: dict, same_file: bool, opts: ReadOptions, max_diff: float) -> dict:
    if same_file:
        return {"method": "row", "description": "one file: each row's estimate and ground-truth columns"}
    how, _ = pairing_format(read["--cal-est"], read["--cal-gt"], opts.for_role(False)[1], opts.for_role(True)[1])
    if how == "kitti":
        return {"method": "index", "description": "by row index (the files carry no times)"}
    if how == "epic":
        return {"method": "frame", "description": "equal frame numbers (EPIC-Fields)"}
    return {"method": "time", "max_diff_s": float(max_diff),
            "description": f"nearest time within {max_diff:g} s, each ground-truth pose at most once (evo's "
                           "associate_trajectories; evo's default tolerance is 0.01 s)"}


def _weights(w_rot, w_trans: float, kind: str, cal: PosePairs) -> dict:
    """The score weights: ``w_rot`` fixed, or ``"balanced"`` fitted on the calibration pairs only."""
    if w_rot != "balanced":
        return {"w_rot": float(w_rot), "w_trans": float(w_trans), "w_rot_method": "fixed"}
    from egocp.pose_cp import balanced_weight

    try:
        value, length = balanced_weight(cal.gt, cal.est, kind, float(w_trans))
    except ValueError as exc:
        raise ValueError(f"--w-rot balanced: {exc}") from None
    return {"w_rot": float(value), "w_trans": float(w_trans), "w_rot_method": "balanced",
            "balanced_length_scale": float(length)}


def _frame_rows(name: str, pairs: PosePairs, scores: np.ndarray, radius: float) -> FrameTable:
    rot, centre = errors(pairs)
    return FrameTable({
        "set": np.full(len(scores), name), "timestamp": pairs.timestamps, "score": scores, "rotation_error_deg": rot,
        "centre_error": centre, "radius": np.full(len(scores), float(radius)), "covered": (scores <= radius).astype(int),
        "gt_x": pairs.gt.c[:, 0], "gt_y": pairs.gt.c[:, 1], "gt_z": pairs.gt.c[:, 2],
    })


def _error_statistics(raw: list, aligned: list, method: str, unit_format: str) -> dict:
    def both(sets):
        e = [errors(p) for p in sets if p is not None]
        return np.concatenate([c for _, c in e]), np.concatenate([r for r, _ in e])

    unit = TRANSLATION_UNITS.get(unit_format, ("file units",))[0]
    return pair_error_statistics(both(raw), None if method == "none" else both(aligned), method, unit)


def run_calibrate(cal_est, cal_gt=None, test_est=None, test_gt=None, fmt: str = "auto", kind: str = "geodesic",
                  alpha: float = 0.1, w_rot=1.0, w_trans: float = 1.0, max_diff: float = 0.02,
                  split: str | None = None, cal_fraction: float = 0.5, seed: int = 0,
                  segments: int = 10, alignment: str = "none", n_to_align: int | None = None,
                  columns=None, time_unit: str | None = None, gt_format: str | None = None,
                  gt_time_unit: str | None = None, graph_uid: str | None = None,
                  gt_columns=None) -> CalibrationResult:
    """Calibrate a conformal region on (estimate, ground truth) files.

    Parameters
    ----------
    cal_est, cal_gt : str or Path
        Estimate and ground-truth files (calibration; also the test set where
        ``test_est`` is None and ``split`` is not ``"none"``). ``cal_gt`` None: one-file
        mode, the ground truth is read from ``cal_est`` with ``gt_columns`` and each row is
        a pair.
    test_est, test_gt : str or Path, optional
        Separate test files; ``split`` must then be None. ``test_gt`` None with
        ``test_est`` given: one-file mode for the test file (needs ``gt_columns``).
    fmt : str
        One of :data:`~egocp.data.formats.FORMATS` for the estimate files (``auto``: detected
        per file), and the ground-truth files unless ``gt_format`` is given.
    gt_format, gt_time_unit, gt_columns : optional
        The ground-truth files' format, time unit and CSV columns where they differ from
        ``fmt``, ``time_unit`` and ``columns`` (a TUM estimate in nanoseconds against a TUM,
        Aria or EuRoC ground truth; a CSV holding both).
    graph_uid : str, optional
        The world frame to keep from Aria MPS files with several (:func:`read_input`).
    kind : {"geodesic", "chordal", "vector"}
    alpha : float
        Miscoverage level in (0, 1).
    w_rot : float or "balanced"
        Rotation weight; ``"balanced"`` fits ``w_rot = l^2`` on the calibration pairs only
        (after the alignment), :func:`egocp.pose_cp.balanced_weight`.
    w_trans : float
        Translation weight.
    max_diff : float
        Pairing tolerance, seconds (timed formats): nearest time, each ground-truth pose at
        most once (evo's rule; evo's default is 0.01 s, this one 0.02 s as the TUM
        benchmark's ``associate.py``).
    split : {"random", "time", "sequence", "none"} or None
        How the one pair of files is split where no test files are given (None:
        ``"random"``); must be None with test files. See :func:`split_pairs`.
    cal_fraction, seed, segments
        See :func:`split_pairs`; used only without test files.
    alignment : {"none", "origin", "se3", "sim3"}
        See :func:`align_estimates`; ``n_to_align`` its ``n``.
    columns, time_unit
        The ``csv`` format's column mapping and time unit (:func:`read_input`).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ValueError
        Naming the option: bad combinations, an estimate that is its own ground truth
        (one file read with the same columns), the readers' and the pairing's errors.
    """
    if cal_gt is None:
        if gt_columns is None:
            raise ValueError("--cal-gt: required, unless --gt-columns names the ground-truth columns of the "
                             "--cal-est file (one file holding both)")
        cal_gt = cal_est
    if test_est is not None and test_gt is None and gt_columns is not None:
        test_gt = test_est
    if (test_est is None) != (test_gt is None):
        raise ValueError("--test-est and --test-gt: give both or neither")
    opts = ReadOptions(fmt, columns, time_unit, gt_format, gt_columns, gt_time_unit, graph_uid)
    read, notes = {}, []
    # 1-2: read the files and pair their poses
    cal_pairs = _pair_files("--cal-est", "--cal-gt", cal_est, cal_gt, opts, max_diff, read, notes)
    test_pairs = None
    if test_est is not None:
        if split is not None:
            raise ValueError(f"--split {split}: not with --test-est/--test-gt (the files define the split)")
        test_pairs = _pair_files("--test-est", "--test-gt", test_est, test_gt, opts, max_diff, read, notes)
        cal, test, how = cal_pairs, test_pairs, Split("files")
        same = checks.same_test_files(cal_est, cal_gt, test_est, test_gt)
        notes += [] if same is None else [same]
    else:
        # 3: split one set of pairs
        cal, test, how = split_pairs(cal_pairs, split or "random", cal_fraction, seed, segments)
    split_note = checks.split_warning(how.method)
    notes += [] if split_note is None else [split_note]

    # 4: alignment (fitted on the calibration pairs only; applied to every estimate pose)
    raw = [cal, test]
    cal, test, alignment_info, hint = align_estimates(cal, test, alignment, n_to_align)
    unit_format = read["--cal-gt"]

    # 5: scores (a balanced rotation weight is fitted on the calibration pairs only)
    weights = _weights(w_rot, w_trans, kind, cal)
    fixed = {"w_rot": weights["w_rot"], "w_trans": weights["w_trans"]}
    cal_scores = score_pairs(cal, kind, **fixed)
    test_scores = None if test is None else score_pairs(test, kind, **fixed)
    for which, s in (("calibration", cal_scores), ("test", test_scores)):
        zero = None if s is None else checks.zero_scores(s, which, "--cal-est" if which == "calibration" else
                                                         "--test-est", "--cal-gt" if which == "calibration" else
                                                         "--test-gt")
        notes += [] if zero is None else [zero]

    # 6: split CP
    with warnings.catch_warnings():  # too few pairs: said below, once, in the CLI's words
        warnings.filterwarnings("ignore", message="conformal_quantile: .* too few", category=UserWarning)
        cp = SplitCP(alpha=alpha).calibrate(cal_scores)
    radius = float(cp.threshold())
    same_file = checks.same_path(cal_est, cal_gt)
    summary = {
        "schema_version": SCHEMA_VERSION,
        "egocp_version": __version__,
        "alpha": alpha,
        "score": kind,
        **weights,
        "format": unit_format,
        "formats": {option.lstrip("-").replace("-", "_"): f for option, f in read.items()},
        "units": units(unit_format, kind),
        "files": {"cal_est": str(cal_est), "cal_gt": str(cal_gt),
                  **({"test_est": str(test_est), "test_gt": str(test_gt)} if test_est is not None else {})},
        "pairing": _pairing_info(read, same_file, opts, max_diff, {"cal": cal_pairs, "test": test_pairs}),
        "split": how.to_json(),
        "alignment": alignment_info,
        "n_pairs": len(cal_pairs) + (len(test_pairs) if how.method == "files" else 0),
        "n_cal": len(cal),
    }
    if how.method == "files":
        summary["n_cal_unmatched"] = cal_pairs.n_unmatched
    else:
        summary["n_unmatched"] = cal_pairs.n_unmatched
        if how.method == "none":
            summary["n_cal_unmatched"] = cal_pairs.n_unmatched
    summary["threshold"] = radius
    summary["threshold_infinite"] = math.isinf(radius)
    summary["n_cal_min"] = min_calibration_pairs(alpha)
    if kind in ("geodesic", "chordal"):
        size = cp.region_size(kind=kind, **fixed)
        summary["region_rotation_deg"] = float(size.rotation_deg)
        summary["region_translation"] = float(size.translation)
    frames = [_frame_rows("cal", cal, cal_scores, radius)]
    summary["cal_coverage"] = coverage(cal_scores <= radius)
    if test is not None:
        summary["n_test"] = len(test)
        if how.method == "files":
            summary["n_test_unmatched"] = test.n_unmatched
        summary["test_coverage"] = coverage(cp.covers(test_scores))
        frames.append(_frame_rows("test", test, test_scores, radius))
    summary["error_statistics"] = _error_statistics(raw, [cal, test], alignment_info["method"], unit_format)
    notes += [] if hint is None else [hint]
    if how.method == "files":
        gap = frame_gap_note(test)
        notes += [] if gap is None else [gap]
    if math.isinf(radius):
        notes.append(f"n_cal = {len(cal)} calibration pairs are too few for alpha = {alpha}: the threshold is "
                     f"infinite (the region is the whole space); a finite one needs at least "
                     f"{summary['n_cal_min']} pairs")
    summary["warnings"] = notes
    return CalibrationResult(summary, FrameTable.concat(frames), notes)

