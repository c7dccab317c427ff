"""Table 3's effect: one adaptive method against standard CP on calibration-edged displacement
quartiles, with intervals that resample calibration and test together.

The adaptive table's own intervals (:mod:`egocp.study.tables.adaptive`) hold each method's
calibration fixed, since most of its methods (online, weighted, conditional) cannot be
recalibrated from stored rows. Standard CP and every normalized method can: their threshold
is the conformal quantile of ``score / sigma`` over the calibration rows the regions store.
:func:`method_effect_table` recalibrates both in every bootstrap replicate
(:func:`egocp.study.uncertainty.recalibrated_cell`: the calibration participant's rows and
the test participants' rows resampled together, the displacement quartiles' edges refitted on
the resampled calibration rows), on the same resamples, so that the method's coverage minus
standard CP's has the paired interval and standard error the verdicts of
:mod:`egocp.study.findings` test. The quartiles are of the true camera displacement with
calibration edges (known before any test outcome), not of the own score, whose top quartile
of standard CP is fixed by its overall coverage (``(c - 0.75) / 0.25``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.protocol import ALPHA

__all__ = ["EFFECT_COLUMNS", "method_effect_table"]

#: Columns of :func:`method_effect_table`.
EFFECT_COLUMNS = ["split", "predictor", "k", "score", "method", "reference", "stratum", "n",
                  "coverage", "coverage_lo", "coverage_hi", "coverage_se",
                  "reference_coverage", "reference_coverage_lo", "reference_coverage_hi", "reference_coverage_se",
                  "difference", "difference_lo", "difference_hi", "difference_se",
                  "stored_coverage", "block", "capped", "block_source", "cal_scheme", "test_scheme"]

_STRATA = ("all", "Q1", "Q2", "Q3", "Q4")


def _sigma(rows: pd.DataFrame):
    s = rows["sigma"].to_numpy(float)
    return None if np.isnan(s).all() else s


def _keys(rows: pd.DataFrame) -> pd.MultiIndex:
    return pd.MultiIndex.from_arrays([rows["video"].to_numpy(), rows["anchor"].to_numpy()])


def method_effect_table(regions: pd.DataFrame, method: str = "bridge", reference: str = "std-cp",
                        alpha: float = ALPHA, score: str = "geodesic", n_resamples: int | None = None,
                        seed: int = 0) -> pd.DataFrame:
    """``method``'s coverage minus ``reference``'s per cell, overall and per calibration-edged
    displacement quartile, both recalibrated in every replicate on the same resamples.

    Parameters
    ----------
    regions : pandas.DataFrame
        ``results/regions.parquet`` (:func:`egocp.study.tables.adaptive.adaptive_study`): both
        methods' calibration rows (``score_value``, ``sigma``, ``displacement``) and test rows
        (the same and ``covered``), in time order within each video.
    method, reference : str
        Split-CP methods on ``score_value`` (standard where ``sigma`` is NaN, normalized
        otherwise); a cell where the two used other rows is left out.
    alpha : float
    score : str
        The score kind of the cells.
    n_resamples : int, optional
        Default :data:`egocp.study.uncertainty.RESAMPLES`.
    seed : int

    Returns
    -------
    pandas.DataFrame
        :data:`EFFECT_COLUMNS`, five rows per (split, predictor, k): ``stratum`` ``"all"`` and
        ``"Q1"``-``"Q4"`` (test frames per quartile of displacement, edges from the
        calibration rows); ``coverage`` (the method's) and ``reference_coverage`` with their
        95% intervals and bootstrap standard errors; ``difference`` (method minus reference)
        with the paired interval and standard error; ``stored_coverage`` the method's coverage
        of the stored ``covered`` flags (equal to ``coverage`` where the regions are split CP's,
        as they must be); ``block`` (rows per block, chosen on the method's calibration rows and
        used for both), ``capped``, ``block_source``, ``cal_scheme`` and ``test_scheme``
        (``"units"``: whole videos resampled; ``"blocks"``).
    """
    from egocp.conformal.resampled import paired_difference
    from egocp.study.uncertainty import RESAMPLES, cell_interval_columns, recalibrated_cell

    n_resamples = RESAMPLES if n_resamples is None else int(n_resamples)
    keep = regions[(regions["score"] == score) & regions["method"].isin([method, reference])]
    out = []
    for (split, pred, k), cell in keep.groupby(["split", "predictor", "k"], sort=False):
        parts = {(m, role): g for (m, role), g in cell.groupby(["method", "role"], sort=False)}
        need = [(m, role) for m in (method, reference) for role in ("calibration", "test")]
        if any(key not in parts or not len(parts[key]) for key in need):
            continue
        cal, test = parts[(method, "calibration")], parts[(method, "test")]
        ref_cal, ref_test = parts[(reference, "calibration")], parts[(reference, "test")]
        if not (_keys(cal).equals(_keys(ref_cal)) and _keys(test).equals(_keys(ref_test))):
            continue                                       # other rows (a strided subset): not paired
        d_cal, d_test = cal["displacement"].to_numpy(float), test["displacement"].to_numpy(float)
        common = dict(cal_difficulty=d_cal, test_difficulty=d_test, cal_videos=cal["video"].to_numpy(),
                      test_videos=test["video"].to_numpy(), n_resamples=n_resamples, seed=seed)
        own = recalibrated_cell(cal["score_value"].to_numpy(float), test["score_value"].to_numpy(float), alpha,
                                cal_sigma=_sigma(cal), test_sigma=_sigma(test), **common)
        block = own.cal.block if own.cal.block is not None else own.test.block
        ref = recalibrated_cell(ref_cal["score_value"].to_numpy(float), ref_test["score_value"].to_numpy(float),
                                alpha, cal_sigma=_sigma(ref_cal), test_sigma=_sigma(ref_test),
                                block=block if block is not None else 1, **common)
        facts = {c: v for c, v in cell_interval_columns(own).items()
                 if c in ("block", "capped", "block_source", "cal_scheme", "test_scheme")}
        covered = test["covered"].to_numpy(bool)
        strata = own.edges
        for i, name in enumerate(_STRATA):
            a = own.overall if i == 0 else own.strata[i - 1]
            b = ref.overall if i == 0 else ref.strata[i - 1]
            diff = paired_difference(own, ref, None if i == 0 else i)
            if i == 0:
                stored = float(covered.mean())
            else:
                q = 1 + np.searchsorted(strata, d_test, side="left")
                member = (q == i) & np.isfinite(d_test)
                stored = float(covered[member].mean()) if member.any() else float("nan")
            out.append({"split": split, "predictor": pred, "k": int(k), "score": score, "method": method,
                        "reference": reference, "stratum": name, "n": a.n,
                        "coverage": a.estimate, "coverage_lo": a.lo, "coverage_hi": a.hi, "coverage_se": a.se,
                        "reference_coverage": b.estimate, "reference_coverage_lo": b.lo,
                        "reference_coverage_hi": b.hi, "reference_coverage_se": b.se,
                        "difference": diff.estimate, "difference_lo": diff.lo, "difference_hi": diff.hi,
                        "difference_se": diff.se, "stored_coverage": stored, **facts})
    return pd.DataFrame(out, columns=EFFECT_COLUMNS)
