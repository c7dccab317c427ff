"""Summaries of what the predictors did: fallback rates by cause.

:func:`fallback_table` is pure (predictions in, a small table out) and serves both the
study notebooks (:func:`egocp.study.anchors.prediction_overview`) and ``results/run.json``
(:func:`egocp.study.run.reproduce.run_predictions`).
"""

from __future__ import annotations

from egocp._extras import needs

needs("pandas", extra="study", what="egocp.predictors.summary")   # one line naming the extra, not a bare error

import numpy as np
import pandas as pd

from egocp.data.model import natural_key, participant_of
from egocp.predictors.base import FALLBACK_CAUSES, Prediction, fallback_counts

__all__ = ["fallback_table"]


def _by_predictor(predictions, name) -> dict:
    """``{predictor: {(video id, k): Prediction}}`` from either accepted form."""
    if not predictions:
        return {}
    if all(isinstance(p, Prediction) for p in predictions.values()):  # one predictor, predict_dataset's form
        if name is None:
            name = ", ".join(sorted({p.backend for p in predictions.values()}))
        return {name: predictions}
    return dict(predictions)


def fallback_table(predictions: dict, name: str | None = None, participants=None,
                   fractions: bool = True) -> pd.DataFrame:
    """Fallback rates per cause, one row per (predictor, participant, k).

    Parameters
    ----------
    predictions : dict
        ``{predictor name: {(video id, k): Prediction}}``, or one predictor's ``{(video id, k): Prediction}`` (as
        :func:`~egocp.predictors.predict_dataset` returns; ``name`` labels it).
    name : str, optional
        The predictor's name for the second form (default: its backends).
    participants : iterable of str, optional
        Keep only these participants' videos.
    fractions : bool
        Fractions of the anchors (default) or integer counts.

    Returns
    -------
    pandas.DataFrame
        Columns ``predictor, participant, k, anchors, fallback`` and one per cause of
        :data:`~egocp.predictors.base.FALLBACK_CAUSES`, in that order; ``fallback`` and the
        cause columns are fractions of ``anchors`` (0 where there are no anchors) or counts.
        The cause columns of a row add up to its ``fallback``. Rows are sorted by predictor
        (in the given order), participant (``P2`` before ``P10``) and ``k``.
    """
    keep = None if participants is None else set(participants)
    rows = []
    for pname, preds in _by_predictor(predictions, name).items():
        groups: dict = {}
        for (vid, k), p in preds.items():
            pid = participant_of(vid)
            if keep is None or pid in keep:
                groups.setdefault((pid, int(k)), []).append(p)
        for pid, k in sorted(groups, key=lambda g: (natural_key(g[0]), g[1])):
            ps = groups[(pid, k)]
            n = sum(len(p) for p in ps)
            counts = fallback_counts(ps)
            total = sum(counts.values())
            scale = (1.0 / n if n else 0.0) if fractions else 1
            rows.append({"predictor": pname, "participant": pid, "k": k, "anchors": n, "fallback": total * scale,
                         **{c: counts[c] * scale for c in FALLBACK_CAUSES}})
    columns = ["predictor", "participant", "k", "anchors", "fallback", *FALLBACK_CAUSES]
    table = pd.DataFrame(rows, columns=columns)
    if not fractions:
        table[["fallback", *FALLBACK_CAUSES]] = table[["fallback", *FALLBACK_CAUSES]].astype(np.int64)
    return table
