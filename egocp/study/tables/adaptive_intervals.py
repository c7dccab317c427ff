"""Table 3's coverage intervals with calibration and test resampled together, where the stored
rows can recalibrate a method.

A method's region is recomputable from the stored per-frame rows (``results/regions.parquet``)
where its threshold is one conformal quantile of calibration scores: standard CP (``sigma``
NaN), every normalized method (the quantile of ``score / sigma``, each frame's ``sigma`` as the
method gave it) and Mondrian CP (a quantile per calibration-edged quartile of the Bridge's
sigma, ``mondrian``, or of the camera displacement, ``mondrian-displacement``; the edges refitted
on every resampled calibration part). For those, :func:`cell_intervals` resamples each
cell's calibration and test rows together (:func:`egocp.conformal.resampled_methods.recalibrated_methods`:
whole videos where a part has at least eight, blocks otherwise; the block chosen on standard
CP's calibration rows of the cell and shared by every method on the same rows, so that the
difference from standard CP is paired) and recomputes the threshold and the displacement
quartiles' calibration edges in every replicate.

The others keep the interval that resamples the test frames with the calibration fixed, and
their ``interval_kind`` says why: their threshold is not one quantile of calibration scores
(:data:`NOT_RECALIBRATED`), they store no calibration rows, their sigma is not a scale (zero
somewhere), or split CP recomputed on their stored rows does not give their stored coverage
(a Mondrian quartile that no calibration frame filled, merged into the one below). Stage 1 runs
on a strided subset of the frames: its own coverage is recalibrated on those rows, its
difference from standard CP (calibrated on every frame) keeps the calibration-fixed interval.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["RECALIBRATED", "NOT_RECALIBRATED", "MONDRIAN_BINS", "INTERVAL_COLUMNS", "cell_intervals", "interval_caption"]

#: ``interval_kind`` of a row whose intervals resample calibration and test together.
RECALIBRATED = "recalibrated"

#: Methods whose threshold is not one conformal quantile of calibration scores, and why.
NOT_RECALIBRATED = {
    "conditional": "per-frame thresholds from a quantile regression of the calibration scores on features",
    "weighted": "per-frame thresholds from likelihood-ratio weights of the calibration scores",
    "oracle-calibration": "calibrated on each test participant's own first half (no calibration rows stored)",
}

#: Mondrian methods: the stored column whose calibration-edged quartiles are their bins.
MONDRIAN_BINS = {"mondrian": "bridge_sigma", "mondrian-displacement": "displacement"}

_QUARTILES = (1, 2, 3, 4)

#: The columns :func:`cell_intervals` gives every row (besides the replaced ``coverage_lo/hi``,
#: ``q4c_displacement`` with its interval and the paired ``vs_std_coverage``/``vs_std_q4c_displacement``).
INTERVAL_COLUMNS = (["interval_kind", "vs_std_interval_kind", "coverage_se", "coverage_fixed_lo", "coverage_fixed_hi",
                     "q4c_displacement_fixed_lo", "q4c_displacement_fixed_hi"]
                    + [f"q{q}c_displacement{e}" for q in _QUARTILES for e in ("", "_lo", "_hi", "_se")]
                    + ["vs_std_coverage_se", "vs_std_q4c_displacement_se", "block", "capped", "block_source",
                       "cal_scheme", "test_scheme"])


def _keys(rows: pd.DataFrame) -> bytes:
    return rows["video"].to_numpy().astype(str).tobytes() + rows["anchor"].to_numpy(np.int64).tobytes()


def _why_not(method: str, cal: pd.DataFrame, test: pd.DataFrame) -> str | None:
    """Why the stored rows cannot recalibrate ``method`` (None where they can)."""
    if method in NOT_RECALIBRATED:
        return NOT_RECALIBRATED[method]
    if not len(cal) or not len(test):
        return "no calibration rows stored" if not len(cal) else "no test rows"
    sig_c, sig_t = cal["sigma"].to_numpy(float), test["sigma"].to_numpy(float)
    if np.isnan(sig_c).all() != np.isnan(sig_t).all():
        return "a sigma on one part only"
    if not np.isnan(sig_c).all():
        both = np.r_[sig_c, sig_t]
        if not (np.isfinite(both) & (both > 0)).all():
            return "its sigma is not a positive scale on every frame"
    return None


def _quartile_estimates(cal: pd.DataFrame, test: pd.DataFrame) -> dict:
    """``q{1-4}c_displacement`` of the stored covered flags (quartile edges from the method's
    calibration rows; NaN without any), with no interval: a calibration-fixed row's
    quartiles below the top one."""
    from egocp.conformal.resampled import _strata_of
    from egocp.conformal.strata import calibration_edges

    out = {f"q{q}c_displacement": float("nan") for q in _QUARTILES[:-1]}   # Q4: the table's own
    d_cal = cal["displacement"].to_numpy(float)
    if not np.isfinite(d_cal).any() or not len(test):
        return out
    edges = calibration_edges(d_cal, 4)
    strata = _strata_of(test["displacement"].to_numpy(float)[None, :], edges[None, :])[0]
    covered = test["covered"].to_numpy(bool)
    for q in _QUARTILES[:-1]:
        if (strata == q).any():
            out[f"q{q}c_displacement"] = float(covered[strata == q].mean())
    return out


def _method_rows(method: str, cal: pd.DataFrame, test: pd.DataFrame):
    from egocp.conformal.resampled_methods import MethodRows

    sig_c, sig_t = cal["sigma"].to_numpy(float), test["sigma"].to_numpy(float)
    normalized = not np.isnan(sig_c).all()
    col = MONDRIAN_BINS.get(method)
    return MethodRows(cal["score_value"].to_numpy(float), test["score_value"].to_numpy(float),
                      sig_c if normalized else None, sig_t if normalized else None,
                      None if col is None else cal[col].to_numpy(float),
                      None if col is None else test[col].to_numpy(float),
                      merge_empty_bins=col is not None)   # as MondrianCP's predict merges them


def _recalibrated_columns(res, std, paired: bool) -> dict:
    from egocp.conformal.resampled import paired_difference
    from egocp.study.uncertainty import cell_interval_columns

    out = cell_interval_columns(res, {q: f"q{q}c_displacement" for q in _QUARTILES})
    out["interval_kind"] = RECALIBRATED
    if paired:
        for stat, stratum in (("coverage", None), ("q4c_displacement", 4)):
            d = paired_difference(res, std, stratum)
            out.update({f"vs_std_{stat}": d.estimate, f"vs_std_{stat}_lo": d.lo, f"vs_std_{stat}_hi": d.hi,
                        f"vs_std_{stat}_se": d.se})
        out["vs_std_interval_kind"] = RECALIBRATED
    return out


def cell_intervals(regions: pd.DataFrame, alpha: float, n_resamples: int | None = None, seed: int = 0) -> dict:
    """The recalibrated interval columns of every method of one cell.

    Parameters
    ----------
    regions : pandas.DataFrame
        One (split, predictor, k, score) cell's stored rows, every method, both roles
        (:func:`egocp.study.tables.adaptive.adaptive_study`'s ``regions``): ``method, role,
        video, anchor, score_value, sigma, displacement, bridge_sigma, covered``.
    alpha : float
    n_resamples : int, optional
        Default :data:`egocp.study.uncertainty.RESAMPLES`.
    seed : int

    Returns
    -------
    dict of str to dict
        Per method: ``interval_kind`` (:data:`RECALIBRATED` or ``"calibration fixed: <why>"``)
        and ``vs_std_interval_kind`` (the same for its paired differences from standard CP);
        where recalibrated, ``coverage_lo/hi/se``, ``q{1-4}c_displacement`` with
        ``_lo/_hi/_se`` (test coverage per quartile of the displacement, calibration edges
        refitted in every replicate), ``vs_std_coverage`` and ``vs_std_q4c_displacement`` with
        their paired ``_lo/_hi/_se``, ``block`` (rows), ``capped``, ``block_source``,
        ``cal_scheme``, ``test_scheme`` (:func:`egocp.study.uncertainty.cell_interval_columns`).
    """
    import warnings

    from egocp.conformal.resampled_methods import recalibrated_methods
    from egocp.study.uncertainty import LEVEL, RESAMPLES

    n_resamples = RESAMPLES if n_resamples is None else int(n_resamples)
    parts = {key: g for key, g in regions.groupby(["method", "role"], sort=False)}
    empty = regions.iloc[:0]
    methods = [str(m) for m in pd.unique(regions.loc[regions["role"] == "test", "method"].to_numpy(object))]
    out, batches = {}, {}
    for m in methods:
        cal, test = parts.get((m, "calibration"), empty), parts[(m, "test")]
        why = _why_not(m, cal, test)
        if why is not None:
            out[m] = {"interval_kind": f"calibration fixed: {why}", "vs_std_interval_kind": f"calibration fixed: {why}",
                      **_quartile_estimates(cal, test)}
            continue
        batches.setdefault((_keys(cal), _keys(test)), []).append(m)
    std_key = next((key for key, ms in batches.items() if "std-cp" in ms), None)
    for key, names in batches.items():
        cal = parts.get((names[0], "calibration"), empty)
        test = parts[(names[0], "test")]
        rows = {m: _method_rows(m, parts[(m, "calibration")], parts[(m, "test")]) for m in names}
        with warnings.catch_warnings():          # a part too small for its threshold: inf, in the table's notes
            warnings.simplefilter("ignore", UserWarning)
            res = recalibrated_methods(rows, alpha, cal_difficulty=cal["displacement"].to_numpy(float),
                                       test_difficulty=test["displacement"].to_numpy(float),
                                       block_from="std-cp" if "std-cp" in names else None,
                                       cal_groups=cal["video"].to_numpy(), test_groups=test["video"].to_numpy(),
                                       n_resamples=n_resamples, level=LEVEL, seed=seed)
        std = res.get("std-cp")
        for m in names:
            stored = float(parts[(m, "test")]["covered"].to_numpy(bool).mean())
            if not abs(res[m].estimate - stored) < 1e-9:
                why = (f"split CP recomputed on its stored rows covers {res[m].estimate:.4f}, "
                       f"not its stored {stored:.4f}")
                out[m] = {"interval_kind": f"calibration fixed: {why}",
                          "vs_std_interval_kind": f"calibration fixed: {why}",
                          **_quartile_estimates(parts[(m, "calibration")], parts[(m, "test")])}
                continue
            paired = key == std_key and std is not None and m in res
            out[m] = _recalibrated_columns(res[m], std, paired)
            if not paired:
                out[m]["vs_std_interval_kind"] = ("calibration fixed: other frames than standard CP's"
                                                  if std_key is not None else "calibration fixed: no standard CP")
    if "std-cp" in out and out["std-cp"]["interval_kind"] != RECALIBRATED:
        for m, cols in out.items():              # no recalibrated reference: no recalibrated difference
            if cols.get("vs_std_interval_kind") == RECALIBRATED:
                cols["vs_std_interval_kind"] = "calibration fixed: standard CP not recalibrated"
                for stat in ("coverage", "q4c_displacement"):
                    for e in ("", "_lo", "_hi", "_se"):
                        cols.pop(f"vs_std_{stat}{e}", None)
    return out


def interval_caption(table: pd.DataFrame, block_frames: int = 100, shown=("Cov.",), test_edged=()) -> str:
    """What the intervals of an adaptive table's rows are, for a caption: which methods' are
    recalibrated (with the blocks used) and which hold the calibration fixed, and why.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of :func:`egocp.study.tables.adaptive.adaptive_table` (with ``interval_kind``;
        a table without it holds the calibration fixed everywhere).
    block_frames : int
        Video frames per block of the calibration-fixed intervals.
    shown : sequence of str
        The names (column labels) of the coverages whose intervals follow ``interval_kind``.
    test_edged : sequence of str
        The names of statistics ranked on the test frames themselves (always calibration fixed).
    """
    fixed_text = (f"a block bootstrap of the test frames (blocks of {int(block_frames)} video frames within each "
                  "video), the calibration fixed")
    what = ", ".join(shown)
    if "interval_kind" not in table or not len(table):
        return f"Sub- and superscripts: 95% intervals of {fixed_text}."
    kind = table["interval_kind"].fillna("").astype(str)
    recal = table[kind == RECALIBRATED]
    fixed = table[(kind != RECALIBRATED) & (kind != "")]
    parts = []
    if len(recal):
        blocks = pd.to_numeric(recal["block"], errors="coerce").dropna()
        units = (recal[["cal_scheme", "test_scheme"]] == "units").any(axis=1).sum()
        capped = int((recal["capped"] == True).sum())   # noqa: E712 (NaN where the block was given)
        how = []
        if len(blocks):
            how.append(f"circular blocks of {int(blocks.min())}--{int(blocks.max())} rows chosen on the "
                       "calibration rows, standard CP's wherever a method shares its frames (the lag where the "
                       "autocorrelation of the leave-block-out misses falls below 0.05, at most a quarter of the "
                       f"shorter part; capped in {capped} of {len(recal)} rows)")
        if units:
            how.append("whole videos where a part holds at least 8")
        parts.append(f"{what} of {', '.join(dict.fromkeys(recal['method']))}: calibration and test resampled "
                     f"together ({'; '.join(how)}), the threshold and the calibration edges recomputed in every "
                     "replicate")
    if len(fixed):
        whys = "; ".join(f"{m}: {k.removeprefix('calibration fixed: ')}" for m, k in
                         dict(zip(fixed["method"], kind[fixed.index])).items())
        parts.append(f"{what} of the other methods ({whys}): {fixed_text}")
    if test_edged:
        parts.append(f"{', '.join(test_edged)} (quarters ranked on the test frames themselves): {fixed_text}")
    return "Sub- and superscripts: 95% intervals. " + ". ".join(parts) + "."
