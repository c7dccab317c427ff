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
from .geometry.validation import as_scores

__all__ = ["resplit_coverage"]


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
