"""How much source recording a sigma needs: its rank correlation against training rows.

The log-linear sigma (:class:`egocp.difficulty.simple.LogLinearDifficulty`) is fitted on the
first ``n`` anchors of the source participant in time order (as if it had recorded less), for
growing ``n``, and ranked against the held-out scores of each split's test participants, with
the block-bootstrap interval of :mod:`egocp.study.uncertainty`. The untrained speed sigma is
the line it has to reach: it needs no rows at all.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.anchors import anchor_cell, anchor_cells, anchor_features
from egocp.study.uncertainty import BLOCK_FRAMES, RESAMPLES, cell_resamples, interval_of

__all__ = ["LEARNING_SIZES", "LEARNING_COLUMNS", "learning_curve"]

#: Training rows tried (``None``: every source anchor).
LEARNING_SIZES = (25, 50, 100, 200, 400, 800, 1600, None)

LEARNING_COLUMNS = ["split", "predictor", "k", "model", "train_rows", "spearman", "spearman_lo", "spearman_hi",
                    "n_test", "block_frames"]


def _ranks(sigma: np.ndarray, scores: np.ndarray, idx: np.ndarray) -> tuple[float, float, float]:
    from egocp.conformal.intervals import spearman_rows

    est = float(spearman_rows(sigma[None, :], scores[None, :])[0])
    lo, hi = interval_of(spearman_rows(sigma[idx], scores[idx]))
    return est, lo, hi


def learning_curve(participants: dict, anchors: pd.DataFrame, source: str, splits: dict,
                   predictor: str = "const-vel", k: int = 10, sizes=LEARNING_SIZES,
                   block_frames: int = BLOCK_FRAMES, n_resamples: int = RESAMPLES, seed: int = 0) -> pd.DataFrame:
    """Spearman of the log-linear sigma with each split's held-out scores, per training size.

    Parameters
    ----------
    participants : dict of str to Participant
        The data (the causal features are computed from the poses).
    anchors : pandas.DataFrame
        The per-anchor table (``results/anchors.parquet``).
    source : str
        The participant the sigma learns from (its anchors in time order).
    splits : dict of str to (str, sequence of str)
        ``{name: (calibration participant, test participants)}``; the test participants are ranked.
    predictor : str
    k : int
    sizes : sequence of int or None
        Training rows (the first ``n`` source anchors); ``None`` is every one. Sizes above the
        source's anchors are skipped.

    Returns
    -------
    pandas.DataFrame
        :data:`LEARNING_COLUMNS`, one row per split and size (``model`` ``loglinear``), and
        one ``speed`` row per split (``train_rows`` 0: the untrained baseline).
    """
    from egocp.difficulty.features import FEATURE_NAMES
    from egocp.difficulty.simple import MIN_ROWS, LogLinearDifficulty

    cells = anchor_cells(anchors)
    train = anchor_cell(cells, [source], predictor, k)
    X = anchor_features(participants, train)
    y = train["score_geodesic"].to_numpy(float)
    speed = FEATURE_NAMES.index("trans_vel")
    out = []
    for split, (_, tests) in splits.items():
        rows = anchor_cell(cells, list(tests), predictor, k)   # every anchor of them, as the adaptive table
        Xt, st = anchor_features(participants, rows), rows["score_geodesic"].to_numpy(float)
        idx, _ = cell_resamples(rows["anchor"].to_numpy(), rows["video"].to_numpy(), block_frames, n_resamples, seed)
        base = {"split": split, "predictor": predictor, "k": int(k), "n_test": len(rows),
                "block_frames": int(block_frames)}
        est, lo, hi = _ranks(Xt[:, speed], st, idx)
        out.append({**base, "model": "speed", "train_rows": 0, "spearman": est, "spearman_lo": lo, "spearman_hi": hi})
        for n in sizes:
            n = len(X) if n is None else int(n)
            if n > len(X) or n < MIN_ROWS:
                continue
            sigma = LogLinearDifficulty().fit(X[:n], y[:n]).sigma(Xt)
            est, lo, hi = _ranks(sigma, st, idx)
            out.append({**base, "model": "loglinear", "train_rows": n, "spearman": est, "spearman_lo": lo,
                        "spearman_hi": hi})
    table = pd.DataFrame(out, columns=LEARNING_COLUMNS)
    return table.drop_duplicates(["split", "model", "train_rows"]).reset_index(drop=True)
