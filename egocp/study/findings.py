"""Which of the paper's findings hold on this run: verdicts tested over families of cells.

Every claim the write-up makes about a finding is a count of cells over a family, each cell
tested with its bootstrap standard error (the normal approximation), Holm-corrected over the
family, with three outcomes (:func:`egocp.conformal.verdicts.family_verdicts`): ``holds`` (the
claim's one-sided test rejects), ``equivalent`` (two one-sided tests show the quantity within
:data:`MARGIN` of the reference: the only outcome that says "no difference") and ``cannot
tell`` (neither). Never a comparison of point estimates:

- :func:`gap_verdicts`: the coverage gap of one threshold (Table 1): per within-participant
  cell, does the coverage of the frames above the calibration frames' displacement quartile
  lie below ``1 - alpha - margin`` (0.85: the target minus the margin)? Equivalence: within
  ``±margin`` of the target. With ``line=HALF_GAP_Q4`` the same family tests whether the gap
  is at least half the paper's (Q4 below 0.75);
- :func:`adaptive_verdicts`: adaptive CP against standard CP (Table 3): per cross-participant
  cell, does the Bridge raise the coverage of the top calibration-edged displacement quartile
  (:func:`egocp.study.tables.effects.method_effect_table`: both recalibrated on the same
  resamples)? Equivalence: the paired difference within ``±margin`` of 0; the overall coverage
  of both methods beside it;
- :func:`geo_verdicts`: geodesic against Euclidean scores (Table 2): per cross-participant
  cell, is the geodesic top quartile's mean camera displacement above the other score's (the
  ratio above 1)? One family per compared score (the raw-vector and the chordal one);
  equivalence: the ratio within ``1 ± margin``;
- :func:`paired_verdicts`: any paired difference above 0 (a sigma's rank correlation minus
  the speed baseline's on the real trajectories);
- :func:`verdict`: the side of one interval, for single-cell words of the pages;
- :func:`shift_sentence`: why standard CP from one participant over- or under-covers the
  others (:func:`egocp.study.halves.shift_table`), counted by :func:`directed_verdicts`;
- :func:`interval_se`: the standard error a stored 95% interval implies, for tables that
  store no standard error;
- :func:`count_sentence`: one sentence from a verdict table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["MARGIN", "LEVEL", "HALF_GAP_Q4", "verdict", "gap_verdicts", "adaptive_verdicts", "geo_verdicts",
           "paired_verdicts", "count_sentence", "shift_sentence", "interval_se", "directed_verdicts"]

#: Half-width of every equivalence band, and Table 1's margin below the target.
MARGIN = 0.05
#: Family-wise error rate of every family of tests.
LEVEL = 0.05
#: Top-quartile coverage at which the gap is half the paper's (about 0.3 below 0.9).
HALF_GAP_Q4 = 0.75

#: The columns every verdict table ends with.
_TESTS = ["estimate", "se", "lo", "hi", "p", "p_holm", "p_tost_holm", "verdict"]


def verdict(lo: float, hi: float, line: float = 0.0, holds_below: bool = True) -> str:
    """One cell's interval against a line, for a page's words about that cell alone (no
    count): ``holds`` where ``[lo, hi]`` lies on the finding's side of ``line`` (below it with
    ``holds_below``, else above), ``inverts`` where on the other side, ``cannot tell`` where it
    contains the line or is NaN (which is no evidence of no difference)."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "cannot tell"
    below, above = hi < line, lo > line
    if below or above:
        return "holds" if below == holds_below else "inverts"
    return "cannot tell"


def _tested(rows: pd.DataFrame, keys, estimate: str, null: float, alternative: str, reference: float,
            margin: float, level: float) -> pd.DataFrame:
    """``keys`` of ``rows`` with the family's :data:`_TESTS` columns (one family: all rows)."""
    from egocp.conformal.verdicts import family_verdicts

    se = f"{estimate}_se"
    if se not in rows:
        raise ValueError(f"{se}: the table has no bootstrap standard error of {estimate} (rerun its stage)")
    out = rows[list(keys)].copy()
    out["estimate"], out["se"] = rows[estimate].to_numpy(float), rows[se].to_numpy(float)
    out["lo"], out["hi"] = rows[f"{estimate}_lo"].to_numpy(float), rows[f"{estimate}_hi"].to_numpy(float)
    v = family_verdicts(out["estimate"], out["se"], null=null, alternative=alternative, reference=reference,
                        margin=margin, level=level)
    out["p"], out["p_holm"], out["p_tost_holm"], out["verdict"] = v.p, v.p_holm, v.p_tost_holm, list(v.outcomes)
    return out.reset_index(drop=True)


def gap_verdicts(gap: pd.DataFrame, alpha: float = 0.1, metric: str = "q4c_displacement", margin: float = MARGIN,
                 line: float | None = None, level: float = LEVEL) -> pd.DataFrame:
    """Table 1's finding per cell: does one threshold under-cover the hardest frames by more
    than the margin?

    Parameters
    ----------
    gap : pandas.DataFrame
        ``results/gap.csv`` (with ``<metric>_se``, ``_lo`` and ``_hi``).
    alpha : float
        The target is ``1 - alpha``.
    metric : str
        The conditional coverage judged: by default the frames above the calibration
        frames' 75th percentile of true displacement (edges known before any test outcome).
        The paper's own-score Q4 of standard CP is fixed by its overall coverage and so
        cannot tell.
    margin : float
        The claim is ``metric < 1 - alpha - margin``; equivalence ``|metric - (1 - alpha)| <
        margin``.
    line : float, optional
        Another boundary of the claim (:data:`HALF_GAP_Q4`: the gap at least half the
        paper's), instead of ``1 - alpha - margin``.
    level : float
        Family-wise error rate (Holm over the cells with a value).

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, k, estimate, se, lo, hi, p, p_holm, p_tost_holm, verdict``
        (``holds``, ``equivalent`` or ``cannot tell``).
    """
    rows = gap.dropna(subset=[metric])
    null = 1 - alpha - margin if line is None else float(line)
    return _tested(rows, ["participant", "predictor", "k"], metric, null, "less", 1 - alpha, margin, level)


def adaptive_verdicts(effect: pd.DataFrame, method: str = "bridge", stratum: str = "Q4", margin: float = MARGIN,
                      level: float = LEVEL) -> pd.DataFrame:
    """Table 3's finding per cell: does ``method`` raise the coverage of a calibration-edged
    displacement quartile over standard CP's on the same frames?

    Parameters
    ----------
    effect : pandas.DataFrame
        ``results/adaptive_effect.csv`` (:func:`egocp.study.tables.effects.method_effect_table`:
        ``difference`` with its paired ``_se``, ``_lo``, ``_hi``).
    method : str
    stratum : str
        ``"Q4"`` (the fastest frames) .. ``"Q1"``, or ``"all"``.
    margin, level : float
        Equivalence: the difference within ``±margin`` of 0; Holm at ``level``.

    Returns
    -------
    pandas.DataFrame
        ``split, predictor, k, coverage, reference_coverage`` (both overall, beside the
        verdict), ``estimate`` (the stratum's difference), ``se, lo, hi, p, p_holm,
        p_tost_holm, verdict`` (``holds``: higher than standard CP).
    """
    keys = ["split", "predictor", "k"]
    mine = effect[effect["method"] == method]
    out = paired_verdicts(mine[mine["stratum"] == stratum], "difference", keys, margin, level)
    overall = mine[mine["stratum"] == "all"].set_index(keys)[["coverage", "reference_coverage"]]
    at = pd.MultiIndex.from_frame(out[keys])
    out.insert(3, "coverage", overall["coverage"].reindex(at).to_numpy())
    out.insert(4, "reference_coverage", overall["reference_coverage"].reindex(at).to_numpy())
    return out


def paired_verdicts(rows: pd.DataFrame, column: str, keys, margin: float = MARGIN,
                    level: float = LEVEL) -> pd.DataFrame:
    """Per row, is a paired difference above 0? One Holm family over the rows with a value.

    Parameters
    ----------
    rows : pandas.DataFrame
        With ``column`` and its ``_se``, ``_lo``, ``_hi``.
    column : str
    keys : sequence of str
        The columns that name a cell.
    margin, level : float
        Equivalence: the difference within ``±margin`` of 0; Holm at ``level``.

    Returns
    -------
    pandas.DataFrame
        ``keys`` and ``estimate, se, lo, hi, p, p_holm, p_tost_holm, verdict``.
    """
    return _tested(rows.dropna(subset=[column]), list(keys), column, 0.0, "greater", 0.0, margin, level)


def geo_verdicts(geo: pd.DataFrame, against=("vector", "chordal"), margin: float = MARGIN,
                 level: float = LEVEL) -> pd.DataFrame:
    """Table 2's finding per cell: do the geodesic score's hardest frames move more?

    Parameters
    ----------
    geo : pandas.DataFrame
        ``results/geo_vs_euclidean.csv`` (with ``geodesic_displacement_ratio`` and its
        ``_se``, ``_lo``, ``_hi``: the geodesic top quartile's mean displacement over the other
        score's, the same resamples).
    against : sequence of str
        The scores compared, each its own family (the paper's Euclidean score is the raw
        vector one; the chordal score ranks frames like the geodesic one wherever rotations are
        small).
    margin, level : float
        Equivalence: the ratio within ``1 ± margin``; Holm at ``level`` within each family.

    Returns
    -------
    pandas.DataFrame
        ``predictor, k, score, estimate, se, lo, hi, p, p_holm, p_tost_holm, verdict``
        (``holds``: the ratio above 1), the families in the order of ``against``.
    """
    col = "geodesic_displacement_ratio"
    parts = [_tested(geo[geo["score"] == kind].dropna(subset=[col]), ["predictor", "k", "score"], col, 1.0,
                     "greater", 1.0, margin, level) for kind in against]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["predictor", "k", "score", *_TESTS])


def interval_se(lo, hi, level: float = 0.95) -> np.ndarray:
    """The standard error a stored two-sided interval implies under the normal approximation:
    ``(hi - lo) / (2 z)``, ``z`` the standard normal's ``(1 + level) / 2`` quantile (1.96 at
    0.95), as the paper's pooled Table 1 row reads its cells' intervals.

    Parameters
    ----------
    lo, hi : array_like of float
        The interval's ends (NaN where none: NaN out, which the verdicts read as p = 1).
    level : float
        The interval's confidence level.

    Returns
    -------
    numpy.ndarray of float
    """
    from scipy.stats import norm

    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return np.maximum(hi - lo, 0.0) / (2 * norm.ppf(0.5 + level / 2))


def directed_verdicts(estimate, se, target: float, margin: float = MARGIN, level: float = LEVEL) -> dict:
    """Which cells lie above, below or within ``margin`` of ``target``, three outcomes per cell.

    The two one-sided claims of every cell (above ``target``, below it) form one Holm family
    of ``2 m`` tests (:func:`egocp.conformal.verdicts.one_sided_p`, normal approximation on
    ``se``); a cell neither above nor below whose two one-sided tests of equivalence
    (:func:`~egocp.conformal.verdicts.tost_p`, Holm over the ``m`` cells) show it within
    ``target ± margin`` is ``equivalent``; the rest cannot tell.

    Parameters
    ----------
    estimate, se : array_like of float, shape (m,)
    target : float
    margin, level : float

    Returns
    -------
    dict
        ``{"above": int, "below": int, "equivalent": int, "cannot tell": int}``.
    """
    from egocp.conformal.verdicts import holm, one_sided_p, tost_p

    est, s = np.asarray(estimate, dtype=float).reshape(-1), np.asarray(se, dtype=float).reshape(-1)
    m = len(est)
    p = holm(np.concatenate([one_sided_p(est, s, target, "greater"), one_sided_p(est, s, target, "less")]))
    above, below = p[:m] <= level, p[m:] <= level
    equivalent = ~above & ~below & (holm(tost_p(est, s, target, margin)) <= level)
    return {"above": int(above.sum()), "below": int(below.sum()), "equivalent": int(equivalent.sum()),
            "cannot tell": int(m - above.sum() - below.sum() - equivalent.sum())}


def shift_sentence(shift: pd.DataFrame, split: str, predictor: str = "const-vel", k: int = 10,
                   alpha: float = 0.1, unit: str = "scene units", margin: float = MARGIN,
                   level: float = LEVEL) -> str:
    """One sentence on why standard CP calibrated on one participant misses the target on the
    others, from :func:`egocp.study.halves.shift_table`: the calibration participant's
    threshold against each test participant's own, how many test participants it over- or
    under-covers, and what the oracle calibration on their own first halves gives.

    The counts have the three outcomes of every count of the write-up
    (:func:`directed_verdicts`: one-sided tests on the bootstrap standard error, Holm over the
    test participants, equivalence within ``±margin`` of ``1 - alpha`` by two one-sided
    tests). The shift table stores each coverage's 95% interval, not its standard error: the
    standard error is derived from the interval (:func:`interval_se`, half its width over
    1.96). ``""`` where the table lacks the cell."""
    cell = shift[(shift["split"] == split) & (shift["predictor"] == predictor) & (shift["k"] == int(k))]
    cal, test = cell[cell["role"] == "calibration"], cell[cell["role"] == "test"]
    if cal.empty or test.empty:
        return ""
    c = cal.iloc[0]
    target = 1 - alpha
    above = int((test["threshold"] < c["threshold"]).sum())
    std = directed_verdicts(test["std_coverage"], interval_se(test["std_coverage_lo"], test["std_coverage_hi"]),
                            target, margin, level)
    steps = test["displacement_median"]
    rank = int((steps > c["displacement_median"]).sum())
    pace = ("faster than every test participant" if rank == 0 else
            "slower than every test participant" if rank == len(test) else
            f"faster than {len(test) - rank} of the {len(test)} test participants")
    text = (f"Calibrated on {c['participant']} (median camera step {c['displacement_median']:.3g} {unit}, {pace}: "
            f"{steps.min():.3g}-{steps.max():.3g}), the one threshold ({c['threshold']:.4g}) is above the own "
            f"threshold of {above} of the {len(test)} test participants; standard CP over-covers {std['above']} of "
            f"them and under-covers {std['below']}, is equivalent to {target:g} within ±{margin:g} for "
            f"{std['equivalent']} and cannot tell for {std['cannot tell']} (one-sided tests on standard errors from "
            f"the 95% intervals, Holm over the test participants, level {level:g}; {_range(test, 'std_coverage')})")
    oracle = test.dropna(subset=["oracle_coverage"])
    if len(oracle):
        orc = directed_verdicts(oracle["oracle_coverage"],
                                interval_se(oracle["oracle_coverage_lo"], oracle["oracle_coverage_hi"]),
                                target, margin, level)
        text += (f". Calibrated on the first half of each test participant's own frames instead, one threshold "
                 f"covers the second halves at {_range(oracle, 'oracle_coverage')}: below the target for "
                 f"{orc['below']} of them, above it for {orc['above']}, equivalent for {orc['equivalent']}")
    return text + "."


def _range(rows: pd.DataFrame, col: str) -> str:
    lo, hi = rows[col].min(), rows[col].max()
    return f"{lo:.3f}" if np.isclose(lo, hi) else f"{lo:.3f}-{hi:.3f}"


def count_sentence(verdicts: pd.DataFrame, what: str = "", unit: str = "cells", margin: float = MARGIN,
                   level: float = LEVEL) -> str:
    """``"<what>: holds in 18 of 36 cells (Holm, level 0.05); equivalent within ±0.05 in 3;
    cannot tell in the rest (15)"`` (:func:`egocp.conformal.verdicts.verdict_sentence`) from a
    verdict table of this module; without ``what`` the counts alone."""
    from egocp.conformal.verdicts import count_verdicts, verdict_sentence

    text = verdict_sentence(count_verdicts(verdicts["verdict"]), level=level, margin=margin, unit=unit)
    return f"{what}: {text}" if what else text
