"""Does sigma transfer across participants? The adaptive section's targets, checked per cell.

The targets (egocp issue 12, on the default synthetic data, const-vel, both splits, every k):

* the recommended causal method (the one calibration-only rule of
  :mod:`egocp.study.methods.choice`, :func:`~egocp.study.methods.recommended_method`: among the
  registry's causal sigmas, the one whose sigma ranks the *calibration* frames' scores best;
  the same pick as the headline's) covers at least :data:`OVERALL` of the test frames, at
  least :data:`QUARTILE_LOW` and at most :data:`QUARTILE_HIGH` in every calibration-edged
  quartile of the true camera displacement, with a mean region radius at most
  :data:`RADIUS_RATIO` times standard CP's;
* each Mondrian method (on the Bridge's sigma, on displacement) covers at least
  :data:`QUARTILE_LOW` in every calibration-edged displacement quartile.

Every method is judged on the same strata: the quartiles of the displacement
``||c_i - c_{i-1}||`` (known at the anchor) with edges from the calibration frames, fixed
before any test outcome (a value on an edge in the lower quartile).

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
           "QUARTILE_HIGH", "RADIUS_RATIO", "MONDRIAN_METHODS"]

OVERALL = 0.88
QUARTILE_LOW = 0.85
QUARTILE_HIGH = 0.97
RADIUS_RATIO = 0.85


#: The Mondrian methods, whose target is every quartile's coverage.
MONDRIAN_METHODS = ("mondrian", "mondrian-displacement")


def _quartiles(covered: np.ndarray, displacement: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Coverage per calibration-edged displacement quartile (a value on an edge in the lower one)."""
    q = np.searchsorted(edges, displacement, side="left")
    return np.array([covered[q == i].mean() if (q == i).any() else np.nan for i in range(4)])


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
        the true camera displacement, edges from the split's calibration frames),
        ``q_min``, ``q_max``, ``radius_ratio`` (mean radius over standard CP's, finite regions
        only), ``std_coverage`` (standard CP's on the same frames), ``shortfall`` (the summed
        amounts by which the method misses its targets; 0 where it meets them all),
        ``coverage_shortfall`` (the same without the radius target), ``meets`` (bool),
        ``spearman_cal`` (the sigma's rank on the calibration rows) and ``recommended`` (the
        rule's pick of the cell, :func:`egocp.study.methods.recommended_method`).
    """
    from egocp.study.tables.adaptive import adaptive_regions, available_methods

    if methods is None:
        have = available_methods(models if not isinstance(models, dict) else models.get(predictor, models))
        methods = ("std-cp", *[m for m in MONDRIAN_METHODS if m in have],
                   *[m for m in method_names(causal=True) if m in have])
    methods = tuple(dict.fromkeys(("std-cp", *methods)))
    parts = []
    for split, (cal, tests) in splits.items():
        for k in ks:
            reg = adaptive_regions(participants, predictions, models, (cal, tests), predictor, int(k), methods=methods,
                                   alpha=alpha, anchors=anchors, score=score, backbone=backbone, calibration=True)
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
    from egocp.study.headline import quartile_edges
    from egocp.study.methods import calibration_spearman, recommended_method

    if "role" not in regions:
        raise ValueError("transfer_table: the regions need their calibration rows (a role column): the quartile "
                         "edges and the recommended method come from them")
    keep = (regions["predictor"] == predictor) & (regions["score"] == score)
    cal_rows = regions[keep & (regions["role"] == "calibration")]
    cal_rho = {(split, k): rhos for (split, _, k), rhos in calibration_spearman(cal_rows).items()}
    rows_all = regions[keep & (regions["role"] == "test")]
    if methods is None:
        have = set(rows_all["method"])
        methods = ("std-cp", *[m for m in MONDRIAN_METHODS if m in have],
                   *[m for m in method_names(causal=True) if m in have])
    methods = tuple(dict.fromkeys(("std-cp", *methods)))
    rows = []
    for (split, k), reg in rows_all.groupby(["split", "k"], sort=False):
        by_method = dict(tuple(reg.groupby("method", sort=False)))
        std = by_method.get("std-cp", reg.iloc[:0])
        std_radius = float(np.mean(std.radius[np.isfinite(std.radius)])) if len(std) else np.nan
        std_cal = cal_rows[(cal_rows["split"] == split) & (cal_rows["k"] == k) & (cal_rows["method"] == "std-cp")]
        if std_cal.empty:
            continue
        edges = quartile_edges(std_cal["displacement"])
        rhos = cal_rho.get((split, int(k)), {})
        pick = recommended_method(rhos) or ""
        for method in methods:
            if method not in by_method:
                continue
            g = by_method[method]
            covered = g.covered.to_numpy(bool)
            q = _quartiles(covered, g["displacement"].to_numpy(float), edges)
            finite = np.isfinite(g.radius.to_numpy(float))
            ratio = float(np.mean(g.radius[finite]) / std_radius) if finite.any() and std_radius > 0 else np.nan
            row = {"split": split, "k": int(k), "method": method, "coverage": float(covered.mean()),
                   **{f"q{i + 1}": float(v) for i, v in enumerate(q)}, "q_min": float(np.nanmin(q)),
                   "q_max": float(np.nanmax(q)), "radius_ratio": ratio,
                   "std_coverage": float(std.covered.to_numpy(bool).mean())}
            row["spearman_cal"] = rhos.get(method, np.nan)
            row["recommended"] = pick
            row["shortfall"] = _shortfall(row)
            row["coverage_shortfall"] = _shortfall({**row, "radius_ratio": 0.0})
            row["meets"] = row["shortfall"] == 0.0
            rows.append(row)
    return pd.DataFrame(rows)


def _shortfall(row: dict) -> float:
    if row["method"] in MONDRIAN_METHODS:
        return max(0.0, QUARTILE_LOW - row["q_min"])
    if row["method"] not in method_names(causal=True):
        return 0.0
    ratio = row["radius_ratio"] if np.isfinite(row["radius_ratio"]) else np.inf
    return float(max(0.0, OVERALL - row["coverage"]) + max(0.0, QUARTILE_LOW - row["q_min"])
                 + max(0.0, row["q_max"] - QUARTILE_HIGH) + max(0.0, ratio - RADIUS_RATIO))


def best_causal(checks: pd.DataFrame) -> pd.DataFrame:
    """Per (split, k), the row of the recommended causal method: the one the calibration-only
    rule picked (``recommended``, :func:`egocp.study.methods.recommended_method` on the
    calibration rows' ``spearman_cal``; never a test outcome). Cells where the rule picked none
    (no candidate with calibration rows) have no row."""
    if "recommended" not in checks:
        from egocp.study.methods import recommended_method

        picks = {key: recommended_method(dict(zip(g["method"], g["spearman_cal"])))
                 for key, g in checks.groupby(["split", "k"], sort=False)} if "spearman_cal" in checks else {}
        checks = checks.assign(recommended=[picks.get((s, k)) or "" for s, k in zip(checks["split"], checks["k"])])
    chosen = checks[checks["method"] == checks["recommended"]]
    return chosen.groupby(["split", "k"], sort=False).head(1).reset_index(drop=True)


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
    """Markdown lines: which targets the recommended causal method and the Mondrian methods met, by how much the
    others were missed, and why where the numbers say (standard CP's own coverage)."""
    best = best_causal(checks)
    lines = []
    met = int(best.meets.sum())
    lines.append(f"- **Transfer targets (the recommended causal method per split and horizon, picked by its sigma's "
                 f"rank on the calibration frames, as in the headline: "
                 + ", ".join(f"{r.split} k = {r.k} {r.method}" for r in best.itertuples())
                 + f"):** met in {met} of {len(best)} "
                 f"cells (coverage >= {OVERALL}, every calibration-edged displacement quartile in "
                 f"[{QUARTILE_LOW}, {QUARTILE_HIGH}], mean radius <= {RADIUS_RATIO}x standard CP's).")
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
    for name, what in (("mondrian", "Mondrian CP on the Bridge's sigma"), ("mondrian-displacement",
                                                                           "Mondrian CP on displacement")):
        mond = checks[checks.method == name]
        if not len(mond):
            continue
        ok = int(mond.meets.sum())
        worst = mond.loc[mond.q_min.idxmin()]
        lines.append(f"- **{what}:** every calibration-edged displacement quartile >= {QUARTILE_LOW} in {ok} of "
                     f"{len(mond)} cells"
                     + ("" if ok == len(mond) else f"; its worst quartile is {worst.q_min:.3f} ({worst.split}, "
                                                   f"k = {worst.k}): its per-quartile guarantee needs calibration "
                                                   f"and test frames to be exchangeable, which two participants are not")
                     + ".")
    return lines
