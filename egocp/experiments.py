"""Evaluation protocols that turn scores into tidy result tables.

So far: random exchangeable resplits of one score set (the textbook check of a
finite-sample guarantee on real estimator errors). The study's within- and
cross-participant protocols join this module with the predictors.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from .conformal import SplitCP, coverage, expected_coverage
from .geometry import geodesic_score
from .geometry.validation import as_scores
from .predictors import get_predictor

__all__ = ["resplit_coverage", "chronological_scores", "motion_groups"]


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


def chronological_scores(participant, predictor, k: int, w_rot: float = 1.0,
                         w_trans: float = 1.0) -> np.ndarray:
    """Geodesic scores of a participant's anchors in chronological order.

    Videos in id order, anchors in frame order within each video (DESIGN §5), so that the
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
    pred = get_predictor(predictor) if isinstance(predictor, str) else predictor
    parts = [geodesic_score(p.true, p.pred, w_rot, w_trans) for p in (pred.predict(v, k) for v in participant.videos)]
    return np.concatenate(parts) if parts else np.zeros(0)


def motion_groups(participants: dict, k: int = 10, threshold: float = 50.0) -> pd.DataFrame:
    """The paper's motion-group rule: High if the median const-vel score (horizon ``k``)
    over the calibration half (first 50% of frames) exceeds ``threshold``.

    Parameters
    ----------
    participants : dict of str to Participant
    k : int
        Horizon in frames (10 in the paper).
    threshold : float
        Score threshold (50 in the paper's units).

    Returns
    -------
    pandas.DataFrame
        One row per participant: ``participant, n_scores, median_calibration_score, group``.
    """
    rows = []
    for pid, part in participants.items():
        s = chronological_scores(part, "const-vel", k)
        med = float(np.median(s[: len(s) // 2])) if len(s) >= 2 else float("nan")
        rows.append({"participant": pid, "n_scores": len(s), "median_calibration_score": med,
                     "group": "High" if med > threshold else "Low"})
    return pd.DataFrame(rows)
