"""The site's headline: coverage by difficulty quartile, one threshold against the best causal σ.

Difficulty is the true camera step ``||c_i - c_{i-1}||`` of each test frame, cut into
quartiles at the **calibration** frames' quartiles of it (edges known before any test
outcome, so a quartile may hold more or fewer than a quarter of the test frames). Standard CP
is compared with the learned causal σ that ranks the **calibration** scores best
(``best_causal`` of ``results/adaptive_sigma_ranks.csv``), on the same test frames; every
coverage has a 95% block-bootstrap interval, all methods of a cell on the same resamples.
A group-by over ``results/regions.parquet``, stored as ``results/adaptive_headline.csv``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["HEADLINE_COLUMNS", "headline_table", "quartile_edges"]

#: Columns of :func:`headline_table`.
HEADLINE_COLUMNS = ("split", "predictor", "k", "method", "role", "quartile", "lower_edge", "n", "coverage",
                    "coverage_lo", "coverage_hi", "block_frames")


def quartile_edges(values) -> np.ndarray:
    """The three inner quartile edges of ``values`` (shape (3,)): the 25th, 50th and 75th
    percentiles."""
    return np.quantile(np.asarray(values, dtype=float), [0.25, 0.5, 0.75])


def headline_table(regions: pd.DataFrame, sigma_ranks: pd.DataFrame, predictor: str = "const-vel",
                   score: str = "geodesic", baseline: str = "std-cp") -> pd.DataFrame:
    """Coverage per calibration-edged displacement quartile, standard CP and the best causal σ.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (:func:`egocp.study.tables.adaptive.adaptive_study`).
    sigma_ranks : pandas.DataFrame
        :func:`egocp.study.uncertainty.sigma_rank_table` (its ``best_causal`` per cell,
        chosen on the calibration rows).
    predictor, score : str
        The cells shown.
    baseline : str
        The method the best causal σ is set against.

    Returns
    -------
    pandas.DataFrame
        One row per (split, k, method, quartile), columns :data:`HEADLINE_COLUMNS`:
        ``role`` (``"one threshold"`` or ``"best causal sigma"``), ``quartile`` 1-4,
        ``lower_edge`` its lower displacement edge (scene units; 0 for the first), ``n`` test
        frames in it, ``coverage`` with its interval.
    """
    from egocp.study.uncertainty import BLOCK_FRAMES, cell_resamples, interval_of

    keep = (regions["predictor"] == predictor) & (regions["score"] == score)
    rows = regions[keep]
    ranks = sigma_ranks[sigma_ranks["predictor"] == predictor].drop_duplicates(["split", "k"])
    best = ranks.set_index(["split", "k"])["best_causal"]
    out = []
    for (split, k), cell in rows.groupby(["split", "k"], sort=False):
        method = best.get((split, k))
        if not isinstance(method, str) or not method:
            continue
        cal = cell[(cell["role"] == "calibration") & (cell["method"] == baseline)]
        test = cell[cell["role"] == "test"]
        base, other = test[test["method"] == baseline], test[test["method"] == method]
        if cal.empty or base.empty or other.empty:
            continue
        edges = quartile_edges(cal["displacement"])
        keys = pd.MultiIndex.from_arrays([base["video"].to_numpy(), base["anchor"].to_numpy()])
        other = other.set_index(["video", "anchor"]).reindex(keys)
        quartile = np.searchsorted(edges, base["displacement"].to_numpy(float), side="right")
        idx, _ = cell_resamples(base["anchor"].to_numpy(), base["video"].to_numpy())
        for role, name, covered in (("one threshold", baseline, base["covered"].to_numpy(bool)),
                                    ("best causal sigma", method, other["covered"].to_numpy(bool))):
            for q in range(4):
                inside = quartile == q
                ci, qi = covered[idx], inside[idx]
                with np.errstate(invalid="ignore", divide="ignore"):
                    reps = (ci & qi).sum(axis=1) / qi.sum(axis=1)
                lo, hi = interval_of(reps)
                out.append({"split": split, "predictor": predictor, "k": int(k), "method": name, "role": role,
                            "quartile": q + 1, "lower_edge": 0.0 if q == 0 else float(edges[q - 1]),
                            "n": int(inside.sum()),
                            "coverage": float(covered[inside].mean()) if inside.any() else float("nan"),
                            "coverage_lo": lo, "coverage_hi": hi, "block_frames": BLOCK_FRAMES})
    return pd.DataFrame(out, columns=list(HEADLINE_COLUMNS))
