"""``run_calibrate``: the steps of :mod:`egocp.calibrate.steps` chained, with the checks of
:mod:`egocp.calibrate.checks`, into one :class:`~egocp.calibrate.result.CalibrationResult`.

numpy and scipy only.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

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
from egocp.calibrate.exchangeability import block_split_coverage, exchangeability_warning
from egocp.calibrate.options import CalibrateOptions, ReadOptions
from egocp.calibrate.relative import drift_warning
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
    read_group_input,
    read_input,
    score_pairs,
    score_weights,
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
                read: dict, notes: list, groups: str | None = None,
                difficulty: tuple = ("angular", DEFAULT_WINDOW_S), adaptive=None) -> PosePairs:
    """Read one (estimate, ground truth) pair of files and pair their poses (steps 1-2).

    ``est_option``, ``gt_option``: the files' parameters (``cal_est``, ``cal_gt``), which errors
    name; ``read`` receives the format each file was read as, ``notes`` the warnings; ``groups``
    a column of the estimate CSV that the pairs carry as ``columns["group"]``.
    ``difficulty``: ``(kind, window)`` of the causal speed each pair gets as
    ``columns["difficulty"]``, from the whole estimate trajectory as read (before pairing and
    alignment; :mod:`egocp.calibrate.conditional`). ``adaptive``: a difficulty object whose
    inputs each pair gets too, from the same trajectory on the same clock
    (:func:`egocp.calibrate.adaptive.attach_inputs`)."""
    pairs, est, clock = _paired(est_option, gt_option, est_path, gt_path, opts, max_diff, read, notes, groups)
    speed = CausalSpeed(*difficulty, timed=clock == "seconds")
    pairs = pairs.with_columns(difficulty=causal_difficulty(est.timestamps, est.poses, pairs.timestamps, speed, clock))
    if adaptive is not None:
        from egocp.calibrate.adaptive import attach_inputs

        rows = clock == "row index"
        times = np.arange(len(est), dtype=np.float64) if rows else est.timestamps
        pairs = attach_inputs(pairs, times, est.poses, None if rows else pairs.timestamps, adaptive)
    return pairs


def _paired(est_option: str, gt_option: str, est_path, gt_path, opts: ReadOptions, max_diff: float,
            read: dict, notes: list, groups: str | None = None) -> tuple:
    """:func:`_pair_files`' reading and pairing: ``(pairs, estimate trajectory, clock)``, the clock
    what the estimate's times are (:func:`~egocp.calibrate.conditional.difficulty_clock`; seconds
    for a file timed by ``read.fps``)."""
    loaded, extra = {}, {}
    for option, path, gt in ((est_option, est_path, False), (gt_option, gt_path, True)):
        f, cols, unit = opts.for_role(gt)
        if groups is not None and not gt:
            loaded[option], read[option], extra["group"] = read_group_input(path, f, cols, unit, option, groups)
            continue
        loaded[option], read[option] = read_input(path, f, cols, unit, option=option, graph_uid=opts.graph_uid)
    if opts.columns is not None and "csv" not in (read[est_option], read[gt_option]):
        raise ValueError(f"read.columns: no file is read as csv ({est_option} {est_path} is read as "
                         f"{read[est_option]}, {gt_option} {gt_path} as {read[gt_option]}), so the columns name nothing")
    if opts.gt_columns is not None and read[gt_option] != "csv":
        raise ValueError(f"read.gt_columns: {gt_option} {gt_path} is read as {read[gt_option]}, not csv, so the "
                         "columns name nothing")
    if opts.graph_uid is not None and "aria" not in (read[est_option], read[gt_option]):
        raise ValueError(f"read.graph_uid: only for Aria MPS files, but {est_option} {est_path} is read as "
                         f"{read[est_option]} and {gt_option} {gt_path} as {read[gt_option]}")
    est_cols, gt_cols = opts.for_role(False)[1], opts.for_role(True)[1]
    clock = _clock(read, est_option, est_path, gt_path, opts)
    if opts.fps is not None:
        loaded = _timed_by_fps(loaded, read, {est_option: est_cols, gt_option: gt_cols}, opts.fps)
        clock = "seconds" if clock == "row index" else clock
    est, gt = loaded[est_option], loaded[gt_option]
    if checks.same_path(est_path, gt_path):
        csv_both = read[est_option] == read[gt_option] == "csv"
        checks.same_input(est_option, gt_option, est_path, _parsed(est_cols) if csv_both else None,
                          _parsed(gt_cols) if csv_both else None)
        # one file holding both (absolute-pose-regression results): each row is a pair
        return (_with_warning_names(pair_poses(est, gt, "kitti", None, name=f"{est_option} {est_path}",
                                               columns=extra), est_option, est_path), est, clock)
    how, note = pairing_format(read[est_option], read[gt_option], est_cols, gt_cols)
    if note is not None and note not in notes:
        notes.append(note)
    dup = len(est) - len(np.unique(est.timestamps)) if how == "tum" else 0
    pairs = _with_warning_names(pair_poses(est, gt, how, max_diff, name=f"{est_option} {est_path}",
                                           columns=extra), est_option, est_path)
    if dup:
        notes.append(f"{est_path}: {dup} estimate poses repeat an earlier timestamp; a ground-truth pose is "
                     "paired once, so only one pose of each repeated time is paired and scored")
    if pairs.notes and not (dup and pairs.n_estimate <= len(gt)):   # repeats alone: said above
        notes.extend(pairs.notes)
    return pairs, est, clock


def _timed_by_fps(loaded: dict, read: dict, columns: dict, fps: float) -> dict:
    """The files without times (KITTI, a CSV without ``t``) timed ``row / fps`` seconds; refused
    (naming ``read.fps``) where every file carries its own times."""
    from egocp.calibrate.options import fps_timed_message
    from egocp.calibrate.steps import is_timed
    from egocp.data.trajectories import Trajectory

    untimed = [o for o in loaded if not is_timed(read[o], columns[o])]
    if not untimed:
        raise ValueError(fps_timed_message())
    return {o: Trajectory(np.arange(len(t), dtype=np.float64) / fps, t.poses) if o in untimed else t
            for o, t in loaded.items()}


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


def _frame_rows(name: str, pairs: PosePairs, scores: np.ndarray, radius: float, edges=None) -> FrameTable:
    from egocp.geometry import matrix_to_quat_wxyz

    rot, centre = errors(pairs)
    # relative pairs carry the later frame's ground-truth centre (their own gt is a motion)
    gt_c = [pairs.columns.get(f"gt_{a}", pairs.gt.c[:, k]) for k, a in enumerate("xyz")]
    extra = {"group": pairs.columns["group"]} if "group" in pairs.columns else {}
    difficulty = np.asarray(pairs.columns["difficulty"], dtype=np.float64)
    q = matrix_to_quat_wxyz(pairs.est.R).reshape(-1, 4)      # the (aligned) estimate, for --save_results
    return FrameTable({
        "set": np.full(len(scores), name), "timestamp": pairs.timestamps, "score": scores, "rotation_error_deg": rot,
        "centre_error": centre, "radius": np.full(len(scores), float(radius)),
        "covered": (scores <= radius).astype(int), "difficulty": difficulty, "quartile": strata_of(difficulty, edges),
        "gt_x": gt_c[0], "gt_y": gt_c[1], "gt_z": gt_c[2], **extra,
        "est_x": pairs.est.c[:, 0], "est_y": pairs.est.c[:, 1], "est_z": pairs.est.c[:, 2],
        "est_qw": q[:, 0], "est_qx": q[:, 1], "est_qy": q[:, 2], "est_qz": q[:, 3],
    })


@dataclass(frozen=True, eq=False)
class _Fitted:
    """Steps 3-6 of one run: the sets, the alignment, the weights, the scores and split CP."""

    cal: PosePairs
    test: PosePairs | None
    how: Split
    raw: list
    alignment: dict
    hint: str | None
    weights: dict
    cal_scores: np.ndarray
    test_scores: np.ndarray | None
    cp: SplitCP
    relation: dict

    @property
    def radius(self) -> float:
        return float(self.cp.threshold())

    @property
    def test_coverage(self) -> float | None:
        return None if self.test is None else coverage(self.cp.covers(self.test_scores))


def _fit(pairs: PosePairs, test_pairs: PosePairs | None, o: CalibrateOptions, split: str, seed: int) -> _Fitted:
    """Split (unless ``test_pairs`` are separate files), align on the calibration pairs, form the
    relative pairs (``relation relative``), fit the weights, score and calibrate split CP: what
    every run does, and what the block-split check repeats for each of its seeds."""
    if o.relation == "relative":
        cal, test, how, raw, alignment_info, hint, relation = _relative_sets(pairs, test_pairs, o, split, seed)
    else:
        if test_pairs is not None:
            cal, test, how = pairs, test_pairs, Split("files")
        else:
            cal, test, how = split_pairs(pairs, split, o.cal_fraction, seed, o.segments)
        raw = [cal, test]
        cal, test, alignment_info, hint = align_estimates(cal, test, o.alignment, o.n_to_align)
        relation = {"kind": "absolute"}
    weights = score_weights(o.w_rot, o.w_trans, o.kind, cal)
    fixed = {"w_rot": weights["w_rot"], "w_trans": weights["w_trans"]}
    cal_scores = score_pairs(cal, o.kind, **fixed)
    test_scores = None if test is None else score_pairs(test, o.kind, **fixed)
    with warnings.catch_warnings():  # too few pairs: said by run_calibrate, once
        warnings.filterwarnings("ignore", message="conformal_quantile: .* too few", category=UserWarning)
        cp = SplitCP(alpha=o.alpha).calibrate(cal_scores)
    return _Fitted(cal, test, how, raw, alignment_info, hint, weights, cal_scores, test_scores, cp, relation)


def _relative_sets(pairs: PosePairs, test_pairs: PosePairs | None, o: CalibrateOptions, split: str, seed: int):
    """The calibration and test relative pairs (:mod:`egocp.calibrate.relative`): split, the
    alignment fitted on the frames of the calibration relative pairs and applied to every
    estimate pose, then the relative motions."""
    from egocp.calibrate.relative import relative_pairs, relative_split

    delta, unit = o.delta if o.delta is not None else 1, o.delta_unit or "f"
    if test_pairs is not None:
        cal_split, _ = relative_split(pairs, "none", o.cal_fraction, seed, o.segments, delta, unit)
        test_split, _ = relative_split(test_pairs, "none", o.cal_fraction, seed, o.segments, delta, unit)
        sources, how = [(pairs, cal_split, cal_split.cal), (test_pairs, test_split, test_split.cal)], Split("files")
        dropped = 0
    else:
        rs, how = relative_split(pairs, split, o.cal_fraction, seed, o.segments, delta, unit)
        sources, dropped = [(pairs, rs, rs.cal), (pairs, rs, rs.test)], rs.n_dropped
        if how.method == "none":
            sources[1] = None
    # the alignment, fitted on the frames of the calibration relative pairs, applied to every estimate pose
    fit_on = pairs.take(sources[0][1].fit_index())
    _, aligned, alignment_info, hint = align_estimates(fit_on, pairs, o.alignment, o.n_to_align)
    aligned_other = None if test_pairs is None else align_estimates(fit_on, test_pairs, o.alignment,
                                                                    o.n_to_align)[1]
    if "fitted_on" in alignment_info:
        alignment_info = {**alignment_info, "fitted_on": alignment_info["fitted_on"].replace(
            "calibration pairs", "frames of the calibration relative pairs", 1)}
    sets, raw = [], []
    for k, entry in enumerate(sources):
        if entry is None:
            sets.append(None)
            raw.append(None)
            continue
        src, rs_k, (i, j) = entry
        src_aligned = aligned if (k == 0 or test_pairs is None) else aligned_other
        centres = {f"gt_{a}": src.gt.c[rs_k.order[j], n] for n, a in enumerate("xyz")}
        sets.append(relative_pairs(src_aligned, rs_k.order, i, j).with_columns(**centres))
        raw.append(relative_pairs(src, rs_k.order, i, j))
    relation = {"kind": "relative", "delta": delta, "delta_unit": unit,
                "n_relative_pairs": {"cal": len(sets[0]), **({"test": len(sets[1])} if sets[1] is not None else {})},
                "n_dropped_straddling": dropped,
                "pairs": "consecutive (evo_rpe without --all_pairs): each relative pair starts where the previous "
                         "one ends; scored at the later frame",
                "description": f"relative pose error over {delta} {'frames' if unit == 'f' else 'seconds'} (evo_rpe): "
                               "E_est = est_i^-1 est_j against E_gt = gt_i^-1 gt_j; rotation part = evo's "
                               "angle_deg, centre part = evo's trans_part"}
    return sets[0], sets[1], how, raw, alignment_info, hint, relation


def _error_statistics(raw: list, aligned: list, method: str, unit_format: str) -> dict:
    def both(sets):
        e = [errors(p) for p in sets if p is not None]
        return np.concatenate([c for _, c in e]), np.concatenate([r for r, _ in e])

    unit = TRANSLATION_UNITS.get(unit_format, ("file units",))[0]
    return pair_error_statistics(both(raw), None if method == "none" else both(aligned), method, unit)


def _check_relation_input(o: CalibrateOptions, read: dict) -> None:
    """Refuse ``delta_unit s`` where an estimate file carries no times (KITTI, EPIC-Fields frame
    numbers, a csv without a ``t`` column): its "seconds" would be frame indices."""
    if o.relation != "relative" or (o.delta_unit or "f") != "s":
        return
    from egocp.calibrate.steps import is_timed

    for option in ("cal_est", "test_est"):
        if option in read and (read[option] == "epic" or not is_timed(read[option], o.read.for_role(False)[1])):
            raise ValueError(f"delta_unit s: {option} is read as {read[option]}, which carries no times (its poses "
                             "are timed by frame number or row index); give delta in frames (delta_unit f)")


def _fit_fraction(o: CalibrateOptions) -> float:
    from egocp.difficulty.adaptive import DEFAULT_FIT_FRACTION

    return DEFAULT_FIT_FRACTION if o.fit_fraction is None else float(o.fit_fraction)


def _adaptive_difficulty(o: CalibrateOptions):
    """The (unfitted) difficulty object of ``o.adaptive`` on the run's causal difficulty, or None."""
    if o.adaptive == "none":
        return None
    from egocp.difficulty.adaptive import make_difficulty

    return make_difficulty(o.adaptive, CausalSpeed(o.difficulty, o.difficulty_window))


def _with_adaptive_columns(frames: FrameTable, region) -> FrameTable:
    """``frames`` with the adaptive region's per-pair columns (calibration rows first, as ``frames``)."""
    if region is None:
        return frames
    return FrameTable({**{c: frames[c] for c in frames.columns}, **region.frame_columns})


def _adaptive_notes(region, alpha) -> list:
    """A note where the adaptive threshold (or a Mondrian bin's) is infinite."""
    thr = region.threshold
    infinite = [k for k, v in thr.items() if math.isinf(v)] if isinstance(thr, dict) else (
        ["all"] if math.isinf(thr) else [])
    if not infinite:
        return []
    where = f" in bin(s) {', '.join(map(str, infinite))}" if isinstance(thr, dict) else ""
    return [f"adaptive {region.method}: the calibrating part ({region.n_calibrating} pairs) is too small for alpha = "
            f"{alpha}{where}: the adaptive threshold is infinite (each needs at least {min_calibration_size(alpha)} "
            "pairs); lower --fit-fraction"]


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
    adaptive = _adaptive_difficulty(o)
    cal_pairs = _pair_files("cal_est", "cal_gt", cal_est, cal_gt, o.read, o.max_diff, read, notes, o.groups, speed,
                            adaptive)
    test_pairs = None
    if test_est is not None:
        test_pairs = _pair_files("test_est", "test_gt", test_est, test_gt, o.read, o.max_diff, read, notes, None,
                                 speed, adaptive)
        same = checks.same_test_files(cal_est, cal_gt, test_est, test_gt)
        notes += [] if same is None else [same]
    _check_relation_input(o, read)
    # 3-6: split one set of pairs (or take the test files), align on the calibration pairs only,
    # score (a balanced rotation weight is fitted on the calibration pairs only) and split CP
    fit = _fit(cal_pairs, test_pairs, o, o.split_method, o.seed)
    cal, test, how, raw = fit.cal, fit.test, fit.how, fit.raw
    if how.method == "group":
        how = replace(how, group_column=o.groups)
    alignment_info, hint, weights = fit.alignment, fit.hint, fit.weights
    cal_scores, test_scores, cp = fit.cal_scores, fit.test_scores, fit.cp
    split_note = checks.split_warning(how.method)
    notes += [] if split_note is None else [split_note]
    unit_format = read["cal_gt"]
    fixed = {"w_rot": weights["w_rot"], "w_trans": weights["w_trans"]}
    for which, s, role in (("calibration", cal_scores, "cal"), ("test", test_scores, "test")):
        zero = None if s is None else checks.zero_scores(s, which, _WARNING_NAMES[f"{role}_est"],
                                                         _WARNING_NAMES[f"{role}_gt"])
        notes += [] if zero is None else [zero]
    radius = fit.radius
    region = {}
    if o.kind in ("geodesic", "chordal"):
        size = cp.region_size(kind=o.kind, **fixed)
        region = {"region_rotation_deg": float(size.rotation_deg), "region_translation": float(size.translation)}
    # 7: the causal difficulty's quartiles, edged on the calibration pairs alone
    clocks = [_clock(read, "cal_est", cal_est, cal_gt, o.read)]
    clocks += [] if test_est is None else [_clock(read, "test_est", test_est, test_gt, o.read)]
    if o.read.fps is not None:
        clocks = ["seconds" if c == "row index" else c for c in clocks]
    definition = difficulty_definition(CausalSpeed(*speed, timed=clocks[0] == "seconds"), clocks[0],
                                       TRANSLATION_UNITS.get(read["cal_est"], ("file units",))[0])
    edges, cond_note = difficulty_edges(cal.columns["difficulty"], clocks)
    notes += [] if cond_note is None else [f"conditional coverage: {cond_note}"]
    frames = [_frame_rows("cal", cal, cal_scores, radius, edges)]
    region_adaptive = None
    if adaptive is not None:          # fitted on the fitting part, calibrated on the rest of the calibration pairs
        from egocp.calibrate.adaptive import adaptive_region

        region_adaptive = adaptive_region(o.adaptive, adaptive, _fit_fraction(o), o.alpha, o.kind, fixed["w_rot"],
                                          fixed["w_trans"], cal, test, cal_scores, test_scores, radius,
                                          o.seed if how.method == "random" else None)
        notes += _adaptive_notes(region_adaptive, o.alpha)
    tested, reports = {}, {}
    if test is not None:
        tested = {"n_test": len(test), "test_coverage": fit.test_coverage,
                  "n_test_unmatched": test.n_unmatched if how.method == "files" else None}
        frames.append(_frame_rows("test", test, test_scores, radius, edges))
        drift = drift_warning(how.method, fit.test_coverage, test_scores, radius, o.alpha, o.relation)
        notes += [] if drift is None else [drift]
        if edges is not None:
            covered = {STANDARD: cp.covers(test_scores)}
            if region_adaptive is not None:
                covered[o.adaptive] = region_adaptive.test_covered
            reports = conditional_reports(covered, test.columns["difficulty"], test.timestamps, edges, definition)
            low = under_coverage_note(reports[STANDARD], o.alpha)
            notes += [] if low is None else [low]
    elif cond_note is None:
        cond_note = ("no test set (split none): no conditional coverage; the per-frame rows still carry each "
                     "calibration pair's difficulty and quartile")
    block = None
    if how.method == "random":
        block = block_split_coverage(lambda seed: _fit(cal_pairs, None, o, "sequence", seed).test_coverage,
                                     o.segments, o.cal_fraction)
        honest = exchangeability_warning(block, o.alpha)
        notes += [] if honest is None else [honest]
    error_statistics = _error_statistics(raw, [cal, test], alignment_info["method"], unit_format)
    frames = _with_adaptive_columns(FrameTable.concat(frames), region_adaptive)
    if not math.isinf(radius):
        weight_note = checks.rotation_weight_warning(weights["w_rot_method"], weights["w_rot"],
                                                     region.get("region_rotation_deg"), errors(cal)[0])
        notes += [] if weight_note is None else [weight_note]
    box = None
    if o.region == "box":
        from egocp.calibrate.box_region import box_region

        ball = {"score": o.kind, "threshold": radius, "rotation_deg": region.get("region_rotation_deg"),
                "translation": region.get("region_translation"), "test_coverage": tested.get("test_coverage")}
        box, columns = box_region(cal, test, o.alpha, ball)
        frames = FrameTable({**{c: frames[c] for c in frames.columns}, **columns})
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
        error_statistics=error_statistics, frames=frames, egocp_version=__version__,
        **region, **tested, relation=fit.relation, block_split_coverage=block, warnings=notes, region=o.region,
        box=box, difficulty=definition, adaptive=region_adaptive,
        difficulty_edges=None if edges is None else tuple(float(e) for e in edges),
        conditional_coverage=reports, conditional_note=cond_note)
