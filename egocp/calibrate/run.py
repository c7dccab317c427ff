"""``run_calibrate``: the steps of :mod:`egocp.calibrate.steps` chained, with the checks of
:mod:`egocp.calibrate.checks`, into one :class:`~egocp.calibrate.result.CalibrationResult`.

numpy and scipy only.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from egocp import __version__
from egocp.calibrate import checks
from egocp.calibrate.conditional import (
    STANDARD,
    causal_difficulty,
    conditional_reports,
    difficulty_clock,
    difficulty_definition,
    difficulty_edges,
    strata_of,
    under_coverage_note,
)
from egocp.calibrate.frames import FrameTable
from egocp.calibrate.options import CalibrateOptions, ReadOptions
from egocp.calibrate.result import SCHEMA_VERSION, CalibrationResult
from egocp.calibrate.stats import pair_error_statistics
from egocp.calibrate.steps import (
    TRANSLATION_UNITS,
    PosePairs,
    Split,
    align_estimates,
    errors,
    frame_gap_note,
    pair_poses,
    pairing_format,
    read_input,
    score_pairs,
    split_pairs,
)
from egocp.conformal import SplitCP, coverage, min_calibration_size
from egocp.difficulty.causal import DEFAULT_WINDOW_S, CausalSpeed

__all__ = ["run_calibrate", "SCHEMA_VERSION", "ReadOptions", "CalibrateOptions"]

#: How the warnings name the files: in the words of ``egocp calibrate``, as the JSON summary's
#: ``warnings`` have since schema 1 (errors name the parameters, ``cal_est``).
_WARNING_NAMES = {"cal_est": "--cal-est", "cal_gt": "--cal-gt", "test_est": "--test-est", "test_gt": "--test-gt"}


def _parsed(columns):
    from egocp.data.formats import parse_columns

    return None if columns is None else parse_columns(columns)


def _pair_files(est_option: str, gt_option: str, est_path, gt_path, opts: ReadOptions, max_diff: float,
                read: dict, notes: list, difficulty: tuple = ("angular", DEFAULT_WINDOW_S)) -> PosePairs:
    """Read one (estimate, ground truth) pair of files and pair their poses (steps 1-2).

    ``est_option``, ``gt_option``: the files' parameters (``cal_est``, ``cal_gt``), which errors
    name; ``read`` receives the format each file was read as, ``notes`` the warnings.
    ``difficulty``: ``(kind, window)`` of the causal speed each pair gets as
    ``columns["difficulty"]``, from the whole estimate trajectory as read (before pairing and
    alignment; :mod:`egocp.calibrate.conditional`)."""
    pairs, est, clock = _paired(est_option, gt_option, est_path, gt_path, opts, max_diff, read, notes)
    speed = CausalSpeed(*difficulty, timed=clock == "seconds")
    return pairs.with_columns(difficulty=causal_difficulty(est.timestamps, est.poses, pairs.timestamps, speed, clock))


def _paired(est_option: str, gt_option: str, est_path, gt_path, opts: ReadOptions, max_diff: float,
            read: dict, notes: list) -> tuple:
    """:func:`_pair_files`' reading and pairing: ``(pairs, estimate trajectory, clock)``, the clock
    what the estimate's times are (:func:`~egocp.calibrate.conditional.difficulty_clock`)."""
    loaded = {}
    for option, path, gt in ((est_option, est_path, False), (gt_option, gt_path, True)):
        f, cols, unit = opts.for_role(gt)
        loaded[option], read[option] = read_input(path, f, cols, unit, option=option, graph_uid=opts.graph_uid)
    est, gt = loaded[est_option], loaded[gt_option]
    est_cols, gt_cols = opts.for_role(False)[1], opts.for_role(True)[1]
    clock = _clock(read, est_option, est_path, gt_path, opts)
    if checks.same_path(est_path, gt_path):
        csv_both = read[est_option] == read[gt_option] == "csv"
        checks.same_input(est_option, gt_option, est_path, _parsed(est_cols) if csv_both else None,
                          _parsed(gt_cols) if csv_both else None)
        # one file holding both (absolute-pose-regression results): each row is a pair
        return (_with_warning_names(pair_poses(est, gt, "kitti", None, name=f"{est_option} {est_path}"),
                                    est_option, est_path), est, clock)
    how, note = pairing_format(read[est_option], read[gt_option], est_cols, gt_cols)
    if note is not None and note not in notes:
        notes.append(note)
    dup = len(est) - len(np.unique(est.timestamps)) if how == "tum" else 0
    pairs = _with_warning_names(pair_poses(est, gt, how, max_diff, name=f"{est_option} {est_path}"),
                                est_option, est_path)
    if dup:
        notes.append(f"{est_path}: {dup} estimate poses repeat an earlier timestamp; a ground-truth pose is "
                     "paired once, so only one pose of each repeated time is paired and scored")
    if pairs.notes and not (dup and pairs.n_estimate <= len(gt)):   # repeats alone: said above
        notes.extend(pairs.notes)
    return pairs, est, clock


def _clock(read: dict, est_option: str, est_path, gt_path, opts: ReadOptions) -> str:
    """What the estimate file's times are, for its causal difficulty: ``seconds``, ``row index``
    (no times, or one file holding both) or ``frame number`` (EPIC-Fields)."""
    return difficulty_clock(read[est_option], opts.for_role(False)[1], checks.same_path(est_path, gt_path))


def _with_warning_names(pairs: PosePairs, option: str, path) -> PosePairs:
    """``pairs`` with its notes and source naming the file as the warnings do (:data:`_WARNING_NAMES`)."""
    label, shown = f"{option} {path}", f"{_WARNING_NAMES[option]} {path}"
    return replace(pairs, source=shown,
                   notes=tuple(n.replace(label, shown, 1) if n.startswith(label) else n for n in pairs.notes))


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
    how, _ = pairing_format(read["cal_est"], read["cal_gt"], opts.for_role(False)[1], opts.for_role(True)[1])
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
        reason = str(exc).removeprefix("w_rot='balanced': ")
        raise ValueError(f"w_rot balanced: {reason}") from None
    return {"w_rot": float(value), "w_trans": float(w_trans), "w_rot_method": "balanced",
            "balanced_length_scale": float(length)}


def _frame_rows(name: str, pairs: PosePairs, scores: np.ndarray, radius: float, edges=None) -> FrameTable:
    rot, centre = errors(pairs)
    difficulty = np.asarray(pairs.columns["difficulty"], dtype=np.float64)
    return FrameTable({
        "set": np.full(len(scores), name), "timestamp": pairs.timestamps, "score": scores, "rotation_error_deg": rot,
        "centre_error": centre, "radius": np.full(len(scores), float(radius)), "covered": (scores <= radius).astype(int),
        "difficulty": difficulty, "quartile": strata_of(difficulty, edges),
        "gt_x": pairs.gt.c[:, 0], "gt_y": pairs.gt.c[:, 1], "gt_z": pairs.gt.c[:, 2],
    })


def _error_statistics(raw: list, aligned: list, method: str, unit_format: str) -> dict:
    def both(sets):
        e = [errors(p) for p in sets if p is not None]
        return np.concatenate([c for _, c in e]), np.concatenate([r for r, _ in e])

    unit = TRANSLATION_UNITS.get(unit_format, ("file units",))[0]
    return pair_error_statistics(both(raw), None if method == "none" else both(aligned), method, unit)


def run_calibrate(options: CalibrateOptions) -> CalibrationResult:
    """Calibrate a conformal region on (estimate, ground truth) files.

    Parameters
    ----------
    options : CalibrateOptions
        The files, score, split and alignment, and how the files are read (``options.read``);
        checked when made. ``CalibrateOptions(cal_est="est.txt", cal_gt="gt.txt")`` is the
        default run (a random half calibrates, ``alpha = 0.1``, the geodesic score, no
        alignment).

    Returns
    -------
    CalibrationResult
        Its fields; :meth:`~egocp.calibrate.result.CalibrationResult.to_json` the JSON summary.

    Raises
    ------
    TypeError
        Where ``options`` is not a :class:`CalibrateOptions`.
    ValueError
        Naming the field (``cal_est``, ``cal_fraction``, ``alignment``, ``read.fmt``, ...): a
        file that cannot be read or paired, an estimate that is its own ground truth (one
        file read with the same columns), a split that leaves a set empty, an alignment or a
        balanced weight that cannot be fitted.

    Examples
    --------
    >>> from egocp.calibrate import CalibrateOptions, run_calibrate           # doctest: +SKIP
    >>> r = run_calibrate(CalibrateOptions(cal_est="est.txt", cal_gt="gt.txt"))  # doctest: +SKIP
    >>> r.threshold, r.region_rotation_deg, r.test_coverage                    # doctest: +SKIP
    """
    if not isinstance(options, CalibrateOptions):
        raise TypeError(f"options: expected a CalibrateOptions, got {type(options).__name__}")
    o = options
    cal_est, cal_gt = o.cal_est, o.cal_est if o.cal_gt is None else o.cal_gt   # None: one file holding both
    test_est, test_gt = o.test_est, o.test_est if o.test_gt is None else o.test_gt
    read, notes = {}, []
    # 1-2: read the files and pair their poses
    speed = (o.difficulty, o.difficulty_window)
    cal_pairs = _pair_files("cal_est", "cal_gt", cal_est, cal_gt, o.read, o.max_diff, read, notes, speed)
    test_pairs = None
    if test_est is not None:
        test_pairs = _pair_files("test_est", "test_gt", test_est, test_gt, o.read, o.max_diff, read, notes, speed)
        cal, test, how = cal_pairs, test_pairs, Split("files")
        same = checks.same_test_files(cal_est, cal_gt, test_est, test_gt)
        notes += [] if same is None else [same]
    else:
        # 3: split one set of pairs
        cal, test, how = split_pairs(cal_pairs, o.split or "random", o.cal_fraction, o.seed, o.segments)
    split_note = checks.split_warning(how.method)
    notes += [] if split_note is None else [split_note]

    # 4: alignment (fitted on the calibration pairs only; applied to every estimate pose)
    raw = [cal, test]
    cal, test, alignment_info, hint = align_estimates(cal, test, o.alignment, o.n_to_align)
    unit_format = read["cal_gt"]

    # 5: scores (a balanced rotation weight is fitted on the calibration pairs only)
    weights = _weights(o.w_rot, o.w_trans, o.kind, cal)
    fixed = {"w_rot": weights["w_rot"], "w_trans": weights["w_trans"]}
    cal_scores = score_pairs(cal, o.kind, **fixed)
    test_scores = None if test is None else score_pairs(test, o.kind, **fixed)
    for which, s, role in (("calibration", cal_scores, "cal"), ("test", test_scores, "test")):
        zero = None if s is None else checks.zero_scores(s, which, _WARNING_NAMES[f"{role}_est"],
                                                         _WARNING_NAMES[f"{role}_gt"])
        notes += [] if zero is None else [zero]

    # 6: split CP
    with warnings.catch_warnings():  # too few pairs: said below, once
        warnings.filterwarnings("ignore", message="conformal_quantile: .* too few", category=UserWarning)
        cp = SplitCP(alpha=o.alpha).calibrate(cal_scores)
    radius = float(cp.threshold())
    region = {}
    if o.kind in ("geodesic", "chordal"):
        size = cp.region_size(kind=o.kind, **fixed)
        region = {"region_rotation_deg": float(size.rotation_deg), "region_translation": float(size.translation)}
    # 7: the causal difficulty's quartiles, edged on the calibration pairs alone
    clocks = [_clock(read, "cal_est", cal_est, cal_gt, o.read)]
    clocks += [] if test_est is None else [_clock(read, "test_est", test_est, test_gt, o.read)]
    definition = difficulty_definition(CausalSpeed(*speed, timed=clocks[0] == "seconds"), clocks[0],
                                       TRANSLATION_UNITS.get(read["cal_est"], ("file units",))[0])
    edges, cond_note = difficulty_edges(cal.columns["difficulty"], clocks)
    notes += [] if cond_note is None else [f"conditional coverage: {cond_note}"]
    frames = [_frame_rows("cal", cal, cal_scores, radius, edges)]
    tested, reports = {}, {}
    if test is not None:
        tested = {"n_test": len(test), "test_coverage": coverage(cp.covers(test_scores)),
                  "n_test_unmatched": test.n_unmatched if how.method == "files" else None}
        frames.append(_frame_rows("test", test, test_scores, radius, edges))
        if edges is not None:
            reports = conditional_reports({STANDARD: cp.covers(test_scores)}, test.columns["difficulty"],
                                          test.timestamps, edges, definition)
            low = under_coverage_note(reports[STANDARD], o.alpha)
            notes += [] if low is None else [low]
    elif cond_note is None:
        cond_note = ("no test set (split none): no conditional coverage; the per-frame rows still carry each "
                     "calibration pair's difficulty and quartile")
    error_statistics = _error_statistics(raw, [cal, test], alignment_info["method"], unit_format)
    notes += [] if hint is None else [hint]
    if how.method == "files":
        gap = frame_gap_note(test)
        notes += [] if gap is None else [gap]
    if math.isinf(radius):
        notes.append(f"n_cal = {len(cal)} calibration pairs are too few for alpha = {o.alpha}: the threshold is "
                     f"infinite (the region is the whole space); a finite one needs at least "
                     f"{min_calibration_size(o.alpha)} pairs")
    return CalibrationResult(
        alpha=o.alpha, kind=o.kind, **weights, format=unit_format, formats=dict(read),
        files={"cal_est": str(cal_est), "cal_gt": str(cal_gt),
               **({"test_est": str(test_est), "test_gt": str(test_gt)} if test_est is not None else {})},
        pairing=_pairing_info(read, checks.same_path(cal_est, cal_gt), o.read, o.max_diff,
                              {"cal": cal_pairs, "test": test_pairs}),
        split=how, alignment=alignment_info,
        n_pairs=len(cal_pairs) + (len(test_pairs) if how.method == "files" else 0), n_cal=len(cal),
        n_cal_unmatched=cal_pairs.n_unmatched, threshold=radius, cal_coverage=coverage(cal_scores <= radius),
        error_statistics=error_statistics, frames=FrameTable.concat(frames), egocp_version=__version__,
        **region, **tested, warnings=notes, difficulty=definition,
        difficulty_edges=None if edges is None else tuple(float(e) for e in edges),
        conditional_coverage=reports, conditional_note=cond_note)
