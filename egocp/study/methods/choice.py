"""The method the study recommends, picked by one rule that reads calibration rows only.

**The rule.** Among the registry's causal sigmas (:func:`candidate_methods`: every registered
method whose flags say ``causal`` and ``ranked``, i.e. a sigma known at the anchor that the
sigma-rank table ranks, and not ``sigma_from_calibration``: a sigma fitted on the calibration
scores themselves, as conditional calibration's threshold, would be ranked in-sample), the recommended method of a cell (split, predictor, k) is the one
whose sigma has the highest Spearman rank correlation with the **calibration** rows' scores
(``spearman_cal``: rows no model was trained on, and no test outcome). Ties, and candidates
without a finite calibration Spearman, follow the sigma-rank table's order
(:func:`egocp.study.methods.method_names` with ``order="ranks"``: the untrained ``speed``
first, then the trained sigmas by their registered order): the first of the tied wins.

Every part of the study that names "the" causal method uses this rule: the headline
(:mod:`egocp.study.headline`), the transfer checks (:mod:`egocp.study.transfer`), the
sigma-rank table's ``best_causal`` column (:func:`egocp.study.uncertainty.sigma_rank_table`)
and the texts that quote them. A method registered later with ``causal = True`` and
``ranked = True`` is a candidate without any other edit.

- :func:`candidate_methods`: the candidates, in tie-break order;
- :func:`recommended_method`: the rule on one cell's calibration Spearmans;
- :func:`calibration_spearman`: those Spearmans from the stored regions' calibration rows;
- :func:`recommended_methods`: the rule per cell of a sigma-rank table or of the regions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from egocp.study.methods.registry import method_names

__all__ = ["RULE", "candidate_methods", "recommended_method", "calibration_spearman", "recommended_methods"]

#: The rule in one sentence, for captions and the write-up.
RULE = ("the causal sigma (a registered method flagged causal and ranked, its sigma not fitted on the calibration "
        "scores) whose sigma ranks the calibration "
        "frames' scores best (Spearman on the calibration rows only), ties to the earlier in the sigma-rank "
        "table's order (speed first)")


def candidate_methods() -> tuple:
    """The registry's causal sigmas in tie-break order: ``method_names(causal=True,
    ranked=True, order="ranks")`` less the methods flagged ``sigma_from_calibration``."""
    from egocp.study.methods.registry import METHODS

    return tuple(m for m in method_names(causal=True, ranked=True, order="ranks")
                 if not METHODS[m].sigma_from_calibration)


def recommended_method(spearman_cal: Mapping, candidates=None) -> str | None:
    """The rule on one cell: the candidate with the highest calibration Spearman.

    Parameters
    ----------
    spearman_cal : mapping of str to float
        ``{method: Spearman of its sigma with the calibration rows' scores}``; methods that
        are not candidates are ignored, NaN values never win.
    candidates : sequence of str, optional
        Default :func:`candidate_methods` (their order breaks ties).

    Returns
    -------
    str or None
        The recommended method; None where no candidate has a finite value.
    """
    best, best_rho = None, -math.inf
    for method in candidate_methods() if candidates is None else candidates:
        rho = spearman_cal.get(method, np.nan)
        try:
            rho = float(rho)
        except (TypeError, ValueError):
            continue
        if math.isfinite(rho) and rho > best_rho:       # strict: a tie keeps the earlier candidate
            best, best_rho = method, rho
    return best


def calibration_spearman(regions: pd.DataFrame, score: str | None = None) -> dict:
    """Every sigma's Spearman with the scores on the stored calibration rows, per cell.

    Parameters
    ----------
    regions : pandas.DataFrame
        ``results/regions.parquet``: rows with ``role == "calibration"`` and a finite
        ``sigma`` are read (never a test row).
    score : str, optional
        Keep one score kind.

    Returns
    -------
    dict
        ``{(split, predictor, k): {method: spearman}}`` (NaN for fewer than two rows).
    """
    from egocp.conformal.intervals import spearman_rows

    if "role" not in regions:
        return {}
    keep = (regions["role"] == "calibration") & regions["sigma"].notna()
    if score is not None:
        keep &= regions["score"] == score
    out: dict = {}
    for (split, pred, k, method), g in regions[keep].groupby(["split", "predictor", "k", "method"], sort=False):
        rho = (float(spearman_rows(g["sigma"].to_numpy(float)[None, :], g["score_value"].to_numpy(float)[None, :])[0])
               if len(g) > 1 else float("nan"))
        out.setdefault((split, pred, int(k)), {})[method] = rho
    return out


def recommended_methods(table: pd.DataFrame, score: str | None = None) -> pd.DataFrame:
    """The rule per cell.

    Parameters
    ----------
    table : pandas.DataFrame
        Either a sigma-rank table (:func:`egocp.study.uncertainty.sigma_rank_table`: its
        ``spearman_cal`` column, computed on the calibration rows) or the stored regions
        (a ``role`` column: their calibration rows, :func:`calibration_spearman`).
    score : str, optional
        With regions: the score kind of the cells.

    Returns
    -------
    pandas.DataFrame
        ``split, predictor, k, method, spearman_cal``: one row per cell with a recommended
        method (cells without a finite candidate are left out).
    """
    if "role" in table:
        cells = calibration_spearman(table, score)
    else:
        cells = {}
        for (split, pred, k), g in table.groupby(["split", "predictor", "k"], sort=False):
            cells[(split, pred, int(k))] = dict(zip(g["method"], g["spearman_cal"]))
    rows = []
    for (split, pred, k), rhos in cells.items():
        method = recommended_method(rhos)
        if method is not None:
            rows.append({"split": split, "predictor": pred, "k": int(k), "method": method,
                         "spearman_cal": float(rhos[method])})
    return pd.DataFrame(rows, columns=["split", "predictor", "k", "method", "spearman_cal"])
