"""The study's protocol: who calibrates and who is tested, at which horizons and level, and
the k-frame guard that keeps the roles apart.

Constants
---------
:data:`PARTICIPANTS` (the paper's twelve), :data:`HORIZONS` (k in frames), :data:`ALPHA`,
:data:`ADAPTIVE_SPLITS` (Table 3's cross-participant splits), :data:`GEO_SPLIT` and
:data:`GEO_SCORES` (Table 2), :data:`STRATA` (Table 1's quartile stratifiers) and the
motion-group rule's :data:`MOTION_GROUP_K` and :data:`MOTION_GROUP_THRESHOLD`.

Functions
---------
- :func:`guard_after`: the k-frame guard every split of the study uses (the anchor table's
  within-participant roles, the oracle calibration's halves, the real sequences' parts, the
  block resplits): an anchor at most ``k`` frames after the frame where the previous part
  ends, in the same video, belongs to neither part, so that no target frame of one part is
  an anchor of the next;
- :func:`motion_groups`: the paper's High/Low motion groups;
- :func:`chronological_scores`, :func:`resplit_coverage`: a participant's scores in time
  order, and split CP over random exchangeable resplits of one score set (the textbook check
  of the finite-sample guarantee).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["PARTICIPANTS", "HORIZONS", "ALPHA", "ADAPTIVE_SPLITS", "GEO_SPLIT", "GEO_SCORES", "STRATA",
           "MOTION_GROUP_K", "MOTION_GROUP_THRESHOLD", "guard_after", "motion_groups", "chronological_scores",
           "resplit_coverage"]

#: The paper's participants.
PARTICIPANTS = tuple(f"P{i:02d}" for i in range(1, 13))
#: Horizons k of the tables (video frames).
HORIZONS = (10, 20, 30)
#: Miscoverage level of every table.
ALPHA = 0.1
#: Cross-participant splits of the paper's adaptive section (Table 3): (calibration, tests).
ADAPTIVE_SPLITS = {"cal-P06": ("P06", ("P07", "P08", "P10", "P12")),
                   "cal-P10": ("P10", ("P06", "P07", "P08", "P12"))}
#: The cross-participant split of Table 2 (geodesic against Euclidean scores).
GEO_SPLIT = ("P06", ("P07", "P08"))
#: The scores of Table 2: the paper's three, and the geodesic score with the balanced rotation weight.
GEO_SCORES = ("geodesic", "balanced", "chordal", "vector")
#: Table 1's quartile stratifiers, ``{label: anchor-table column}``.
STRATA = {"own score": "score_geodesic", "displacement": "displacement"}
#: The motion-group rule: the const-vel horizon and the median calibration score above which
#: a participant is High (the paper's units).
MOTION_GROUP_K = 10
MOTION_GROUP_THRESHOLD = 50.0


def guard_after(anchors, boundary, k: int, where=True) -> np.ndarray:
    """The k-frame guard: which anchors lie at most ``k`` frames after a part's boundary.

    Parameters
    ----------
    anchors : array_like of int, shape (N,)
        Anchor frame numbers.
    boundary : int or array_like of int, shape (N,)
        The frame where the previous part ends (its last anchor), or where the next part
        begins (a block's first frame), per anchor or for all.
    k : int
        Horizon in frames: the target of an anchor ``a`` is frame ``a + k``.
    where : bool or array_like of bool, shape (N,)
        Where a boundary applies (the same video as the previous part, a change of part).

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
        True for the guarded anchors: ``where & (anchors <= boundary + k)``; they belong to
        neither part.

    Examples
    --------
    >>> guard_after([3, 5, 8, 12], 5, 3).tolist()
    [True, True, True, False]
    """
    a = np.asarray(anchors, dtype=np.int64)
    return np.asarray(where, dtype=bool) & (a <= np.asarray(boundary, dtype=np.int64) + int(k))


def motion_groups(participants, k: int = MOTION_GROUP_K, threshold: float = MOTION_GROUP_THRESHOLD,
                  anchors: pd.DataFrame | None = None) -> pd.DataFrame:
    """The paper's motion-group rule: High if the median const-vel score (horizon ``k``)
    over the calibration half (first 50% of frames) exceeds ``threshold``.

    Parameters
    ----------
    participants : dict of str to Participant, or iterable of str
        The participants (their ids, where ``anchors`` holds their scores).
    anchors : pandas.DataFrame, optional
        The per-anchor table: the const-vel scores are read from it (its rows are in
        chronological order) instead of being predicted again.
    k : int
        Horizon in frames (:data:`MOTION_GROUP_K`, 10 in the paper).
    threshold : float
        Score threshold (:data:`MOTION_GROUP_THRESHOLD`, 50 in the paper's units).

    Returns
    -------
    pandas.DataFrame
        One row per participant: ``participant, n_scores, median_calibration_score, group``.
    """
    rows = []
    if anchors is not None:
        cv = anchors[(anchors["predictor"] == "const-vel") & (anchors["k"] == int(k))]
        by_pid = {pid: g["score_geodesic"].to_numpy(float) for pid, g in cv.groupby("participant", sort=False)}
    for pid in participants:
        s = by_pid.get(pid, np.zeros(0)) if anchors is not None else chronological_scores(participants[pid],
                                                                                           "const-vel", k)
        med = float(np.median(s[: len(s) // 2])) if len(s) >= 2 else float("nan")
        rows.append({"participant": pid, "n_scores": len(s), "median_calibration_score": med,
                     "group": "High" if med > threshold else "Low"})
    return pd.DataFrame(rows)


def chronological_scores(participant, predictor, k: int, w_rot: float = 1.0,
                         w_trans: float = 1.0) -> np.ndarray:
    """Geodesic scores of a participant's anchors in chronological order.

    Videos in id order, anchors in frame order within each video, so that the
    first half of the array is the within-participant calibration set.

    Parameters
    ----------
    participant : Participant
    predictor : Predictor or str
        A predictor or its name for :func:`egocp.predictors.get_predictor`.
    k : int
        Horizon in frames.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    from egocp.geometry import geodesic_score
    from egocp.predictors import get_predictor

    pred = get_predictor(predictor) if isinstance(predictor, str) else predictor
    parts = [geodesic_score(p.true, p.pred, w_rot, w_trans) for p in (pred.predict(v, k) for v in participant.videos)]
    return np.concatenate(parts) if parts else np.zeros(0)


def resplit_coverage(scores, alpha: float = 0.1, n_resplits: int = 1000, cal_fraction: float = 0.5,
                     seed: int = 0, progress: bool = False) -> pd.DataFrame:
    """Coverage of split CP over random calibration/test resplits of one score set.

    Random permutation makes the pairs exchangeable, so the mean coverage must lie in
    ``[1 - alpha, 1 - alpha + 1 / (n_cal + 1))`` up to sampling noise.

    Parameters
    ----------
    scores : array_like, shape (N,)
        Non-conformity scores of (estimate, truth) pairs.
    alpha : float
        Miscoverage level.
    n_resplits : int
        Number of random resplits.
    cal_fraction : float
        Share of the pairs used for calibration (the rest is test).
    seed : int
        Seed of the permutations.

    Returns
    -------
    pandas.DataFrame
        One row per resplit: ``resplit, n_cal, n_test, threshold, coverage,
        expected_coverage`` (the exact ``k / (n_cal + 1)``).
    """
    from tqdm.auto import tqdm

    from egocp.conformal import SplitCP, coverage, expected_coverage
    from egocp.geometry.validation import as_scores

    s = as_scores(scores, "scores")
    n_cal = int(round(cal_fraction * len(s)))
    if not 1 <= n_cal < len(s):
        raise ValueError(f"cal_fraction: {cal_fraction} leaves no calibration or no test pairs "
                         f"out of {len(s)}")
    rng = np.random.default_rng(seed)
    rows = []
    for r in tqdm(range(int(n_resplits)), desc="resplits", disable=not progress):
        perm = rng.permutation(len(s))
        cp = SplitCP(alpha).calibrate(s[perm[:n_cal]])
        rows.append({"resplit": r, "n_cal": n_cal, "n_test": len(s) - n_cal,
                     "threshold": cp.q_hat_, "coverage": coverage(cp.covers(s[perm[n_cal:]]))})
    table = pd.DataFrame(rows)
    table["expected_coverage"] = expected_coverage(n_cal, alpha)
    return table
