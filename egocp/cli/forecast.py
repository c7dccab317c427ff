"""``egocp forecast TRAJ --horizon K``: conformal regions for const-vel forecasts of one trajectory.

The computation is :mod:`egocp.forecast`, imported when the command runs; the options are
argparse only, so ``--help`` imports nothing. Outputs follow ``egocp calibrate``: ``--json``,
``--per-frame`` and ``--plot`` written as one set (:class:`egocp._io.OutputSet`).
"""

from __future__ import annotations

import math
import sys

from egocp.cli import flags
from egocp.cli.calibrate import DEFAULT_WINDOW_S, FORMATS, check_outputs, weight

__all__ = ["add_parser", "run", "forecast", "forecast_options", "flag_message", "FLAGS"]

#: The flag of each field of :class:`egocp.forecast.ForecastOptions` (``read.<name>``: of its
#: :class:`~egocp.calibrate.ReadOptions`).
FLAGS = {
    "traj": "TRAJ", "horizon": "--horizon", "max_gap": "--max-gap", "alpha": "--alpha", "w_rot": "--w-rot",
    "w_trans": "--w-trans", "split": "--split", "cal_fraction": "--cal-fraction", "seed": "--seed",
    "segments": "--segments", "online": "--online", "gamma": "--gamma", "lr": "--lr",
    "difficulty": "--difficulty", "difficulty_window": "--difficulty-window", "adaptive": "--adaptive",
    "fit_fraction": "--fit-fraction",
    "read.fmt": "--format", "read.columns": "--columns", "read.time_unit": "--time-unit",
    "read.graph_uid": "--graph-uid", "read.fps": "--fps",
}


def flag_message(message: str) -> str:
    """A library message with the fields it names shown as ``egocp forecast``'s flags.

    >>> flag_message("read.fps: KITTI files have no timestamps (their times are frame indices): give read.fps")
    '--fps: KITTI files have no timestamps (their times are frame indices): give --fps'
    >>> flag_message("horizon 5000: longer than the trajectory (798 frames at 30 fps, 26.6 s)")
    '--horizon 5000: longer than the trajectory (798 frames at 30 fps, 26.6 s)'
    """
    return flags.flag_message(message, FLAGS)


def forecast_options(args):
    """The :class:`~egocp.forecast.ForecastOptions` of parsed arguments (flags not given keep the
    defaults); the options' own errors name the flags."""
    from egocp.calibrate import ReadOptions
    from egocp.forecast import ForecastOptions

    top, read = flags.field_values(args, FLAGS)
    try:
        return ForecastOptions(traj=args.traj, **top, read=ReadOptions(**read))
    except ValueError as exc:
        raise ValueError(flag_message(str(exc))) from None


def _check_args(args) -> None:
    if args.online is None:
        given = [f for f, d in (("--gamma", "gamma"), ("--lr", "lr")) if getattr(args, d) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: only with --online (the online region's step size)")
    elif args.online == "aci" and args.lr is not None:
        raise ValueError("--lr: only with --online pid (ACI's step is --gamma)")
    elif args.online == "pid" and args.gamma is not None:
        raise ValueError("--gamma: only with --online aci (PID's step is --lr)")
    split = args.split or "random"
    if args.segments is not None and split != "sequence":
        raise ValueError(f"--segments: only with --split sequence (the split is {split})")


def write_outputs(args, result) -> dict:
    """``--per-frame``, ``--plot`` and ``--json`` as one set, as ``egocp calibrate`` writes them; returns the
    summary."""
    from egocp.cli.calibrate import write_outputs as write_set
    from egocp.forecast.outputs import forecast_figure, forecast_table

    return write_set(args, result, forecast_table, forecast_figure)


def forecast(args):
    """Run ``egocp forecast`` (checks, computation, outputs); returns the ForecastResult."""
    _check_args(args)
    options = forecast_options(args)
    check_outputs(args, inputs=("traj",))
    from egocp.cli import terminate_as_exit
    from egocp.forecast import run_forecast

    with terminate_as_exit():
        try:
            result = run_forecast(options)
        except ValueError as exc:
            raise ValueError(flag_message(str(exc))) from None
        for w in result.warnings:
            print(f"egocp forecast: warning: {w}", file=sys.stderr)
        write_outputs(args, result)
    return result


def _print_summary(r) -> None:
    from egocp.calibrate import TRANSLATION_UNITS

    unit = TRANSLATION_UNITS.get(r.format, ("file units",))[0]
    rs = r.resampling
    print(f"trajectory: {rs['n_source_poses']} poses ({r.format}), resampled at {r.fps:.6g} fps "
          f"({r.fps_source}): {rs['n_frames']} frames")
    print(f"forecasts: const-vel at horizon {r.horizon} frames ({r.horizon / r.fps:.4g} s): {r.n_forecasts}")
    print(f"split: {r.split.describe()}")
    if r.w_rot_method == "balanced":
        print(f"weights: w_rot = {r.w_rot:.6g} (balanced on the calibration forecasts: l = "
              f"{r.balanced_length_scale:.4g} {unit} per radian), w_trans = {r.w_trans:g}")
    print(f"calibration forecasts: {r.n_cal}, test forecasts: {r.n_test}")
    if r.threshold_infinite:
        print(f"threshold (geodesic, alpha={r.alpha}): inf (too few calibration forecasts)")
    else:
        print(f"threshold (geodesic, alpha={r.alpha}): {r.threshold:.6g}")
        trans = "any amount" if math.isinf(r.region_translation) else f"{r.region_translation:.4g} {unit}"
        print(f"region: up to {r.region_rotation_deg:.4g} deg of rotation with an exact centre, or {trans} of "
              "centre error with an exact rotation")
    print(f"test coverage: {r.test_coverage:.4f} on {r.n_test} forecasts; target >= {1 - r.alpha:.6g}")
    if r.adaptive is not None:
        from egocp.cli.calibrate import _print_adaptive

        _print_adaptive(r.adaptive, unit)
    from egocp.conformal.strata import coverage_table

    d = r.conditional.definition
    print(f"test coverage by quartile of the causal {d.get('kind', '')} speed ({d.get('unit', '')}, over the "
          f"{d.get('window', 0):g} {d.get('window_unit', 's')} up to each anchor frame; edges from the calibration "
          f"forecasts), 95% block-bootstrap intervals in time (block {r.conditional.block} test forecasts):")
    for line in coverage_table(r.regions):
        print(f"  {line}")
    if r.online is not None:
        o = r.online
        print(f"online ({o.method}; each truth {r.horizon} frames after its forecast, so a delay of {o.delay} steps): "
              f"long-run coverage {o.coverage:.4f} on {o.n_stream} forecasts; |miss rate - alpha| <= {o.bound:.3g} "
              "on any sequence")
        rot, trans = o.radius["rotation_deg"], o.radius["translation"]
        if rot["median"] is not None:
            print(f"  region: median {rot['median']:.4g} deg / {trans['median']:.4g} {unit} (p10-p90 "
                  f"{rot['p10']:.3g}-{rot['p90']:.3g} deg); {o.radius['n_infinite']} infinite, "
                  f"{o.radius['n_empty']} empty")
        print(f"  (its coverage per quartile: the column 'online {o.method}' of the table above)")
    if r.warnings:
        print(f"warnings: {len(r.warnings)}, on standard error and in --json's \"warnings\"")


def run(args) -> int:
    """Run ``egocp forecast`` and print its summary; returns 0."""
    _print_summary(forecast(args))
    return 0


def add_parser(sub) -> None:
    """Add ``forecast`` to the ``egocp`` parser's subcommands."""
    c = sub.add_parser(
        "forecast", help="conformal regions for const-vel forecasts of one trajectory",
        description="Forecast each frame K frames ahead by constant velocity from the trajectory itself (resampled at "
                    "its own rate), score the forecasts with the geodesic score, calibrate a split-CP region and "
                    "report its coverage overall and per quartile of the trajectory's causal speed; with --online, "
                    "also an online region (delayed-feedback ACI or conformal PID) along the test forecasts, each "
                    "truth arriving K frames after its forecast.")
    c.add_argument("traj", metavar="TRAJ", help="the trajectory file (TUM, EuRoC, Aria MPS, CSV with --columns; "
                                                 "KITTI with --fps)")
    c.add_argument("--horizon", type=int, required=True, metavar="K",
                   help="frames ahead (>= 1, at the trajectory's rate; required)")
    c.add_argument("--format", choices=list(FORMATS), default="auto", help="file format of TRAJ")
    c.add_argument("--columns", metavar="SPEC", help="the csv format's columns (as egocp calibrate); default: none")
    c.add_argument("--time-unit", choices=["s", "ms", "us", "ns"],
                   help="unit of the time column of csv and tum files (default: s)")
    c.add_argument("--graph-uid", metavar="UID", help="the world frame to keep from an Aria MPS file; default: the "
                                                      "file must hold one")
    c.add_argument("--fps", type=float, metavar="F",
                   help="frame rate (> 0): required for a file without times (KITTI, a CSV without t), whose times "
                        "become row / F seconds; for a timed file, the rate it is resampled at; default: 1 / the "
                        "median interval of its timestamps")
    c.add_argument("--max-gap", type=float, metavar="SECONDS",
                   help="longest hole between source poses that the resampling bridges (> 0); default: 3 frame "
                        "intervals")
    c.add_argument("--alpha", type=float, help="miscoverage level in (0, 1) (default: 0.1)")
    c.add_argument("--w-rot", type=weight,
                   help="rotation weight (>= 0, per rad^2), or balanced: fitted on the calibration forecasts "
                        "(default: 1)")
    c.add_argument("--w-trans", type=float, help="translation weight (>= 0, per squared file unit; default: 1)")
    c.add_argument("--split", choices=["random", "time", "sequence"],
                   help="how the forecasts are split (as egocp calibrate; default: random)")
    c.add_argument("--cal-fraction", type=float, metavar="F", help="share that calibrates, in (0, 1) (default: 0.5)")
    c.add_argument("--seed", type=int, help="seed of the random and sequence splits and of the intervals' "
                                            "bootstrap (default: 0)")
    c.add_argument("--segments", type=int, metavar="N", help="blocks of the sequence split (default: 10)")
    c.add_argument("--online", choices=["aci", "pid"],
                   help="also run an online region along the test forecasts in time order, started from the "
                        "calibration scores: aci (Gibbs and Candes) or pid (conformal PID control), each updated "
                        "with a forecast's truth only when its target frame arrives; reports the long-run coverage "
                        "and its bound; default: none")
    c.add_argument("--gamma", type=float, help="ACI's step size (> 0; with --online aci; default: 0.005)")
    c.add_argument("--lr", type=float, help="PID's step relative to the recent score range (> 0; with --online pid; "
                                            "default: 0.1)")
    c.add_argument("--difficulty", choices=["angular", "linear"],
                   help="the causal speed (over the window up to the anchor, from the trajectory's own poses) whose "
                        "calibration-edged quartiles stratify coverage (default: angular)")
    c.add_argument("--difficulty-window", type=float, metavar="SECONDS",
                   help=f"that speed's window (> 0; default: {DEFAULT_WINDOW_S:g})")
    c.add_argument("--adaptive", choices=["none", "speed", "model", "mondrian"],
                   help="also an adaptive region beside the standard one, as egocp calibrate --adaptive (its own "
                        "column of the conditional-coverage table): speed = sigma affine in the causal "
                        "--difficulty, model = a ridge regression on causal kinematic features (needs egocp[learn]), "
                        "mondrian = one threshold per calibration-edged quartile bin; fitted on --fit-fraction of "
                        "the calibration forecasts (the first in time; drawn at random where the split is random), "
                        "calibrated on the rest (default: none)")
    c.add_argument("--fit-fraction", type=float, metavar="F",
                   help="with --adaptive: the share in (0, 1) of the calibration forecasts that fits the adaptive "
                        "region, the first in time (drawn at random, --seed, where the split is random) (default: 0.5)")
    c.add_argument("--json", metavar="FILE", help="also write the summary to this JSON file; default: none")
    c.add_argument("--per-frame", metavar="FILE.csv",
                   help="also write one row per forecast (set, frame, timestamp, target_timestamp, score, errors, "
                        "radius, covered, difficulty, quartile; online_* with --online); default: none")
    c.add_argument("--plot", metavar="FILE.png",
                   help="also draw the scores and radii, the rolling coverage and the coverage per quartile (needs "
                        "egocp[plot]); default: none")
