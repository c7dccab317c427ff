"""``egocp calibrate``: a conformal region for a user's own estimator (options, checks, printing).

The computation is :mod:`egocp.calibrate`, imported when the command runs. The option
choices are spelled out here so that ``--help`` imports nothing; a test keeps them equal to
the library's (:data:`egocp.calibrate.FORMATS`, :data:`~egocp.calibrate.ALIGN_METHODS`,
:data:`~egocp.calibrate.SPLITS`).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import argparse

from egocp.cli import HelpFormatter, flags
from egocp.cli.evo import POSE_RELATION_HINT, EvoParser, Refuse, StoreConstOnce, resolve_evo_spellings

__all__ = ["add_parser", "run", "calibrate", "check_calibrate_args", "check_outputs", "calibrate_options",
           "flag_message", "FLAGS", "TIME_SPLIT_NOTE"]

#: ``--format`` / ``--gt-format`` choices (:data:`egocp.data.formats.FORMATS`).
FORMATS = ("auto", "tum", "kitti", "euroc", "aria", "csv", "epic")
#: ``--align`` choices (:data:`egocp.geometry.align.ALIGN_METHODS`).
ALIGN_METHODS = ("none", "origin", "se3", "sim3")
#: ``--split`` choices (:data:`egocp.calibrate.SPLITS`).
SPLITS = ("random", "time", "sequence", "group", "none")
#: ``--relation`` and ``--delta-unit`` choices (:data:`egocp.calibrate.relative.RELATIONS`, ``DELTA_UNITS``).
RELATIONS = ("absolute", "relative")
DELTA_UNITS = ("f", "s")
#: ``--region`` choices (:data:`egocp.calibrate.REGIONS`).
REGIONS = ("ball", "box")
#: ``--difficulty`` choices (:data:`egocp.difficulty.causal.DIFFICULTY_KINDS`).
DIFFICULTY_KINDS = ("angular", "linear")
#: ``--difficulty-window``'s default, seconds (:data:`egocp.difficulty.causal.DEFAULT_WINDOW_S`).
DEFAULT_WINDOW_S = 0.1

#: Why a time split can under-cover (help text and docs/calibrate.md say the same).
TIME_SPLIT_NOTE = ("a time split can under-cover: the error distribution drifts along a trajectory, so its first "
                   "part is not exchangeable with the rest (on TUM fr1/xyz at alpha 0.1 a time split covers 0.865, "
                   "random splits 0.902 on average)")


#: The flag that sets each field of :class:`egocp.calibrate.CalibrateOptions` (``read.<name>``: a
#: field of its :class:`~egocp.calibrate.ReadOptions`). One table for both directions:
#: :func:`calibrate_options` reads each field from its flag's value, :func:`flag_message`
#: turns the fields an error names back into these flags.
FLAGS = {
    "cal_est": "--cal-est", "cal_gt": "--cal-gt", "test_est": "--test-est", "test_gt": "--test-gt",
    "kind": "--score", "alpha": "--alpha", "w_rot": "--w-rot", "w_trans": "--w-trans", "max_diff": "--max-diff",
    "split": "--split", "cal_fraction": "--cal-fraction", "seed": "--seed", "segments": "--segments",
    "alignment": "--align", "n_to_align": "--n-to-align", "region": "--region",
    "groups": "--groups", "relation": "--relation", "delta": "--delta", "delta_unit": "--delta-unit",
    "read.fmt": "--format", "read.columns": "--columns", "read.time_unit": "--time-unit",
    "read.gt_format": "--gt-format", "read.gt_columns": "--gt-columns", "read.gt_time_unit": "--gt-time-unit",
    "read.graph_uid": "--graph-uid", "read.fps": "--fps",
    "difficulty": "--difficulty", "difficulty_window": "--difficulty-window", "adaptive": "--adaptive",
    "fit_fraction": "--fit-fraction",
}

#: The output options of ``calibrate`` and the input options they must never overwrite.
OUTPUTS = ("json", "per_frame", "plot", "save_results")
INPUTS = ("cal_est", "cal_gt", "test_est", "test_gt")


#: Options whose flag is not their attribute with ``-`` for ``_`` (evo's spelling comes first).
_SPELLED = {"save_results": "--save_results"}


def _opt(dest: str) -> str:
    return _SPELLED.get(dest) or "--" + dest.replace("_", "-")


def flag_message(message: str) -> str:
    """A library message with the fields it names shown as their flags (:data:`FLAGS`).

    A field is named at the start of the message, after ``", "``, ``" and "`` or ``" with "``,
    or anywhere where its name holds ``_`` or ``.`` (the library's messages write them so):

    >>> flag_message("cal_fraction 0.9 with segments 3: 3 of 3 blocks would calibrate")
    '--cal-fraction 0.9 with --segments 3: 3 of 3 blocks would calibrate'
    >>> flag_message("split: the time split is not random; see read.fmt")
    '--split: the time split is not random; see --format'
    """
    return flags.flag_message(message, FLAGS)


def calibrate_options(args):
    """The :class:`~egocp.calibrate.CalibrateOptions` of parsed ``calibrate`` arguments: each field
    from its flag (:data:`FLAGS`), a flag not given leaving the field's default.

    Raises
    ------
    ValueError
        The options' own checks, naming the flags (:func:`flag_message`).
    """
    from egocp.calibrate import CalibrateOptions, ReadOptions

    top, read = flags.field_values(args, FLAGS)
    try:
        return CalibrateOptions(**top, read=ReadOptions(**read))
    except ValueError as exc:
        raise ValueError(flag_message(str(exc))) from None


def weight(text: str):
    """``--w-rot``'s value: a number or ``balanced`` (argparse type)."""
    if text == "balanced":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'balanced', got {text!r}") from None


def delta(text: str):
    """``--delta``'s value: a whole number (frames) or a decimal (seconds) (argparse type)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of frames or seconds, got {text!r}") from None


def check_calibrate_args(args) -> None:
    """Refuse flags given together that make no sense, naming them (``ValueError``).

    These depend on which flags were typed (a ``--seed`` with a split that is not random);
    the values themselves are checked by :class:`~egocp.calibrate.CalibrateOptions`
    (:func:`calibrate_options`).
    """
    if args.test_est or args.test_gt:
        given = [_opt(d) for d in ("split", "cal_fraction", "seed", "segments") if getattr(args, d) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: not with --test-est/--test-gt (the test files define the split)")
        return
    split = args.split or ("group" if getattr(args, "groups", None) else "random")
    if args.cal_fraction is not None and split == "none":
        raise ValueError("--cal-fraction: not with --split none (every pair calibrates)")
    if args.segments is not None and split != "sequence":
        raise ValueError(f"--segments: only with --split sequence (the split is {split})")
    if args.seed is not None and split in ("time", "none"):
        raise ValueError(f"--seed: the {split} split is not random")


def _resolved(option: str, path: str) -> Path:
    """``path`` with its links followed; a loop is an error naming ``option`` (``OSError``)."""
    try:
        return Path(path).expanduser().resolve(strict=False)
    except (OSError, RuntimeError) as exc:     # a symbolic-link loop (RuntimeError before Python 3.13)
        raise OSError(f"{option} {path}: cannot resolve the path ({getattr(exc, 'strerror', None) or exc})") from None


def _same_file(a_option: str, a: str, b_option: str, b: str) -> bool:
    """Whether two paths name the same file (hard and symbolic links included); a path that
    cannot be resolved is blamed on its own option."""
    ra, rb = _resolved(a_option, a), _resolved(b_option, b)
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return ra == rb


def check_outputs(args, outputs=OUTPUTS, inputs=INPUTS) -> None:
    """Refuse an output that is an input or another output (``ValueError``) or that cannot be
    written at all (``OSError``), before anything is computed."""
    outs = [(d, getattr(args, d)) for d in outputs if getattr(args, d, None)]
    ins = [(d, getattr(args, d)) for d in inputs if getattr(args, d, None)]
    for d_in, path_in in ins:
        _resolved(_opt(d_in), path_in)          # a link loop is blamed on its own option
    for i, (d, path) in enumerate(outs):
        if path == "-":
            raise ValueError(f"{_opt(d)} -: give a file name (standard output is not supported; the summary is "
                             "printed there)")
        for d_in, path_in in ins:
            if _same_file(_opt(d), path, _opt(d_in), path_in):
                raise ValueError(f"{_opt(d)} {path}: is the input {_opt(d_in)} {path_in}; "
                                 "refusing to overwrite an input file")
        for d2, path2 in outs[:i]:
            if _same_file(_opt(d2), path2, _opt(d), path):
                raise ValueError(f"{_opt(d2)} {path2} and {_opt(d)} {path}: the same file; give two outputs "
                                 "different paths")
        if d == "save_results" and not path.lower().endswith(".zip"):
            raise ValueError(f"--save_results {path}: the archive's name must end in .zip (it is a zip of the JSON "
                             "summary, the per-frame CSV and the aligned estimate poses)")
        if d == "plot":
            from egocp._extras import require

            Figure = require("matplotlib.figure", "plot", "--plot").Figure

            suffix = Path(path).suffix.lower().lstrip(".")
            kinds = Figure().canvas.get_supported_filetypes()
            if suffix not in kinds:
                raise ValueError(f"--plot {path}: the file name must end in an image type matplotlib writes "
                                 f"({', '.join('.' + k for k in sorted(kinds))})")
        p = Path(path)
        if p.is_dir():
            raise OSError(f"{_opt(d)} {path}: is a folder, not a file")
        folder = p.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise OSError(f"{_opt(d)} {path}: {folder} is not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OSError(f"{_opt(d)} {path}: the folder {folder} is not writable")


def _add(out, option: str, path, write, suffix: str = ".tmp"):
    """``out.add(...)`` with an OS error turned into one line naming the option and the path."""
    try:
        return out.add(path, write, suffix=suffix)
    except OSError as exc:
        raise OSError(f"{option} {path}: cannot write ({exc.strerror or exc})") from None


def _sha256(path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_outputs(args, result, table=None, figure=None) -> dict:
    """Write ``--per-frame``, ``--plot``, ``--save_results`` and ``--json`` as one set (:class:`egocp._io.OutputSet`).

    Every file is written to its temporary file first, the JSON last, recording the
    SHA-256 of the CSV and the image it goes with (``"outputs"``), so a reader can check that
    the three come from one run; then all are renamed. An error, Ctrl-C or SIGTERM before
    that leaves every earlier output as it was and no temporary file behind. Returns the
    summary (:meth:`~egocp.calibrate.CalibrationResult.to_json` with its ``"outputs"``).

    ``table`` and ``figure`` (a result -> its :class:`~egocp.calibrate.frames.FrameTable`, its
    matplotlib figure) draw another command's result (``egocp forecast``'s); default
    :func:`~egocp.calibrate.outputs.per_frame_table` and
    :func:`~egocp.calibrate.outputs.calibration_figure`. ``--save_results`` is written where
    ``args`` has it.
    """
    from egocp._io import OutputSet
    from egocp.calibrate.outputs import calibration_figure, per_frame_table, summary_json

    table, figure = table or per_frame_table, figure or calibration_figure
    with OutputSet() as out:
        written = {}
        if args.per_frame:
            tmp = _add(out, "--per-frame", args.per_frame, table(result).to_csv, suffix=".csv")
            written["per_frame"] = {"path": str(args.per_frame), "sha256": _sha256(tmp)}
        if args.plot:
            fig = figure(result)
            fmt = Path(args.plot).suffix.lower().lstrip(".")       # checked by check_outputs
            tmp = _add(out, "--plot", args.plot, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                       suffix=f".{fmt}")
            written["plot"] = {"path": str(args.plot), "sha256": _sha256(tmp)}
        if getattr(args, "save_results", None):
            from egocp.calibrate.outputs import results_archive

            inner = summary_json(result.to_json(outputs=dict(written)))
            tmp = _add(out, "--save_results", args.save_results, lambda tmp: results_archive(tmp, inner, result),
                       suffix=".zip")
            written["save_results"] = {"path": str(args.save_results), "sha256": _sha256(tmp)}
        summary = result.to_json(outputs=written)
        if args.json:
            text = summary_json(summary)
            _add(out, "--json", args.json, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return summary


def calibrate(args):
    """Run ``egocp calibrate`` (checks, computation, outputs) and return its
    :class:`~egocp.calibrate.CalibrationResult`."""
    resolve_evo_spellings(args)
    check_calibrate_args(args)
    options = calibrate_options(args)
    check_outputs(args)
    from egocp.calibrate import run_calibrate
    from egocp.cli import terminate_as_exit

    with terminate_as_exit():
        try:
            result = run_calibrate(options)
        except ValueError as exc:
            raise ValueError(flag_message(str(exc))) from None
        for w in result.warnings:
            print(f"egocp calibrate: warning: {w}", file=sys.stderr)
        write_outputs(args, result)
    return result


#: ``egocp calibrate --help``'s closing lines: evo's spellings.
EVO_EPILOG = ("evo users: -a, -as, --align_origin, --n_to_align, --t_max_diff, --save_results and -v are accepted "
              "with evo's meaning; -s alone, -r and a bare -p/--plot are refused with egocp's option named.")


def _print_summary(r) -> None:
    from egocp.calibrate import TRANSLATION_UNITS, statistics_table

    unit = TRANSLATION_UNITS.get(r.format, ("file units",))[0]
    split = r.split.method
    if split == "files":
        print(f"calibration pairs: {r.n_cal} ({r.n_cal_unmatched} estimate poses unmatched)")
    else:
        print(f"pairs: {r.n_pairs} ({r.n_cal_unmatched} estimate poses unmatched)")
    print(f"pairing: {r.pairing['description']}")
    print(f"split: {r.split.describe()}")
    if r.relation.get("kind") == "relative":
        rel = r.relation
        counts = ", ".join(f"{n} {k}" for k, n in rel["n_relative_pairs"].items())
        d = rel["delta"]
        span = f"{d} frame{'s' if d != 1 else ''}" if rel["delta_unit"] == "f" else f"{d} s"
        print(f"relation: relative pose error over {span} "
              f"(evo_rpe's consecutive pairs): {counts} relative pairs, {rel['n_dropped_straddling']} dropped "
              "for straddling a cut")
    a = r.alignment
    if a["method"] != "none":
        print(f"alignment: {a['method']} fitted on {a['n_pairs']} {a['fitted_on']} (scale {a['scale']:.6g}); RMS "
              f"centre error {a['rms_centre_error_before']:.4g} -> {a['rms_centre_error_after']:.4g} {unit}, median "
              f"rotation error {a['median_rotation_error_deg_before']:.3g} -> "
              f"{a['median_rotation_error_deg_after']:.3g} deg")
    for line in statistics_table(r.error_statistics):
        print(line)
    if r.w_rot_method == "balanced":
        print(f"weights: w_rot = {r.w_rot:.6g} (balanced on the calibration pairs: l = "
              f"{r.balanced_length_scale:.4g} {unit} per radian), w_trans = {r.w_trans:g}")
    if split not in ("files", "none"):
        print(f"calibration pairs: {r.n_cal}, test pairs: {r.n_test}")
    if r.threshold_infinite:
        print(f"threshold ({r.kind}, alpha={r.alpha}): inf (too few calibration pairs: "
              f"{r.n_cal} < {r.n_cal_min})")
    else:
        print(f"threshold ({r.kind}, alpha={r.alpha}): {r.threshold:.6g}")
    if r.region_rotation_deg is not None:
        if r.threshold_infinite:
            print("region: the whole space of poses")
        else:
            trans = r.region_translation
            trans = "any amount" if math.isinf(trans) else f"{trans:.4g} {unit}"
            print(f"region: up to {r.region_rotation_deg:.4g} deg of rotation with an exact "
                  f"centre, or {trans} of centre error with an exact rotation")
    if r.test_coverage is not None:
        unmatched = f" ({r.n_test_unmatched} unmatched)" if r.n_test_unmatched is not None else ""
        print(f"test coverage: {r.test_coverage:.4f} on {r.n_test} pairs{unmatched}; "
              f"target >= {1 - r.alpha:.6g}")
    from egocp.calibrate.conditional import conditional_lines
    from egocp.calibrate.exchangeability import describe

    if r.adaptive is not None:
        _print_adaptive(r.adaptive, unit)
    for line in conditional_lines(r):
        print(line)
    block = describe(r.block_split_coverage)
    if block is not None:
        print(block)
    if r.box is not None:
        _print_box(r.box, unit)
    if r.warnings:
        print(f"warnings: {len(r.warnings)}, on standard error and in --json's \"warnings\"")


def _print_box(box: dict, unit: str) -> None:
    """The box region's lines, beside the ball's (``--region box``)."""
    q = box["threshold"]
    if math.isinf(q):
        print("box region: the whole space of poses (too few calibration pairs)")
    else:
        print(f"box region: rotation <= {box['rotation_deg']:.4g} deg and centre <= {box['translation']:.4g} {unit}, "
              f"jointly (threshold {q:.4g} x the calibration medians {box['m_rot_deg']:.3g} deg and "
              f"{box['m_trans']:.4g} {unit})")
    ball = box["ball"]
    if box["test_coverage"] is not None:
        beside = "" if ball["test_coverage"] is None else f"; the {ball['score']} ball's: {ball['test_coverage']:.4f}"
        print(f"box test coverage: {box['test_coverage']:.4f} (both bounds at once){beside}")
    print("per-frame columns: radius and covered are the ball's, box_score and box_covered the box's")


def _print_adaptive(a, unit: str) -> None:
    """The adaptive region's lines: its two parts, threshold, radius distribution and coverage (its
    coverage per quartile is a column of the conditional-coverage table)."""
    drawn = "the first {} calibration pairs in time" if a.fit_drawn == "first in time" else (
        "{} calibration pairs drawn " + a.fit_drawn + " (the split is random)")
    print(f"adaptive region ({a.method}): fitted on {drawn.format(a.n_fit)} "
          f"(--fit-fraction {a.fit_fraction:g}), calibrated on the other {a.n_calibrating}")
    thr = a.threshold
    if isinstance(thr, dict):
        print("adaptive threshold per bin: " + ", ".join(f"{k}: {v:.6g}" for k, v in thr.items()))
    else:
        print(f"adaptive threshold: {thr:.6g} (score / sigma)")
    rs = a.radius_summary()

    def f(x):
        return "inf" if x is None else f"{x:.4g}"

    if "rotation_deg" in rs:
        r, t = rs["rotation_deg"], rs["translation"]
        print(f"adaptive radius over the test pairs: median {f(r['median'])} deg (10-90%: {f(r['p10'])} to "
              f"{f(r['p90'])}), median {f(t['median'])} {unit} (10-90%: {f(t['p10'])} to {f(t['p90'])})")
    if rs.get("mean_relative_to_standard") is not None:
        print(f"adaptive mean radius: {rs['mean_relative_to_standard']:.3f} x the standard region's")
    if a.test_coverage is not None:
        print(f"adaptive test coverage: {a.test_coverage:.4f}")


def run(args) -> int:
    """Run ``egocp calibrate`` and print its summary; returns 0."""
    _print_summary(calibrate(args))
    return 0


def add_parser(sub) -> None:
    """Add ``calibrate`` to the ``egocp`` parser's subcommands."""
    c = sub.add_parser(
        "calibrate", help="conformal region for your own estimator's poses", epilog=EVO_EPILOG,
        description="Calibrate a conformal region on (estimate, ground truth) pose pairs and report its threshold, "
                    "its size in degrees and the files' translation unit, and the coverage of test pairs. Test "
                    "pairs come from --test-est/--test-gt, or else from a split of the one pair of files (--split). "
                    f"Note that {TIME_SPLIT_NOTE}.",
        formatter_class=HelpFormatter)
    c.__class__ = EvoParser         # an unknown option gets egocp's spelling, not a bare "unrecognized arguments"
    c.add_argument("--cal-est", required=True, metavar="FILE", help="estimated trajectory (calibration; required)")
    c.add_argument("--cal-gt", metavar="FILE",
                   help="ground-truth trajectory (calibration); default: none, which needs --gt-columns: the ground "
                        "truth is then read from the --cal-est CSV (one file holding both, each row a pair)")
    c.add_argument("--test-est", metavar="FILE",
                   help="estimated trajectory (test); default: none, the calibration files are split (--split)")
    c.add_argument("--test-gt", metavar="FILE",
                   help="ground-truth trajectory (test; with --test-est, unless --gt-columns reads it from the "
                        "--test-est CSV); default: none")
    c.add_argument("--format", choices=list(FORMATS), default="auto",
                   help="file format of the inputs (of the estimates only where --gt-format is given): auto "
                        "(detected from each file's header or first line), tum "
                        "(timestamp tx ty tz qx qy qz qw; metres), kitti (3x4 matrices, paired by index; metres), "
                        "euroc (ground-truth CSV, ns, w-first quaternion; metres), aria (Aria MPS "
                        "closed_loop_trajectory.csv, device-to-world, or open_loop_trajectory.csv, device-to-"
                        "odometry; metres), csv (a header and --columns), epic "
                        "(EPIC-Fields JSON, paired by frame; scene units)")
    c.add_argument("--gt-format", choices=list(FORMATS),
                   help="file format of the ground-truth files where it differs from --format (a TUM estimate "
                        "against an Aria or EuRoC ground truth); default: --format")
    c.add_argument("--columns", metavar="SPEC",
                   help="the csv format's columns as role=name pairs, e.g. 't=time,x=px,y=py,z=pz,qw=qw,qx=qx,"
                        "qy=qy,qz=qz' (t optional: rows are then paired by index); used for the files read as "
                        "csv (the ground truth's too unless --gt-columns is given); default: none")
    c.add_argument("--gt-columns", metavar="SPEC",
                   help="the ground truth's csv columns where they differ from --columns, as role=name pairs; "
                        "without --cal-gt (or --test-gt) the ground truth is read from the estimate's CSV itself "
                        "(absolute-pose-regression results: 'x=t1,y=t2,z=t3,qw=q1,...' beside 'x=est_t1,...'), "
                        "each row a pair; default: none")
    c.add_argument("--time-unit", choices=["s", "ms", "us", "ns"],
                   help="unit of the time column of csv and tum files (ORB-SLAM3 writes TUM lines in ns); "
                        "the ground truth's too unless --gt-time-unit is given (default: s)")
    c.add_argument("--gt-time-unit", choices=["s", "ms", "us", "ns"],
                   help="unit of the ground truth's time column where it differs from --time-unit "
                        "(default: --time-unit)")
    c.add_argument("--graph-uid", metavar="UID",
                   help="the world frame to keep from an Aria MPS file whose rows carry several graph_uid values; "
                        "default: the file must hold one")
    c.add_argument("--fps", type=float, metavar="F",
                   help="frame rate of a file without times (KITTI, a CSV without a t column): its times become "
                        "row index / F seconds, so that speeds and a causal difficulty are per second (pairs are "
                        "still made by row index); refused where both files carry times; default: none (times are "
                        "row indices)")
    c.add_argument("--align", choices=list(ALIGN_METHODS), default="none", nargs="?", const="se3",
                   help="align the estimate to the ground truth first, fitted on the calibration pairs only: "
                        "none, origin (first poses coincide), se3 (Umeyama, rigid), sim3 (Umeyama with scale, for "
                        "monocular or SLAM estimates in their own frame); with none, a warning where the files "
                        "look like two frames; a bare --align is se3, as evo's")
    c.add_argument("--n-to-align", "--n_to_align", type=int, metavar="N",
                   help="fit the alignment on the first N calibration pairs in time only (evo's --n_to_align; "
                        "default: all)")
    c.add_argument("--split", choices=list(SPLITS),
                   help="how one pair of files is split when no test files are given (default: random): random = "
                        "a seeded random permutation of the pairs (exchangeable: the guarantee holds); time = the "
                        "first --cal-fraction in time calibrates, the rest tests; " + TIME_SPLIT_NOTE.replace("%", "%%") +
                        "; sequence = the trajectory cut into --segments contiguous blocks, whole "
                        "blocks assigned at random (leaves whole stretches out: what a new stretch of the same "
                        "video sees); group = whole groups of the --groups column, --cal-fraction of the groups "
                        "(rounded half up, at least one each side) chosen at random calibrate (what a new "
                        "sequence or scene sees; the default with --groups); none = every pair calibrates "
                        "(threshold only, no test coverage). A random split also reports the block split's "
                        "test coverage over 20 seeds and warns where it falls short. Not with --test-est/--test-gt")
    c.add_argument("--cal-fraction", type=float, metavar="F",
                   help="share of the pairs (random, time), blocks (sequence) or groups (group) that calibrates, "
                        "in (0, 1) (default: 0.5)")
    c.add_argument("--groups", metavar="COLUMN",
                   help="a column of the estimate CSV naming each pair's group (any values, e.g. 7-Scenes' seq): "
                        "--split group then holds out whole groups (csv input only; default: none)")
    c.add_argument("--relation", choices=list(RELATIONS),
                   help="absolute = score each pair's poses; relative = score the relative motion over --delta "
                        "as evo_rpe does (E_est = est_i^-1 est_j against E_gt = gt_i^-1 gt_j, evo's consecutive "
                        "pairs; rotation part = evo's angle_deg, centre part = evo's trans_part), for odometry "
                        "that drifts; a random split splits the relative pairs, other splits drop (and count) "
                        "those straddling a cut (default: absolute)")
    c.add_argument("--delta", type=delta, metavar="N",
                   help="span of a relative pair: N frames, or N seconds with --delta-unit s (default: 1 frame)")
    c.add_argument("--delta-unit", choices=list(DELTA_UNITS),
                   help="unit of --delta: f = frames (pairs), s = seconds: each relative pair ends at the first "
                        "pair at least --delta seconds after its start (default: f)")
    c.add_argument("--seed", type=int, help="seed of the random and sequence splits (default: 0)")
    c.add_argument("--segments", type=int, metavar="N",
                   help="contiguous blocks of the sequence split (default: 10)")
    c.add_argument("--alpha", type=float, default=0.1, help="miscoverage level in (0, 1); the target is 1 - alpha")
    c.add_argument("--score", choices=["geodesic", "chordal", "vector"], default="geodesic",
                   help="non-conformity score: geodesic sqrt(w_rot*theta^2 + w_trans*|c - c_hat|^2), chordal "
                        "(Frobenius), vector (raw 7-vectors, a careless baseline)")
    c.add_argument("--w-rot", type=weight, default=1.0,
                   help="rotation weight of the score (>= 0, per rad^2), or balanced: w_rot = l^2 with l = median "
                        "centre error / median rotation angle of the calibration pairs (after the alignment; never "
                        "the test pairs), printed and written to --json")
    c.add_argument("--w-trans", type=float, default=1.0,
                   help="translation weight of the score (>= 0, per squared file unit)")
    c.add_argument("--max-diff", "--t_max_diff", type=float, default=0.02,
                   help="largest timestamp difference for pairing, seconds (every timed format; >= 0); each "
                        "ground-truth pose pairs with at most one estimate pose, the nearest in time, as evo. "
                        "0.02 s is the TUM benchmark's associate.py tolerance; evo's is 0.01 s (pass --max-diff "
                        "0.01 for evo_ape's pairs)")
    c.add_argument("--difficulty", choices=list(DIFFICULTY_KINDS), default="angular",
                   help="the causal difficulty every run reports the test coverage by (per quartile, the edges "
                        "fitted on the calibration pairs, each with a block-bootstrap interval): the estimate's own "
                        "mean angular (rad/s) or linear (file unit/s) speed over the --difficulty-window before each "
                        "frame, from the estimate file's poses and timestamps only, never the ground truth, so the "
                        "quartiles are known before the outcome (default: angular)")
    c.add_argument("--difficulty-window", type=float, default=DEFAULT_WINDOW_S, metavar="SECONDS",
                   help="the window of --difficulty, seconds (> 0); frames for a file without times (KITTI, a csv "
                        "without t, one file holding both), whose speed is then per frame "
                        f"(default: {DEFAULT_WINDOW_S:g} s)")
    c.add_argument("--adaptive", choices=["none", "speed", "model", "mondrian"],
                   help="also calibrate an adaptive region, reported beside the standard one (its own column of "
                        "the conditional-coverage table): speed = normalized CP with sigma = a + b * the causal "
                        "--difficulty, fitted by least squares (floored at 0.1 x the median score); model = sigma "
                        "from a ridge regression of the log score on causal kinematic features (angular speed over "
                        "0.25, 0.5, 1 and 2 s, linear over 0.25 and 1 s, an angular acceleration over 0.25 s, whatever "
                        "the --difficulty-window; frames for a file without times; needs egocp[learn]); mondrian = one "
                        "threshold per quartile bin of the causal --difficulty. --fit-fraction of the calibration "
                        "pairs fits sigma or the bin edges and never calibrates (the first in time; drawn at random, "
                        "--seed, where the split is random, so the calibrating part stays exchangeable with the "
                        "test pairs); the rest calibrates (default: none)")
    c.add_argument("--fit-fraction", type=float, metavar="F",
                   help="with --adaptive: the share in (0, 1) of the calibration pairs that fits the adaptive "
                        "region (default: 0.5)")
    c.add_argument("--json", metavar="FILE",
                   help="also write the summary (units, pairing, split, alignment, weights, error statistics, "
                        "bounds, the conditional coverage per quartile of --difficulty, warnings; a schema_version "
                        "that egocp compare checks) to this JSON file; default: none")
    c.add_argument("--per-frame", metavar="FILE.csv",
                   help="also write one row per pair (set, timestamp, score, rotation_error_deg, centre_error, "
                        "radius, covered, difficulty, quartile: 1-4 by the calibration edges, 0 without a "
                        "difficulty; with --adaptive also adaptive_role (fit, calibrate, test), adaptive_radius, "
                        "radius_rotation_deg, radius_translation, adaptive_covered) to this CSV file; default: none")
    c.add_argument("--plot", "-p", metavar="FILE.png", nargs="?", const="",
                   help="also draw the rotation and centre errors (degrees, the files' unit) with the region's "
                        "bounds, the trajectory by covered/missed test frames, the rolling test coverage and the "
                        "test coverage per quartile of --difficulty with its intervals into this image (needs "
                        "egocp[plot]); default: none")
    c.add_argument("--region", choices=list(REGIONS), default="ball",
                   help="ball: the --score's region alone; box: also 'rotation <= X deg and centre <= Y, jointly' "
                        "from one threshold on max(theta / m_rot, |c - c_hat| / m_trans), m_rot and m_trans the "
                        "medians of the calibration pairs, printed and written to --json (\"box\") beside the "
                        "ball, with box_score and box_covered in --per-frame (radius and covered stay the ball's)")
    c.add_argument("--save_results", "--save-results", metavar="FILE.zip",
                   help="also write egocp's archive (as evo's --save_results): a zip of the JSON summary "
                        "(summary.json), the per-frame CSV (per_frame.csv) and the paired estimate poses after the "
                        "alignment in TUM format (estimate_aligned.txt); default: none")
    evo = c.add_argument_group("evo's spellings", "accepted where egocp means the same (also --n_to_align, "
                               "--t_max_diff, --save_results and a bare --align above)")
    evo.add_argument("-a", dest="align", action=StoreConstOnce, const="se3", help="--align se3 (default: off)")
    evo.add_argument("-s", "--correct_scale", dest="correct_scale", action="store_true",
                     help="with -a (-as, -a -s) or --align se3: --align sim3; alone refused (egocp has no scale-only "
                          "alignment)")
    evo.add_argument("--align_origin", dest="align", action=StoreConstOnce, const="origin", help="--align origin (default: off)")
    evo.add_argument("-v", "--verbose", action="store_true",
                     help="accepted and ignored: egocp always prints its full summary")
    evo.add_argument("-r", "--pose_relation", action=Refuse, hint=POSE_RELATION_HINT, metavar="RELATION",
                     help="refused, no default: " + POSE_RELATION_HINT.replace("%", "%%"))
