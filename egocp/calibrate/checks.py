"""What ``egocp calibrate`` refuses or warns of before it trusts a result.

Each function returns a warning (one line, for stdout/stderr and the JSON ``warnings``
list) or None, or raises ``ValueError`` naming the parameters; docs/calibrate.md says what each
means for the guarantee:

======================================  ========  ============================================
case                                    outcome   why
======================================  ========  ============================================
estimate and ground truth the same      refused   every score is 0: threshold 0, a region of
file, read with the same columns                  one pose, coverage 1 (:func:`same_input`)
every calibration (or test) score 0     warning   the estimate equals the ground truth: two
                                                  copies of one file, or columns mixed up
                                                  (:func:`zero_scores`)
test files = calibration files          warning   the test coverage is the calibration
                                                  coverage, >= 1 - alpha by construction: no
                                                  evidence about new data
                                                  (:func:`same_test_files`)
``--split time`` or ``sequence``        warning   calibration and test pairs are not
                                                  exchangeable: the guarantee does not hold
                                                  (time) or holds for blocks only (sequence)
                                                  (:func:`split_warning`)
a fixed ``w_rot`` whose ball allows     warning   the rotation bound follows the length unit,
over 10x the largest calibration                  not the rotation errors: the region is
rotation error                                    valid but says little about rotation
                                                  (:func:`rotation_weight_warning`)
======================================  ========  ============================================
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["same_path", "same_input", "zero_scores", "same_test_files", "split_warning", "SPLIT_WARNINGS",
           "rotation_weight_warning", "ROTATION_BOUND_FACTOR"]

#: The warning of each split that is not exchangeable (``random``, ``none`` and separate
#: files have none).
SPLIT_WARNINGS = {
    "time": ("--split time: calibration pairs (the first part in time) and test pairs (the rest) are not "
             "exchangeable, so the coverage guarantee does not hold: where the error drifts along the trajectory "
             "the test pairs can be covered less than 1 - alpha (on TUM fr1/xyz at alpha 0.1: 0.865, against 0.902 "
             "on average over random splits); use --split random for the guarantee"),
    "sequence": ("--split sequence: whole contiguous blocks calibrate or test, so calibration and test pairs are "
                 "exchangeable as blocks, not as pairs: the guarantee holds only roughly, and with few blocks a "
                 "single run can cover well under 1 - alpha (neighbouring frames share their errors); use --split "
                 "random for the guarantee, or compare several --seed values"),
}


#: How many times the largest calibration rotation error a fixed ``w_rot``'s rotation bound may
#: reach before :func:`rotation_weight_warning` warns.
ROTATION_BOUND_FACTOR = 10.0


def same_path(a, b) -> bool:
    """Whether two paths name one file (links followed; a path that cannot be resolved is not the same)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        try:
            return Path(a).resolve() == Path(b).resolve()
        except (OSError, RuntimeError):
            return False


def same_input(est_option: str, gt_option: str, path, est_columns, gt_columns) -> None:
    """Refuse an estimate that is its own ground truth (one file, the same columns).

    Parameters
    ----------
    est_option, gt_option : str
        The parameters that named the file (``cal_est``, ``cal_gt``).
    path : str or Path
        The one file.
    est_columns, gt_columns : dict or None
        The parsed column mappings used for each role (None: not a ``csv`` read).

    Raises
    ------
    ValueError
        Where the two roles would read the same poses.
    """
    if est_columns is not None and gt_columns is not None and est_columns != gt_columns:
        return
    raise ValueError(f"{est_option} and {gt_option}: both read {path} with the same columns, so the estimate would be "
                     "its own ground truth (every score 0, a region of one pose, coverage 1); for one file holding "
                     "both, name the estimate's columns with read.columns and the ground truth's with read.gt_columns")


def zero_scores(scores: np.ndarray, which: str, est_option: str, gt_option: str) -> str | None:
    """A warning where every score of a set is 0 (the estimate equals the ground truth)."""
    s = np.asarray(scores)
    if len(s) == 0 or np.any(s != 0):
        return None
    return (f"every {which} score is 0: the estimate poses equal the ground-truth poses ({est_option} and "
            f"{gt_option} hold the same poses: two copies of one file, or the same columns?), so the threshold is "
            "0 and the region a single pose; this says nothing about an estimator's error")


def same_test_files(cal_est, cal_gt, test_est, test_gt) -> str | None:
    """A warning where the test files are the calibration files."""
    if not (same_path(cal_est, test_est) and same_path(cal_gt, test_gt)):
        return None
    return ("--test-est/--test-gt are the calibration files: the test pairs are the calibration pairs, so the "
            "test coverage is at least 1 - alpha by construction and says nothing about new data; give other "
            "test files, or one pair of files with --split random")


def split_warning(method: str) -> str | None:
    """The warning of a split that is not exchangeable (:data:`SPLIT_WARNINGS`), else None."""
    return SPLIT_WARNINGS.get(method)


def rotation_weight_warning(w_rot_method: str, w_rot: float, rotation_bound_deg, cal_rotation_deg) -> str | None:
    """A warning where a fixed rotation weight lets the ball's rotation bound dwarf the rotation errors.

    With a fixed ``w_rot`` (per rad^2) the score adds ``w_rot * theta^2`` to a squared centre
    error in the files' unit, so the ball's rotation bound (the largest rotation covered with an
    exact centre, ``threshold / sqrt(w_rot)``) depends on that unit: a centre error of metres
    on a car lets tens of degrees in. On a copy of KITTI 00 (metres) with 0.5 deg and 0.3 m of
    noise per axis, ``w_rot = 1`` allows 42.8 deg where the largest calibration rotation error
    is 2.3 deg (the box region: 1.39 deg and 0.84 m jointly).

    Parameters
    ----------
    w_rot_method : {"fixed", "balanced"}
    w_rot : float
        The rotation weight used (``0`` ignores rotation on purpose: no warning).
    rotation_bound_deg : float or None
        The ball's rotation bound (degrees); None for the ``vector`` score (no bound).
    cal_rotation_deg : numpy.ndarray, shape (n_cal,)
        The calibration pairs' rotation errors (degrees, after the alignment).

    Returns
    -------
    str or None
        The warning, naming ``--w-rot balanced``, where the bound exceeds
        :data:`ROTATION_BOUND_FACTOR` times the largest calibration rotation error.
    """
    errors = np.asarray(cal_rotation_deg, dtype=float)
    if w_rot_method != "fixed" or not w_rot > 0 or rotation_bound_deg is None or len(errors) == 0:
        return None
    largest = float(np.max(errors))
    if not rotation_bound_deg > ROTATION_BOUND_FACTOR * largest:
        return None
    return (f"--w-rot {w_rot:g}: the region allows up to {rotation_bound_deg:.3g} deg of rotation (with an exact "
            f"centre), over {ROTATION_BOUND_FACTOR:g}x the largest calibration rotation error ({largest:.3g} deg): "
            "with a fixed weight per rad^2 the rotation bound follows the translation unit, not the rotation errors; "
            "--w-rot balanced weighs a median rotation error as much as a median centre error (or --region box for "
            "joint rotation and centre bounds)")
