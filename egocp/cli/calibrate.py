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

from egocp.cli import HelpFormatter

__all__ = ["add_parser", "run", "calibrate", "check_calibrate_args", "check_outputs", "TIME_SPLIT_NOTE"]

#: ``--format`` / ``--gt-format`` choices (:data:`egocp.data.formats.FORMATS`).
FORMATS = ("auto", "tum", "kitti", "euroc", "aria", "csv", "epic")
#: ``--align`` choices (:data:`egocp.geometry.align.ALIGN_METHODS`).
ALIGN_METHODS = ("none", "origin", "se3", "sim3")
#: ``--split`` choices (:data:`egocp.calibrate.SPLITS`).
SPLITS = ("random", "time", "sequence", "none")

#: Why a time split can under-cover (help text and README say the same).
TIME_SPLIT_NOTE = ("a time split can under-cover: the error distribution drifts along a trajectory, so its first "
                   "part is not exchangeable with the rest (on TUM fr1/xyz at alpha 0.1 a time split covers 0.865, "
                   "random splits 0.902 on average)")


#: The output options of ``calibrate`` and the input options they must never overwrite.
OUTPUTS = ("json", "per_frame", "plot")
INPUTS = ("cal_est", "cal_gt", "test_est", "test_gt")


def _opt(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def weight(text: str):
    """``--w-rot``'s value: a number or ``balanced`` (argparse type)."""
    if text == "balanced":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'balanced', got {text!r}") from None


def check_calibrate_args(args) -> None:
    """Refuse option values that make no sense, naming the option (``ValueError``)."""
    if args.cal_gt is None and args.gt_columns is None:
        raise ValueError("--cal-gt: required, unless --gt-columns names the ground-truth columns of the --cal-est "
                         "CSV (one file holding both)")
    if args.test_gt and not args.test_est:
        raise ValueError("--test-est and --test-gt: give both or neither")
    if args.test_est and not args.test_gt and args.gt_columns is None:
        raise ValueError("--test-est and --test-gt: give both or neither (or --gt-columns where the --test-est CSV "
                         "holds the ground truth too)")
    if not (_finite(args.alpha) and 0.0 < args.alpha < 1.0):
        raise ValueError(f"--alpha: must be in the open interval (0, 1), got {args.alpha}")
    for name in ("w_rot", "w_trans"):
        w = getattr(args, name)
        if name == "w_rot" and w == "balanced":
            continue
        if not (_finite(w) and w >= 0):
            raise ValueError(f"{_opt(name)}: must be a finite number >= 0, got {w}")
    if args.w_rot == "balanced" and args.w_trans == 0:
        raise ValueError("--w-rot balanced: balances rotation against --w-trans, which is 0; give --w-trans > 0")
    if args.w_rot == 0 and args.w_trans == 0:
        raise ValueError("--w-rot and --w-trans: both are 0, so every score would be 0; give at least one > 0")
    if math.isnan(args.max_diff) or args.max_diff < 0:
        raise ValueError(f"--max-diff: must be >= 0 seconds, got {args.max_diff}")
    formats = {args.format, args.gt_format or args.format}
    if args.gt_columns is not None and (args.gt_format or args.format) not in ("auto", "csv"):
        raise ValueError(f"--gt-columns: only for ground-truth files read as csv (here "
                         f"{args.gt_format or args.format})")
    if args.columns is not None and not formats & {"auto", "csv"}:
        raise ValueError(f"--columns: only for files read as csv (--format/--gt-format csv or auto; here "
                         f"{' and '.join(sorted(formats))})")
    for option, unit in (("--time-unit", args.time_unit), ("--gt-time-unit", args.gt_time_unit)):
        if unit is not None and not formats & {"auto", "csv", "tum"}:
            raise ValueError(f"{option}: only for csv or tum files (here {' and '.join(sorted(formats))}: they fix "
                             "their own time unit)")
    if args.graph_uid is not None and not formats & {"auto", "aria"}:
        raise ValueError("--graph-uid: only for Aria MPS files (--format aria or auto)")
    if args.n_to_align is not None:
        if args.align == "none":
            raise ValueError("--n-to-align: only with --align origin, se3 or sim3")
        if args.n_to_align < 1:
            raise ValueError(f"--n-to-align: must be a positive number of pairs, got {args.n_to_align}")
    if args.test_est:
        given = [_opt(d) for d in ("split", "cal_fraction", "seed", "segments") if getattr(args, d) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: not with --test-est/--test-gt (the test files define the split)")
        return
    split = args.split or "random"
    if args.cal_fraction is not None:
        if split == "none":
            raise ValueError("--cal-fraction: not with --split none (every pair calibrates)")
        if not (_finite(args.cal_fraction) and 0.0 < args.cal_fraction < 1.0):
            raise ValueError(f"--cal-fraction: must be in the open interval (0, 1), got {args.cal_fraction}")
    if args.segments is not None and split != "sequence":
        raise ValueError(f"--segments: only with --split sequence (the split is {split})")
    if args.segments is not None and args.segments < 2:
        raise ValueError(f"--segments: need at least 2 blocks, got {args.segments}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed: must be a non-negative integer, got {args.seed}")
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


def write_outputs(args, result) -> None:
    """Write ``--per-frame``, ``--plot`` and ``--json`` as one set (:class:`egocp._io.OutputSet`).

    Every file is written to its temporary file first, the JSON last, recording the
    SHA-256 of the CSV and the image it goes with (``"outputs"``), so a reader can check that
    the three come from one run; then all are renamed. An error, Ctrl-C or SIGTERM before
    that leaves every earlier output as it was and no temporary file behind.
    """
    from egocp._io import OutputSet
    from egocp.calibrate.outputs import calibration_figure, per_frame_table, summary_json

    with OutputSet() as out:
        written = {}
        if args.per_frame:
            table = per_frame_table(result)
            tmp = _add(out, "--per-frame", args.per_frame, table.to_csv, suffix=".csv")
            written["per_frame"] = {"path": str(args.per_frame), "sha256": _sha256(tmp)}
        if args.plot:
            fig = calibration_figure(result)
            fmt = Path(args.plot).suffix.lower().lstrip(".")       # checked by check_outputs
            tmp = _add(out, "--plot", args.plot, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                       suffix=f".{fmt}")
            written["plot"] = {"path": str(args.plot), "sha256": _sha256(tmp)}
        result.summary["outputs"] = written
        if args.json:
            text = summary_json(result.summary)
            _add(out, "--json", args.json, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def calibrate(args) -> dict:
    """Run ``egocp calibrate`` (checks, computation, outputs) and return its summary."""
    check_calibrate_args(args)
    check_outputs(args)
    from egocp.calibrate import run_calibrate
    from egocp.cli import terminate_as_exit

    split = None if args.test_est else (args.split or "random")
    with terminate_as_exit():
        result = run_calibrate(
            args.cal_est, args.cal_gt, args.test_est, args.test_gt, fmt=args.format, kind=args.score,
            alpha=args.alpha, alignment=args.align, n_to_align=args.n_to_align, columns=args.columns,
            time_unit=args.time_unit, gt_format=args.gt_format, gt_time_unit=args.gt_time_unit,
            graph_uid=args.graph_uid, gt_columns=args.gt_columns, w_rot=args.w_rot, w_trans=args.w_trans,
            max_diff=args.max_diff, split=split, cal_fraction=0.5 if args.cal_fraction is None else args.cal_fraction,
            seed=0 if args.seed is None else args.seed, segments=10 if args.segments is None else args.segments)
        for w in result.warnings:
            print(f"egocp calibrate: warning: {w}", file=sys.stderr)
        write_outputs(args, result)
    return result.summary


def _print_summary(s: dict) -> None:
    from egocp.calibrate import TRANSLATION_UNITS, statistics_table

    unit = TRANSLATION_UNITS.get(s["format"], ("file units",))[0]
    split = s["split"]["method"]
    if split == "files":
        print(f"calibration pairs: {s['n_cal']} ({s['n_cal_unmatched']} estimate poses unmatched)")
    else:
        print(f"pairs: {s['n_pairs']} ({s['n_unmatched']} estimate poses unmatched)")
    print(f"pairing: {s['pairing']['description']}")
    print(f"split: {s['split']['description']}")
    a = s["alignment"]
    if a["method"] != "none":
        print(f"alignment: {a['method']} fitted on {a['n_pairs']} {a['fitted_on']} (scale {a['scale']:.6g}); RMS "
              f"centre error {a['rms_centre_error_before']:.4g} -> {a['rms_centre_error_after']:.4g} {unit}, median "
              f"rotation error {a['median_rotation_error_deg_before']:.3g} -> "
              f"{a['median_rotation_error_deg_after']:.3g} deg")
    for line in statistics_table(s["error_statistics"]):
        print(line)
    if s["w_rot_method"] == "balanced":
        print(f"weights: w_rot = {s['w_rot']:.6g} (balanced on the calibration pairs: l = "
              f"{s['balanced_length_scale']:.4g} {unit} per radian), w_trans = {s['w_trans']:g}")
    if split not in ("files", "none"):
        print(f"calibration pairs: {s['n_cal']}, test pairs: {s['n_test']}")
    if s["threshold_infinite"]:
        print(f"threshold ({s['score']}, alpha={s['alpha']}): inf (too few calibration pairs: "
              f"{s['n_cal']} < {s['n_cal_min']})")
    else:
        print(f"threshold ({s['score']}, alpha={s['alpha']}): {s['threshold']:.6g}")
    if "region_rotation_deg" in s:
        if s["threshold_infinite"]:
            print("region: the whole space of poses")
        else:
            trans = s["region_translation"]
            trans = "any amount" if math.isinf(trans) else f"{trans:.4g} {unit}"
            print(f"region: up to {s['region_rotation_deg']:.4g} deg of rotation with an exact "
                  f"centre, or {trans} of centre error with an exact rotation")
    if "test_coverage" in s:
        unmatched = f" ({s['n_test_unmatched']} unmatched)" if "n_test_unmatched" in s else ""
        print(f"test coverage: {s['test_coverage']:.4f} on {s['n_test']} pairs{unmatched}; "
              f"target >= {1 - s['alpha']:.6g}")
    if s["warnings"]:
        print(f"warnings: {len(s['warnings'])}, on standard error and in --json's \"warnings\"")


def run(args) -> int:
    """Run ``egocp calibrate`` and print its summary; returns 0."""
    _print_summary(calibrate(args))
    return 0


def add_parser(sub) -> None:
    """Add ``calibrate`` to the ``egocp`` parser's subcommands."""
    c = sub.add_parser(
        "calibrate", help="conformal region for your own estimator's poses",
        description="Calibrate a conformal region on (estimate, ground truth) pose pairs and report its threshold, "
                    "its size in degrees and the files' translation unit, and the coverage of test pairs. Test "
                    "pairs come from --test-est/--test-gt, or else from a split of the one pair of files (--split). "
                    f"Note that {TIME_SPLIT_NOTE}.",
        formatter_class=HelpFormatter)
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
                        "closed_loop_trajectory.csv, device-to-world; metres), csv (a header and --columns), epic "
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
    c.add_argument("--align", choices=list(ALIGN_METHODS), default="none",
                   help="align the estimate to the ground truth first, fitted on the calibration pairs only: "
                        "none, origin (first poses coincide), se3 (Umeyama, rigid), sim3 (Umeyama with scale, for "
                        "monocular or SLAM estimates in their own frame); with none, a warning where the files "
                        "look like two frames")
    c.add_argument("--n-to-align", type=int, metavar="N",
                   help="fit the alignment on the first N calibration pairs in time only (evo's --n_to_align; "
                        "default: all)")
    c.add_argument("--split", choices=list(SPLITS),
                   help="how one pair of files is split when no test files are given (default: random): random = "
                        "a seeded random permutation of the pairs (exchangeable: the guarantee holds); time = the "
                        "first --cal-fraction in time calibrates, the rest tests; " + TIME_SPLIT_NOTE.replace("%", "%%") +
                        "; sequence = the trajectory cut into --segments contiguous blocks, whole "
                        "blocks assigned at random (leaves whole stretches out); none = every pair calibrates "
                        "(threshold only, no test coverage). Not with --test-est/--test-gt")
    c.add_argument("--cal-fraction", type=float, metavar="F",
                   help="share of the pairs (random, time) or blocks (sequence) that calibrates, in (0, 1) "
                        "(default: 0.5)")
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
    c.add_argument("--max-diff", type=float, default=0.02,
                   help="largest timestamp difference for pairing, seconds (every timed format; >= 0); each "
                        "ground-truth pose pairs with at most one estimate pose, the nearest in time, as evo. "
                        "0.02 s is the TUM benchmark's associate.py tolerance; evo's is 0.01 s (pass --max-diff "
                        "0.01 for evo_ape's pairs)")
    c.add_argument("--json", metavar="FILE",
                   help="also write the summary (units, pairing, split, alignment, weights, error statistics, "
                        "bounds, warnings; a schema_version that egocp compare checks) to this JSON file; default: "
                        "none")
    c.add_argument("--per-frame", metavar="FILE.csv",
                   help="also write one row per pair (set, timestamp, score, rotation_error_deg, centre_error, "
                        "radius, covered) to this CSV file; default: none")
    c.add_argument("--plot", metavar="FILE.png",
                   help="also draw the rotation and centre errors (degrees, the files' unit) with the region's "
                        "bounds, the trajectory by covered/missed test frames and the rolling test coverage into "
                        "this image (needs egocp[plot]); default: none")
