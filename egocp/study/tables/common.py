"""What the three tables share: which predictors and participants a table covers, and the
notes of a row (why its values are NaN, an infinite threshold, too few test frames for Q4)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.methods import calibrate_quietly

__all__ = ["cell_backends", "names_in", "unusable", "infinite_note", "join_notes", "no_fallback_coverage", "quartile_note",
           "nan_row", "calibrate_quietly"]


def cell_backends(predictions, anchors: pd.DataFrame) -> dict:
    """``{(predictor, k): backend}`` from the predictions (the first one's at that k), or from
    the anchor table's ``backend`` column where ``predictions`` holds names only."""
    if isinstance(predictions, dict) and all(isinstance(p, dict) for p in predictions.values()):
        return {(name, int(kk)): p.backend for name, preds in predictions.items()
                for (vid, kk), p in reversed(list(preds.items()))}
    return {(name, int(k)): ", ".join(sorted(set(g))) for (name, k), g in
            anchors.groupby(["predictor", "k"], sort=False)["backend"]}


def names_in(values, anchors: pd.DataFrame, column: str) -> list:
    """The keys of ``values`` (a dict or a list), or every value of the anchor table's column in
    its order where ``values`` is None."""
    return [str(v) for v in pd.unique(anchors[column])] if values is None else list(values)


def unusable(n_cal: int, n_test: int) -> str:
    """Why an evaluation cell cannot be computed ("" when it can).

    A predictor may leave a participant without anchors (a strided predictor on very short
    videos): such a cell is kept as a row of NaN with this note, never dropped.
    """
    if n_cal == 0:
        return "no calibration anchors"
    if n_test == 0:
        return "no test anchors"
    return ""


def infinite_note(cp, alpha: float) -> str:
    """The note of a row whose threshold (or a Mondrian bin's) is infinite ("" otherwise):
    too few calibration scores for ``alpha``, so every test region is the whole space and the
    coverage of 1 means nothing."""
    from egocp.conformal import alpha_fraction

    need = int(np.ceil(1 / float(alpha_fraction(alpha)))) - 1
    if getattr(cp, "q_by_bin_", None):
        bad = {b: cp.n_by_bin_[b] for b, q in cp.q_by_bin_.items() if np.isinf(q)}
        if bad:
            return (f"infinite threshold in Mondrian bin(s) {', '.join(map(str, bad))} "
                    f"({', '.join(map(str, bad.values()))} calibration scores; alpha={alpha:g} needs {need})")
        return ""
    if cp.q_hat_ is not None and np.isinf(cp.q_hat_):
        return (f"infinite threshold: {cp.n_cal_} calibration scores are too few for alpha={alpha:g} "
                f"(needs {need}); coverage 1 is vacuous")
    return ""


def join_notes(*notes) -> str:
    return "; ".join(n for n in notes if n)


def no_fallback_coverage(covered, fallback) -> float:
    """Coverage over the test frames where the predictor did not fall back (NaN if none)."""
    keep = ~np.asarray(fallback, dtype=bool)
    return float(np.asarray(covered, dtype=bool)[keep].mean()) if keep.any() else float("nan")


def quartile_note(n_test: int) -> str:
    """The note of a computed row whose test frames are too few for a top quartile."""
    return "fewer than 4 test anchors: the top quartile is empty (Q4 is NaN)" if n_test < 4 else ""


def nan_row(columns, **known) -> dict:
    return {**{c: float("nan") for c in columns}, **known}
