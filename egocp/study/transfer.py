"""Does sigma transfer across participants? The adaptive section's targets, checked per cell.

The targets (egocp issue 12, on the default synthetic data, const-vel, both splits, every k):

* the best causal method (one of ``method_names(causal=True)`` of :mod:`egocp.study.methods`:
  no images, nothing from the future, no test score; chosen by how well its sigma ranks the *calibration* frames' scores, never by a
  test outcome) covers at least :data:`OVERALL` of the test frames, at least :data:`QUARTILE_LOW`
  and at most :data:`QUARTILE_HIGH` in every quartile of its own sigma, with a mean region
  radius at most :data:`RADIUS_RATIO` times standard CP's;
* Mondrian CP covers at least :data:`QUARTILE_LOW` in every quartile of the Bridge's sigma.

:func:`transfer_table` computes every method's numbers as a group-by over the stored per-frame
regions (``results/regions.parquet``; :func:`transfer_checks` computes those regions first,
:func:`egocp.study.tables.adaptive.adaptive_regions`) and :func:`transfer_sentences` says, from them,
which targets were met, by how much the others were missed, and the reason the numbers give.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.methods import method_names

__all__ = ["transfer_checks", "transfer_table", "best_causal", "transfer_sentences", "OVERALL", "QUARTILE_LOW",
           "QUARTILE_HIGH", "RADIUS_RATIO"]

OVERALL = 0.88
QUARTILE_LOW = 0.85
QUARTILE_HIGH = 0.97
RADIUS_RATIO = 0.85


def _quartiles(covered: np.ndarray, strata: np.ndarray) -> np.ndarray:
    from egocp.conformal import quantile_bins

    bins = quantile_bins(strata, 4)
    return np.array([covered[bins == q].mean() if (bins == q).any() else np.nan for q in range(4)])


def transfer_checks(participants: dict, predictions: dict, models, splits: dict, ks, anchors=None,
                    alpha: float = 0.1, predictor: str = "const-vel", methods=None, score: str = "geodesic",
                    backbone=None) -> pd.DataFrame:
    """Coverage, quartile coverage and region size of each method, per split and horizon.

    Parameters
    ----------
    participants, predictions, models, anchors, alpha
        As :func:`egocp.study.tables.adaptive.adaptive_regions`.
    splits : dict
        ``{name: (calibration participant, test participants)}``.
    ks : iterable of int
    predictor : str
    methods : iterable of str, optional
        Default: standard CP, Mondrian and the causal methods the models can run.
    score : str
        The score the regions bound.

    Returns
    -------
    pandas.DataFrame
        One row per (split, k, method): ``coverage``, ``q1``..``q4`` (coverage by quartile of
        the method's own sigma; of the Bridge's sigma for the methods without one: standard
        CP and both Mondrian methods),
        ``q_min``, ``q_max``, ``radius_ratio`` (mean radius over standard CP's, finite regions
        only), ``std_coverage`` (standard CP's on the same frames), ``shortfall`` (the summed
        amounts by which the method misses its targets; 0 where it meets them all),
        ``coverage_shortfall`` (the same without the radius target) and ``meets`` (bool).
    """
    from egocp.study.tables.adaptive import adaptive_regions, available_methods

    if methods is None:
        have = available_methods(models if not isinstance(models, dict) else models.get(predictor, models))
        methods = ("std-cp", "mondrian", *[m for m in method_names(causal=True) if m in have])
    methods = tuple(dict.fromkeys(("std-cp", *methods)))
    parts = []
    for split, (cal, tests) in splits.items():
        for k in ks:
            reg = adaptive_regions(participants, predictions, models, (cal, tests), predictor, int(k), methods=methods,
                                   alpha=alpha, anchors=anchors, score=score, backbone=backbone)
            parts.append(reg.assign(split=split, predictor=predictor, k=int(k)))
    return transfer_table(pd.concat(parts, ignore_index=True), predictor, score, methods)


def transfer_table(regions: pd.DataFrame, predictor: str = "const-vel", score: str = "geodesic",
                   methods=None) -> pd.DataFrame:
    """:func:`transfer_checks`' table as a group-by over stored regions.

    Parameters
    ----------
    regions : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_study`'s regions (``results/regions.parquet``):
        its test rows of ``predictor`` and ``score`` are used.
    predictor, score : str
    methods : iterable of str, optional
        Default: standard CP, Mondrian and the causal methods the regions hold.

    Returns
    -------
    pandas.DataFrame
        As :func:`transfer_checks` (rows per split and k in the regions' order, methods in
        ``methods``' order).
    """
    keep = (regions["predictor"] == predictor) & (regions["score"] == score)
    cal_rho = {}
    if "role" in regions:
        from egocp.conformal.intervals import spearman_rows

        cal = regions[keep & (regions["role"] == "calibration") & regions["sigma"].notna()]
        for (split, k, method), g in cal.groupby(["split", "k", "method"], sort=False):
            if len(g) > 1:
                cal_rho[(split, int(k), method)] = float(spearman_rows(g["sigma"].to_numpy(float)[None, :],
                                                                       g["score_value"].to_numpy(float)[None, :])[0])
        keep &= regions["role"] == "test"
    rows_all = regions[keep]
    if methods is None:
        have = set(rows_all["method"])
        methods = ("std-cp", "mondrian", *[m for m in method_names(causal=True) if m in have])
    methods = tuple(dict.fromkeys(("std-cp", *methods)))
    rows = []
    for (split, k), reg in rows_all.groupby(["split", "k"], sort=False):
        by_method = dict(tuple(reg.groupby("method", sort=False)))
        std = by_method.get("std-cp", reg.iloc[:0])
        std_radius = float(np.mean(std.radius[np.isfinite(std.radius)])) if len(std) else np.nan
        for method in methods:
            if method not in by_method:
                continue
            g = by_method[method]
            covered = g.covered.to_numpy(bool)
            # the methods without a sigma of their own (standard and Mondrian CP): the Bridge's
            strata = g.bridge_sigma if g.sigma.isna().all() else g.sigma
            q = _quartiles(covered, strata.to_numpy(float))
            finite = np.isfinite(g.radius.to_numpy(float))
            ratio = float(np.mean(g.radius[finite]) / std_radius) if finite.any() and std_radius > 0 else np.nan
            row = {"split": split, "k": int(k), "method": method, "coverage": float(covered.mean()),
                   **{f"q{i + 1}": float(v) for i, v in enumerate(q)}, "q_min": float(np.nanmin(q)),
                   "q_max": float(np.nanmax(q)), "radius_ratio": ratio,
                   "std_coverage": float(std.covered.to_numpy(bool).mean())}
            row["spearman_cal"] = cal_rho.get((split, int(k), method), np.nan)
            row["shortfall"] = _shortfall(row)
            row["coverage_shortfall"] = _shortfall({**row, "radius_ratio": 0.0})
            row["meets"] = row["shortfall"] == 0.0
            rows.append(row)
    return pd.DataFrame(rows)


def _shortfall(row: dict) -> float:
    if row["method"] == "mondrian":
        return max(0.0, QUARTILE_LOW - row["q_min"])
    if row["method"] not in method_names(causal=True):
        return 0.0
    ratio = row["radius_ratio"] if np.isfinite(row["radius_ratio"]) else np.inf
    return float(max(0.0, OVERALL - row["coverage"]) + max(0.0, QUARTILE_LOW - row["q_min"])
                 + max(0.0, row["q_max"] - QUARTILE_HIGH) + max(0.0, ratio - RADIUS_RATIO))


def best_causal(checks: pd.DataFrame) -> pd.DataFrame:
    """Per (split, k), the causal method chosen without looking at a test outcome: the one whose
    sigma ranks the calibration frames' scores best (``spearman_cal``, from the stored
    calibration rows). Where no method has that rank (checks computed without calibration
    rows), the old rule: the smallest coverage shortfall, then the smallest total shortfall
    on the test frames (which picks with hindsight; the sentences say so)."""
    causal = checks[checks.method.isin(method_names(causal=True))]
    if "spearman_cal" in causal and causal["spearman_cal"].notna().any():
        order = causal.assign(_rank=causal["spearman_cal"].fillna(-np.inf)).sort_values(
            ["split", "k", "_rank"], ascending=[True, True, False], kind="stable")
        return order.groupby(["split", "k"], sort=False).head(1).drop(columns="_rank").reset_index(drop=True)
    first = "coverage_shortfall" if "coverage_shortfall" in causal else "shortfall"
    order = causal.sort_values(["split", "k", first, "shortfall"], ascending=True)
    return order.groupby(["split", "k"], sort=False).head(1).reset_index(drop=True)


def _misses(r) -> list:
    out = []
    if r.coverage < OVERALL:
        out.append(f"coverage {r.coverage:.3f} ({OVERALL - r.coverage:.3f} short of {OVERALL})")
    if r.q_min < QUARTILE_LOW:
        out.append(f"lowest quartile {r.q_min:.3f} ({QUARTILE_LOW - r.q_min:.3f} short)")
    if r.q_max > QUARTILE_HIGH:
        out.append(f"highest quartile {r.q_max:.3f} ({r.q_max - QUARTILE_HIGH:.3f} over {QUARTILE_HIGH})")
    if not np.isfinite(r.radius_ratio) or r.radius_ratio > RADIUS_RATIO:
        out.append(f"mean radius {r.radius_ratio:.2f}x standard CP's (target {RADIUS_RATIO}x)")
    return out


def transfer_sentences(checks: pd.DataFrame, alpha: float = 0.1) -> list[str]:
    """Markdown lines: which targets the best causal method and Mondrian met, by how much the
    others were missed, and why where the numbers say (standard CP's own coverage)."""
    best = best_causal(checks)
    lines = []
    met = int(best.meets.sum())
    how = ("chosen by its sigma's rank on the calibration frames" if "spearman_cal" in best
           and best["spearman_cal"].notna().any() else "chosen on the test frames, with hindsight")
    lines.append(f"- **Transfer targets (best causal method per split and horizon, {how}):** met in {met} of {len(best)} "
                 f"cells (coverage >= {OVERALL}, every sigma quartile in [{QUARTILE_LOW}, {QUARTILE_HIGH}], mean "
                 f"radius <= {RADIUS_RATIO}x standard CP's).")
    for r in best.itertuples():
        if r.meets:
            continue
        why = ""
        if r.std_coverage < 1 - alpha - 0.02 and (not np.isfinite(r.radius_ratio) or r.radius_ratio > RADIUS_RATIO):
            why = (f"; standard CP itself covers only {r.std_coverage:.3f} here (the calibration participant's "
                   f"errors are smaller than the test participants'), so a region that covers must be larger than its")
        elif r.std_coverage > 1 - alpha + 0.03:
            why = (f"; standard CP over-covers here ({r.std_coverage:.3f}: the calibration participant's errors are "
                   f"larger), which sets a low bar for its radius but leaves sigma to undo the shift")
        lines.append(f"  - {r.split}, k = {r.k}, {r.method}: " + "; ".join(_misses(r)) + why + ".")
    mond = checks[checks.method == "mondrian"]
    if len(mond):
        ok = int(mond.meets.sum())
        worst = mond.loc[mond.q_min.idxmin()]
        lines.append(f"- **Mondrian CP:** every Bridge-sigma quartile >= {QUARTILE_LOW} in {ok} of {len(mond)} cells"
                     + ("" if ok == len(mond) else f"; its worst quartile is {worst.q_min:.3f} ({worst.split}, "
                                                   f"k = {worst.k}): its per-quartile guarantee needs calibration "
                                                   f"and test frames to be exchangeable, which two participants are not")
                     + ".")
    return lines
