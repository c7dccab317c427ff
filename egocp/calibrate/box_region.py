"""``egocp calibrate --region box``: the joint rotation and centre bounds beside the ball.

:func:`box_region` calibrates :class:`egocp.BoxCP` on the same (aligned) calibration pairs as
the score's ball and returns the JSON summary's ``"box"`` block and the per-frame columns
:data:`BOX_COLUMNS`. The ball keeps its own fields (``threshold``, ``region_rotation_deg``,
``test_coverage``) and per-frame columns (``radius``, ``covered``); the box's are separate, so
a reader of either never has to ask which region a number belongs to.

numpy only.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from egocp.calibrate.steps import PosePairs
from egocp.conformal import coverage

__all__ = ["box_region", "BOX_COLUMNS", "COVERED_COLUMNS"]

#: The per-frame CSV's columns of the box: the max-normalised score and 1 where both bounds hold.
BOX_COLUMNS = ("box_score", "box_covered")

#: Which region each per-frame coverage column refers to (the JSON's ``box.per_frame_columns``).
COVERED_COLUMNS = {
    "radius, covered": "the --score ball: covered = 1 where score <= radius (= threshold)",
    "box_score, box_covered": "the box: box_covered = 1 where box_score <= box.threshold, i.e. rotation <= "
                              "box.rotation_deg and centre <= box.translation",
}


def box_region(cal: PosePairs, test: PosePairs | None, alpha: float, ball: dict) -> tuple[dict, dict]:
    """The box region on the calibration pairs, its coverage of the test pairs, and its per-frame columns.

    Parameters
    ----------
    cal, test : PosePairs, PosePairs or None
        The calibration and test pairs, after the alignment.
    alpha : float
        Miscoverage level in (0, 1).
    ball : dict
        The ball's numbers to report beside the box: ``score``, ``threshold``,
        ``rotation_deg``, ``translation`` (None for the ``vector`` score) and
        ``test_coverage`` (None without a test set).

    Returns
    -------
    summary, columns : dict, dict
        ``summary``: ``m_rot_deg`` and ``m_trans`` (the calibration medians, degrees and the
        files' units), ``threshold`` (unitless, may be ``inf``), ``rotation_deg`` and
        ``translation`` (the joint bounds), ``cal_coverage``, ``test_coverage`` (None
        without a test set), ``ball`` and ``per_frame_columns`` (:data:`COVERED_COLUMNS`).
        ``columns``: :data:`BOX_COLUMNS`, each of shape (n_cal + n_test,), calibration rows
        first as in the per-frame table.

    Raises
    ------
    ValueError
        ``region box: ...`` where a calibration median is 0 (that part cannot be normalised).
    """
    from egocp.conformal.box import BoxCP

    try:
        with warnings.catch_warnings():     # too few pairs: run_calibrate says it once, for both regions
            warnings.simplefilter("ignore", UserWarning)
            box = BoxCP(alpha=alpha).calibrate(cal.gt, cal.est)
    except ValueError as exc:
        raise ValueError("region box: " + str(exc).removeprefix("BoxCP.calibrate: ")) from None
    size = box.region_size()
    scores = [box.calibration_scores_] + ([] if test is None else [box.scores(test.gt, test.est)])
    test_coverage = None if test is None else coverage(scores[1] <= box.threshold_)
    summary = {
        "m_rot_deg": math.degrees(box.m_rot_), "m_trans": box.m_trans_, "threshold": box.threshold_,
        "rotation_deg": size.rotation_deg, "translation": size.translation,
        "cal_coverage": coverage(scores[0] <= box.threshold_), "test_coverage": test_coverage,
        "ball": dict(ball), "per_frame_columns": dict(COVERED_COLUMNS),
    }
    s = np.concatenate(scores)
    return summary, {"box_score": s, "box_covered": (s <= box.threshold_).astype(int)}
