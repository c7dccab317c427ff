"""The site's headline: three methods on the calibration-edged displacement quartiles.

Difficulty is the true camera step ``||c_i - c_{i-1}||`` of each test frame, cut into
quartiles at the **calibration** frames' quartiles of it (edges known before any test
outcome, so a quartile may hold more or fewer than a quarter of the test frames). Three
methods are shown on the same test frames of every cell (split, k) that has their rows:

* standard CP (``std-cp``, role :data:`ROLES` ``"one threshold"``);
* the study's recommended causal sigma (role ``"recommended causal sigma"``), picked per cell
  by the one calibration-only rule of :mod:`egocp.study.methods.choice`
  (:func:`~egocp.study.methods.recommended_method`);
* Mondrian CP on the calibration-edged displacement quartiles (``mondrian-displacement``,
  role ``"Mondrian on displacement"``).

The three are shown **across participants** (``calibration`` :data:`ACROSS`: the split's
calibration participant calibrates, as the stored regions did) and **within participants**
(:data:`WITHIN`: each test participant's first half in time calibrates and its k-frame-guarded
second half tests, one threshold per participant; the rule's pick read on the first halves).
Each gets all four quartiles, its overall coverage and its mean region radius (score units,
degrees of rotation at an exact centre, and scene units of translation at an exact rotation,
as the regions store them). The coverage intervals resample calibration and test together and
recompute the threshold in every replicate (:func:`egocp.study.uncertainty.recalibrated_cell`;
Mondrian CP with its bins refitted with the edges, ``mondrian_strata``), all three methods of a
cell on the same blocks and seed. A method whose stored regions that recalibration does not
reproduce (its threshold is not split CP on the stored scores: conditional calibration) keeps
the test-resampled interval of :func:`egocp.study.uncertainty.cell_resamples` and says so in
``interval``. A group-by over ``results/regions.parquet``, stored as
``results/adaptive_headline.csv``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["HEADLINE_COLUMNS", "ROLES", "MONDRIAN", "ACROSS", "WITHIN", "headline_table", "quartile_edges"]

#: Columns of :func:`headline_table`.
HEADLINE_COLUMNS = ("split", "calibration", "predictor", "k", "method", "role", "quartile", "lower_edge", "n", "coverage",
                    "coverage_lo", "coverage_hi", "block_frames", "n_test", "overall", "overall_lo", "overall_hi",
                    "radius", "radius_deg", "radius_trans", "overall_radius", "overall_radius_deg",
                    "overall_radius_trans", "spearman_cal", "interval", "block")

#: The ``calibration`` of a row: the split's calibration participant, or each test participant's own first half.
ACROSS, WITHIN = "across participants", "within participants"

#: The Mondrian method of the headline.
MONDRIAN = "mondrian-displacement"

#: ``{role: what it is}`` of the headline's three methods, in display order.
ROLES = {"one threshold": "standard CP (std-cp)",
         "recommended causal sigma": "the causal sigma the calibration-only rule picks",
         "Mondrian on displacement": "Mondrian CP on calibration-edged displacement quartiles"}

_RECALIBRATED = "calibration and test resampled"
_TEST_ONLY = "test resampled, calibration fixed"


def quartile_edges(values) -> np.ndarray:
    """The three inner quartile edges of ``values`` (shape (3,)): the 25th, 50th and 75th
    percentiles of its finite values (:func:`egocp.conformal.strata.calibration_edges`)."""
    from egocp.conformal.strata import calibration_edges

    return calibration_edges(values, 4)


def _finite_mean(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _sigma(rows: pd.DataFrame):
    s = rows["sigma"].to_numpy(float)
    return None if np.isnan(s).all() else s


def headline_table(regions: pd.DataFrame, sigma_ranks: pd.DataFrame | None = None, predictor: str = "const-vel",
                   score: str = "geodesic", baseline: str = "std-cp", alpha: float | None = None,
                   n_resamples: int | None = None, seed: int = 0, within: bool = True) -> pd.DataFrame:
    """Coverage per calibration-edged displacement quartile and overall, with the mean radius,
    of standard CP, the recommended causal sigma and Mondrian CP on displacement.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (:func:`egocp.study.tables.adaptive.adaptive_study`): each method's
        calibration rows (``score_value``, ``sigma``, ``displacement``) and test rows (the same,
        ``covered``, ``radius``, ``radius_deg``, ``radius_trans``), in time order within each video.
    sigma_ranks : pandas.DataFrame, optional
        :func:`egocp.study.uncertainty.sigma_rank_table`; its ``spearman_cal`` (calibration
        rows) feeds the rule. Default: the same Spearmans from the regions' calibration rows.
    predictor, score : str
        The cells shown.
    baseline : str
        The one-threshold method.
    alpha : float, optional
        Miscoverage of the regions (default :data:`egocp.study.protocol.ALPHA`).
    n_resamples : int, optional
        Default :data:`egocp.study.uncertainty.RESAMPLES`.
    seed : int
    within : bool
        Also the rows within participants (``calibration`` :data:`WITHIN`): each test
        participant's first half calibrates the three methods (one threshold per participant),
        its guarded second half tests, the rule's pick read on the first halves.

    Returns
    -------
    pandas.DataFrame
        :data:`HEADLINE_COLUMNS`, four rows (``quartile`` 1-4) per (split, calibration, k,
        method): ``calibration`` :data:`ACROSS` (the split's calibration participant) or
        :data:`WITHIN`;
        ``role`` (:data:`ROLES`), ``lower_edge`` the quartile's lower displacement edge (scene
        units; 0 for the first), ``n`` test frames in it, ``coverage`` with its 95% interval,
        ``radius``/``radius_deg``/``radius_trans`` the mean finite radius of its frames (score
        units / degrees / scene units); per method, repeated on its four rows: ``n_test``,
        ``overall`` coverage with ``overall_lo``/``overall_hi``, ``overall_radius*``,
        ``spearman_cal`` (the recommended method's calibration Spearman; NaN for the others),
        ``interval`` (what the interval resamples), ``block`` (rows per block; NaN where whole
        videos were resampled) and ``block_frames`` (that block in video frames).
    """
    from egocp.study.methods import recommended_methods
    from egocp.study.protocol import ALPHA
    from egocp.study.uncertainty import RESAMPLES

    alpha = ALPHA if alpha is None else float(alpha)
    n_resamples = RESAMPLES if n_resamples is None else int(n_resamples)
    keep = (regions["predictor"] == predictor) & (regions["score"] == score)
    rows = regions[keep]
    picks = recommended_methods(rows if sigma_ranks is None else sigma_ranks[sigma_ranks["predictor"] == predictor],
                                score)
    pick = {(r.split, int(r.k)): (r.method, r.spearman_cal) for r in picks.itertuples()}
    out = []
    for (split, k), cell in rows.groupby(["split", "k"], sort=False):
        parts = {(m, role): g for (m, role), g in cell.groupby(["method", "role"], sort=False)}
        if (split, int(k)) in pick:
            chosen, rho = pick[(split, int(k))]
            trio = _trio(baseline, chosen, parts, need_calibration=True)
            block = None
            for method, role in trio:
                cal, test = parts[(method, "calibration")], parts[(method, "test")]
                base = {"split": split, "calibration": ACROSS, "predictor": predictor, "k": int(k), "method": method,
                        "role": role, "spearman_cal": float(rho) if method == chosen else float("nan")}
                got, block = _method_rows(base, cal, test, test["covered"].to_numpy(bool), test["radius"],
                                          test["radius_deg"], test["radius_trans"], alpha, block, n_resamples, seed,
                                          mondrian=method == MONDRIAN)
                out += got
        if within:
            out += _within_rows(split, predictor, int(k), parts, baseline, alpha, n_resamples, seed)
    return pd.DataFrame(out, columns=list(HEADLINE_COLUMNS))


def _trio(baseline: str, chosen: str, parts: dict, need_calibration: bool) -> list:
    """``[(method, role)]`` of the three methods that have rows in a cell (standard CP first, or none)."""
    trio = [(baseline, "one threshold"), (chosen, "recommended causal sigma"), (MONDRIAN, "Mondrian on displacement")]
    trio = [(m, role) for m, role in trio
            if (m, "test") in parts and (not need_calibration or (m, "calibration") in parts)]
    return trio if trio and trio[0][0] == baseline else []


def _method_rows(base: dict, cal: pd.DataFrame, test: pd.DataFrame, covered: np.ndarray, radius, radius_deg,
                 radius_trans, alpha: float, block, n_resamples: int, seed: int, mondrian: bool = False,
                 cal_bins=None, test_bins=None) -> tuple[list, int]:
    """The four quartile rows of one method on one cell, and the block the next method reuses."""
    from egocp.study.uncertainty import block_rows, cell_resamples, interval_of, recalibrated_cell

    d_test = test["displacement"].to_numpy(float)
    common = dict(cal_difficulty=cal["displacement"].to_numpy(float), test_difficulty=d_test,
                  cal_videos=cal["video"].to_numpy(), test_videos=test["video"].to_numpy(), block=block, seed=seed)
    cal_s, test_s = cal["score_value"].to_numpy(float), test["score_value"].to_numpy(float)
    try:
        res = recalibrated_cell(cal_s, test_s, alpha, cal_sigma=_sigma(cal), test_sigma=_sigma(test),
                                mondrian_strata=mondrian and cal_bins is None, cal_bins=cal_bins, test_bins=test_bins,
                                n_resamples=n_resamples, **common)
        estimate = res.overall.estimate
    except ValueError:                  # a sigma that is not a normalized-CP scale (zero somewhere)
        res, estimate = recalibrated_cell(cal_s, test_s, alpha, n_resamples=2, **common), np.nan
    if block is None:
        block = res.cal.block if res.cal.block is not None else res.test.block
        block = 1 if block is None else block
    quartile = 1 + np.searchsorted(res.edges, d_test, side="left")
    if abs(estimate - covered.mean()) < 1e-9:
        overall = (res.overall.estimate, res.overall.lo, res.overall.hi)
        per_q = [(st.estimate, st.lo, st.hi) for st in res.strata]
        how = _RECALIBRATED + f" ({res.cal.scheme} / {res.test.scheme})"
    else:                               # not split CP on the stored scores: the test frames resampled only
        idx, _ = cell_resamples(test["anchor"].to_numpy(), test["video"].to_numpy(), seed=seed)
        ci = covered[idx]
        overall = (float(covered.mean()), *interval_of(ci.mean(axis=1)))
        per_q = []
        for q in range(1, 5):
            inside = quartile == q
            qi = inside[idx]
            with np.errstate(invalid="ignore", divide="ignore"):
                reps = (ci & qi).sum(axis=1) / qi.sum(axis=1)
            per_q.append((float(covered[inside].mean()) if inside.any() else float("nan"), *interval_of(reps)))
        how = _TEST_ONLY
    used = res.cal.block if res.cal.block is not None else res.test.block
    frames = (np.nan if used is None else
              float(used) * 100.0 / block_rows(test["anchor"].to_numpy(), test["video"].to_numpy(), 100))
    radius, radius_deg, radius_trans = (np.asarray(v, dtype=float) for v in (radius, radius_deg, radius_trans))
    facts = {**base, "block_frames": frames, "n_test": int(len(test)), "overall": float(overall[0]),
             "overall_lo": float(overall[1]), "overall_hi": float(overall[2]),
             "overall_radius": _finite_mean(radius), "overall_radius_deg": _finite_mean(radius_deg),
             "overall_radius_trans": _finite_mean(radius_trans), "interval": how,
             "block": float("nan") if used is None else int(used)}
    out = []
    for q in range(1, 5):
        inside = (quartile == q) & np.isfinite(d_test)
        est, lo, hi = per_q[q - 1]
        out.append({**facts, "quartile": q, "lower_edge": 0.0 if q == 1 else float(res.edges[q - 2]),
                    "n": int(inside.sum()), "coverage": float(est), "coverage_lo": float(lo), "coverage_hi": float(hi),
                    "radius": _finite_mean(radius[inside]), "radius_deg": _finite_mean(radius_deg[inside]),
                    "radius_trans": _finite_mean(radius_trans[inside])})
    return out, block


def _within_rows(split: str, predictor: str, k: int, parts: dict, baseline: str, alpha: float, n_resamples: int,
                 seed: int) -> list:
    """The same three methods calibrated within each test participant: its first half (in time)
    calibrates, its guarded second half tests (:func:`egocp.study.methods.first_halves`), one
    threshold per participant (Mondrian CP over participants; for the displacement Mondrian,
    over participant and quartile of its own first half's displacement), the rule's pick read
    on the first halves. Rows of ``split`` with ``calibration`` :data:`WITHIN`."""
    from egocp.conformal import SplitCP, assign_bins, fit_bin_edges, region_size
    from egocp.study.methods import calibration_spearman, candidate_methods, first_halves, recommended_method

    tests = {m: g for (m, role), g in parts.items() if role == "test"}
    if baseline not in tests:
        return []
    halves = {m: first_halves(g.reset_index(drop=True), k) for m, g in tests.items()}
    firsts = [tests[m].iloc[halves[m][0]].assign(role="calibration") for m in candidate_methods() if m in tests]
    rhos = calibration_spearman(pd.concat(firsts, ignore_index=True)) if firsts else {}
    chosen = recommended_method(next(iter(rhos.values()), {}))
    if chosen is None:
        return []
    out, block = [], None
    for method, role in _trio(baseline, chosen, parts, need_calibration=False):
        g = tests[method].reset_index(drop=True)
        first, second = halves[method]
        cal, test = g.iloc[first], g.iloc[second]
        if cal.empty or test.empty:
            continue
        cal_lab, test_lab = cal["participant"].astype(str).to_numpy(), test["participant"].astype(str).to_numpy()
        if method == MONDRIAN:
            cal_q, test_q = np.zeros(len(cal), int), np.zeros(len(test), int)
            for pid in np.unique(cal_lab):
                edges = fit_bin_edges(cal["displacement"].to_numpy(float)[cal_lab == pid], 4)
                cal_q[cal_lab == pid] = assign_bins(cal["displacement"].to_numpy(float)[cal_lab == pid], edges)
                test_q[test_lab == pid] = assign_bins(test["displacement"].to_numpy(float)[test_lab == pid], edges)
            cal_lab = np.char.add(np.char.add(cal_lab, "|"), cal_q.astype(str))
            test_lab = np.char.add(np.char.add(test_lab, "|"), test_q.astype(str))
            present = set(cal_lab)
            if not set(test_lab) <= present:
                continue                    # a quartile no first-half frame fills: no threshold for it
        sig_cal, sig_test = _sigma(cal), _sigma(test)
        cp = SplitCP(alpha).calibrate(cal["score_value"].to_numpy(float), sigma=sig_cal, bins=cal_lab)
        radius = np.asarray(cp.threshold(sigma=sig_test, bins=test_lab), dtype=float)
        size = region_size(radius, "geodesic", float(test["w_rot"].iloc[0]) if "w_rot" in test else 1.0, 1.0)
        covered = test["score_value"].to_numpy(float) <= radius
        rho = rhos[next(iter(rhos))].get(method, np.nan) if method == chosen else np.nan
        base = {"split": split, "calibration": WITHIN, "predictor": predictor, "k": int(k), "method": method,
                "role": role, "spearman_cal": float(rho)}
        got, block = _method_rows(base, cal, test, covered, radius, np.broadcast_to(size.rotation_deg, radius.shape),
                                  np.broadcast_to(size.translation, radius.shape), alpha, block, n_resamples, seed,
                                  cal_bins=cal_lab, test_bins=test_lab)
        out += got
    return out
