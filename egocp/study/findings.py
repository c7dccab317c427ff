"""Which of the paper's findings hold on this run: verdicts chosen from intervals.

Every claim the write-up makes about a finding is a count of cells whose 95% interval lies on
one side of a line, never a comparison of point estimates:

- :func:`gap_verdicts`: the coverage gap of one threshold (Table 1): per within-participant
  cell, is the coverage of the frames above the calibration frames' displacement quartile
  below the target (``holds``), above it (``inverts``), or neither (``no difference``)?
- :func:`adaptive_verdicts`: adaptive CP against standard CP (Table 3): per cross-participant
  cell, the paired difference of a method's Q4 coverage and standard CP's on the same test
  frames and resamples;
- :func:`geo_verdicts`: geodesic against Euclidean scores (Table 2): per cross-participant
  cell, is the geodesic top quartile's mean camera displacement above the Euclidean score's
  (the ratio's paired interval above 1)?
- :func:`shift_sentence`: why standard CP from one participant over- or under-covers the
  others (:func:`egocp.study.halves.shift_table`);
- :func:`count_sentence`: one sentence from a verdict table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["VERDICTS", "verdict", "gap_verdicts", "adaptive_verdicts", "geo_verdicts", "count_sentence",
           "finding_summary", "shift_sentence"]

#: The words a verdict can take, in the order the sentences list them.
VERDICTS = ("holds", "no difference", "inverts")


def verdict(lo: float, hi: float, line: float = 0.0, holds_below: bool = True) -> str:
    """``holds`` where the interval ``[lo, hi]`` lies on the finding's side of ``line``
    (below it with ``holds_below``, else above), ``inverts`` where on the other side, ``no
    difference`` where it contains the line or is NaN."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no difference"
    below, above = hi < line, lo > line
    if below or above:
        return "holds" if below == holds_below else "inverts"
    return "no difference"


def gap_verdicts(gap: pd.DataFrame, alpha: float = 0.1, metric: str = "q4c_displacement") -> pd.DataFrame:
    """Table 1's finding per cell: does one threshold under-cover the hardest frames?

    Parameters
    ----------
    gap : pandas.DataFrame
        ``results/gap.csv`` (with ``<metric>_lo``/``<metric>_hi``).
    alpha : float
        The target is ``1 - alpha``.
    metric : str
        The conditional coverage judged: by default the frames above the calibration
        frames' 75th percentile of true displacement (edges known before any test outcome).
        The paper's own-score Q4 of standard CP is fixed by its overall coverage and so
        cannot tell.

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, k, estimate, lo, hi, verdict``.
    """
    rows = gap.dropna(subset=[metric])
    out = rows[["participant", "predictor", "k"]].copy()
    out["estimate"], out["lo"], out["hi"] = rows[metric], rows[f"{metric}_lo"], rows[f"{metric}_hi"]
    out["verdict"] = [verdict(lo, hi, 1 - alpha, holds_below=True) for lo, hi in zip(out.lo, out.hi)]
    return out.reset_index(drop=True)


def adaptive_verdicts(adaptive: pd.DataFrame, method: str = "bridge", metric: str = "q4_own",
                      score: str = "geodesic") -> pd.DataFrame:
    """Table 3's finding per cell: does ``method`` raise Q4 coverage over standard CP?

    Parameters
    ----------
    adaptive : pandas.DataFrame
        ``results/adaptive.csv`` (with ``vs_std_<metric>`` and its interval: the paired
        difference from standard CP on the same test frames and resamples).
    method, metric, score : str

    Returns
    -------
    pandas.DataFrame
        ``split, predictor, k, estimate, lo, hi, verdict`` (``holds``: higher than
        standard CP).
    """
    col = f"vs_std_{metric}"
    rows = adaptive[(adaptive["method"] == method) & (adaptive["score"] == score)].dropna(subset=[col])
    out = rows[["split", "predictor", "k"]].copy()
    out["estimate"], out["lo"], out["hi"] = rows[col], rows[f"{col}_lo"], rows[f"{col}_hi"]
    out["verdict"] = [verdict(lo, hi, 0.0, holds_below=False) for lo, hi in zip(out.lo, out.hi)]
    return out.reset_index(drop=True)


def geo_verdicts(geo: pd.DataFrame, against=("vector",)) -> pd.DataFrame:
    """Table 2's finding per cell: do the geodesic score's hardest frames move more?

    Parameters
    ----------
    geo : pandas.DataFrame
        ``results/geo_vs_euclidean.csv`` (with ``geodesic_displacement_ratio`` and its
        interval: the geodesic top quartile's mean displacement over the other score's, the
        same resamples).
    against : sequence of str
        The Euclidean scores compared (the paper's Euclidean score is the raw vector one;
        the chordal score ranks frames like the geodesic one wherever rotations are small).

    Returns
    -------
    pandas.DataFrame
        ``predictor, k, score, estimate, lo, hi, verdict`` (``holds``: the ratio's interval
        above 1).
    """
    col = "geodesic_displacement_ratio"
    rows = geo[geo["score"].isin(list(against))].dropna(subset=[col])
    out = rows[["predictor", "k", "score"]].copy()
    out["estimate"], out["lo"], out["hi"] = rows[col], rows[f"{col}_lo"], rows[f"{col}_hi"]
    out["verdict"] = [verdict(lo, hi, 1.0, holds_below=False) for lo, hi in zip(out.lo, out.hi)]
    return out.reset_index(drop=True)


def shift_sentence(shift: pd.DataFrame, split: str, predictor: str = "const-vel", k: int = 10,
                   alpha: float = 0.1, unit: str = "scene units") -> str:
    """One sentence on why standard CP calibrated on one participant misses the target on the
    others, from :func:`egocp.study.halves.shift_table`: the calibration participant's
    threshold against each test participant's own, how many test participants it over- or
    under-covers (their 95% intervals above or below ``1 - alpha``), and what the oracle
    calibration on their own first halves gives. ``""`` where the table lacks the cell."""
    cell = shift[(shift["split"] == split) & (shift["predictor"] == predictor) & (shift["k"] == int(k))]
    cal, test = cell[cell["role"] == "calibration"], cell[cell["role"] == "test"]
    if cal.empty or test.empty:
        return ""
    c = cal.iloc[0]
    target = 1 - alpha
    above = int((test["threshold"] < c["threshold"]).sum())
    over = int((test["std_coverage_lo"] > target).sum())
    under = int((test["std_coverage_hi"] < target).sum())
    steps = test["displacement_median"]
    rank = int((steps > c["displacement_median"]).sum())
    pace = ("faster than every test participant" if rank == 0 else
            "slower than every test participant" if rank == len(test) else
            f"faster than {len(test) - rank} of the {len(test)} test participants")
    text = (f"Calibrated on {c['participant']} (median camera step {c['displacement_median']:.3g} {unit}, {pace}: "
            f"{steps.min():.3g}-{steps.max():.3g}), the one threshold ({c['threshold']:.4g}) is above the own "
            f"threshold of {above} of the {len(test)} test participants; standard CP over-covers {over} of them and "
            f"under-covers {under} (95% intervals against {target:g}; "
            f"{_range(test, 'std_coverage')})")
    oracle = test.dropna(subset=["oracle_coverage"])
    if len(oracle):
        low = int((oracle["oracle_coverage_hi"] < target).sum())
        text += (f". Calibrated on the first half of each test participant's own frames instead, one threshold "
                 f"covers the second halves at {_range(oracle, 'oracle_coverage')}, below the target for "
                 f"{low} of them")
    return text + "."


def _range(rows: pd.DataFrame, col: str) -> str:
    lo, hi = rows[col].min(), rows[col].max()
    return f"{lo:.3f}" if np.isclose(lo, hi) else f"{lo:.3f}-{hi:.3f}"


def count_sentence(verdicts: pd.DataFrame, what: str) -> str:
    """``"<what>: holds in 90 of 108 cells, no difference in 15, inverts in 3"``."""
    counts = verdicts["verdict"].value_counts()
    parts = [f"{v} in {int(counts.get(v, 0))}" for v in VERDICTS]
    parts[0] += f" of {len(verdicts)} cells"
    return f"{what}: " + ", ".join(parts)


def finding_summary(verdicts: pd.DataFrame) -> str:
    """One word for a finding over its cells: ``holds`` where most cells hold and none
    inverts, ``inverts`` where most invert and none holds, ``mixed`` where cells go both ways,
    ``no difference`` otherwise."""
    counts = verdicts["verdict"].value_counts()
    holds, inverts, n = int(counts.get("holds", 0)), int(counts.get("inverts", 0)), len(verdicts)
    if holds and inverts:
        return "mixed"
    if holds > n / 2:
        return "holds"
    if inverts > n / 2:
        return "inverts"
    return "no difference"
