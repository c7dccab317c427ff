"""The paper's Tables 1-3 as DataFrames and as LaTeX, with the captions that say what ran.

Table 1 (:func:`table1_frame`, :func:`table1_latex`): within-participant Q4 coverage by own
score; Table 2 (:func:`table2_frame`, :func:`table2_latex`): geodesic against chordal and
raw-vector scores; Table 3 (:func:`table3_frame`, :func:`table3_latex`, :func:`write_table3s`):
adaptive CP across participants. Coverages are fractions in [0, 1]; the LaTeX is written by
:func:`egocp.study.report.latex.latex_table`.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from egocp.study.labels import PREDICTOR_LABELS, SCORE_LABELS, predictor_label
from egocp.study.methods import method_names, method_tex
from egocp.study.report.latex import latex_table, with_interval

__all__ = ["interval_frame", "table1_frame", "table1_latex", "table2_frame", "table2_latex", "table3_frame",
           "table3_latex", "write_table3s", "region_text", "real_motion_frame",
           "real_motion_latex"]


def _participant_order(pids) -> list:
    def key(p):
        m = re.fullmatch(r"P(\d+)", str(p))
        return (0, int(m.group(1)), "") if m else (1, 0, str(p))
    return sorted(set(pids), key=key)


def _predictor_order(names) -> list:
    known = list(PREDICTOR_LABELS)
    seen = list(dict.fromkeys(names))
    return sorted(seen, key=lambda n: (known.index(n) if n in known else len(known), seen.index(n)))


def table1_frame(gap_df: pd.DataFrame, value: str = "q4_own") -> pd.DataFrame:
    """The paper's Table 1 as a DataFrame: participants (then ``Mean``) by (k, predictor).

    Parameters
    ----------
    gap_df : pandas.DataFrame
        :func:`egocp.study.tables.gap.gap_table` output (one row per participant, predictor, k).
    value : str
        The column shown (``q4_own``: Q4 coverage by own score, the paper's metric).

    Returns
    -------
    pandas.DataFrame
        Index ``participant`` (P01..P12 order, then ``Mean``: the mean over participants),
        columns a MultiIndex ``(k, predictor)``: one column per (predictor, k).
    """
    need = {"participant", "predictor", "k", value}
    missing = need - set(gap_df.columns)
    if missing:
        raise ValueError(f"gap_df: missing columns {sorted(missing)}")
    if gap_df.duplicated(["participant", "predictor", "k"]).any():
        raise ValueError("gap_df: more than one row per (participant, predictor, k)")
    wide = gap_df.pivot(index="participant", columns=["k", "predictor"], values=value)
    ks = sorted(gap_df.k.unique())
    preds = _predictor_order(gap_df.predictor)
    cols = pd.MultiIndex.from_tuples([(k, p) for k in ks for p in preds if (k, p) in wide.columns],
                                     names=["k", "predictor"])
    wide = wide.reindex(index=_participant_order(gap_df.participant), columns=cols)
    wide.loc["Mean"] = wide.mean(axis=0, skipna=True)
    wide.index.name = "participant"
    return wide


def interval_frame(gap_df: pd.DataFrame, value: str = "q4_own") -> pd.DataFrame:
    """:func:`table1_frame` of ``value`` with each cell's interval (``<value>_lo``,
    ``<value>_hi``) as :class:`~egocp.study.report.latex.Tex` cells; the ``Mean`` row's interval is the normal
    approximation from the cells' intervals (each half-width / 1.96 as a standard error, the
    participants' test frames resampled independently)."""
    mid = table1_frame(gap_df, value)
    lo, hi = table1_frame(gap_df, f"{value}_lo"), table1_frame(gap_df, f"{value}_hi")
    body = mid.index != "Mean"
    se = ((hi[body] - lo[body]) / (2 * 1.96)) ** 2
    n = mid[body].notna().sum(axis=0)
    half = 1.96 * np.sqrt(se.sum(axis=0, min_count=1)) / n.where(n > 0)
    lo.loc["Mean"], hi.loc["Mean"] = mid.loc["Mean"] - half, mid.loc["Mean"] + half
    out = mid.astype(object)
    for r in mid.index:
        for c in mid.columns:
            out.loc[r, c] = with_interval(mid.loc[r, c], lo.loc[r, c], hi.loc[r, c])
    return out


def _labels(df: pd.DataFrame) -> dict:
    """``{predictor: label}`` of a result table, from its ``backend`` column where it has one."""
    names = list(dict.fromkeys(df["predictor"]))
    if "backend" not in df.columns:
        return {n: predictor_label(n) for n in names}
    return {n: predictor_label(n, df.loc[df.predictor == n, "backend"].astype(str).unique()) for n in names}


def _backend_text(df: pd.DataFrame) -> str:
    if "backend" not in df.columns:
        return ""
    parts = []
    for name in _predictor_order(df.predictor):
        backends = sorted(df.loc[df.predictor == name, "backend"].astype(str).unique())
        parts.append(f"{PREDICTOR_LABELS.get(name, name)} = {', '.join(backends)}")
    return "Backends: " + "; ".join(parts) + "."


def _test_fallback_text(df: pd.DataFrame) -> str:
    """The caption sentence with each predictor's fallback rate over the test frames (from
    ``fallback_rate`` and ``n_test``; one row per evaluation, duplicates by score/method ignored)."""
    if not {"fallback_rate", "n_test", "predictor"} <= set(df.columns):
        return ""
    keys = [c for c in ("split", "predictor", "k") if c in df.columns]
    d = df.dropna(subset=["fallback_rate"]).drop_duplicates(keys)
    parts = []
    for name in _predictor_order(d.predictor):
        e = d[d.predictor == name]
        frac = float((e.fallback_rate * e.n_test).sum() / max(float(e.n_test.sum()), 1.0))
        if frac > 0:
            parts.append(f"{PREDICTOR_LABELS.get(name, name)} {100 * frac:.1f}%")
    return ("Test frames where the predictor fell back to const-vel: " + ", ".join(parts) + ".") if parts else ""


def _fallback_text(df: pd.DataFrame) -> str:
    if not {"n_fallback", "n_cal", "n_test"} <= set(df.columns):
        return ""
    parts = []
    for name in _predictor_order(df.predictor):
        d = df[df.predictor == name]
        total = d.n_cal + d.n_test + (d.n_guard if "n_guard" in d else 0)
        frac = d.n_fallback.sum() / max(int(total.sum()), 1)
        if frac > 0:
            parts.append(f"{PREDICTOR_LABELS.get(name, name)} {100 * frac:.1f}%")
    return ("Anchors where the predictor fell back to const-vel: " + ", ".join(parts) + ".") if parts else ""


def _vacuous(df: pd.DataFrame) -> pd.Series:
    """Rows whose threshold is infinite (their ``note`` says so): a coverage of 1 there is no result."""
    if "note" not in df.columns:
        return pd.Series(False, index=df.index)
    return df["note"].fillna("").astype(str).str.contains("infinite threshold")


def _without_vacuous(df: pd.DataFrame, metrics) -> tuple[pd.DataFrame, str]:
    """``df`` with the metrics of infinite-threshold rows set to NaN (printed "--"), and the
    caption sentence that says how many there are (empty when none)."""
    bad = _vacuous(df)
    if not bad.any():
        return df, ""
    out = df.copy()
    out.loc[bad, [m for m in metrics if m in out.columns]] = np.nan
    return out, (f"-- marks the {int(bad.sum())} of {len(df)} cells whose threshold is infinite (too few calibration "
                 f"anchors for alpha): their coverage of 1 would be vacuous.")


def region_text(df: pd.DataFrame, deg: str = "radius_deg", trans: str = "radius_trans",
                unit: str = "scene units") -> str:
    """The caption sentence that gives the regions' rotation and translation bounds.

    Parameters
    ----------
    df : pandas.DataFrame
        Result rows with a rotation bound column ``deg`` (degrees, 180 where rotation is
        unbounded) and a translation bound column ``trans``; rows with an infinite threshold
        (their note says so) are left out, as are NaN bounds.
    unit : str
        The translation bound's unit.

    Returns
    -------
    str
        Empty where ``df`` has no such columns or no finite bound.
    """
    if not {deg, trans} <= set(df.columns):
        return ""
    d = df[~_vacuous(df)]
    r, t = d[deg].to_numpy(float), d[trans].to_numpy(float)
    t = t[np.isfinite(t)]
    if not len(t):
        return ""
    trans_part = f"translation bound {t.min():.3g}--{t.max():.3g} {unit} at an exact rotation"
    r = r[np.isfinite(r)]
    if len(r) and np.all(r >= 180.0 - 1e-9):
        return (f"Regions: {trans_part}; the rotation bound is 180 deg (none) in every cell, since with the "
                f"paper's weights the score is in effect the centre distance.")
    if not len(r):
        return f"Regions: {trans_part}."
    unbounded = int((r >= 180.0 - 1e-9).sum())
    return (f"Regions: rotation bound {r.min():.3g}--{r.max():.3g} deg at an exact centre"
            + (f" (180, i.e. none, in {unbounded} of {len(r)} cells)" if unbounded else "") + f", {trans_part}.")


def table1_latex(gap_df: pd.DataFrame, path, caption: str | None = None, label: str = "tab:gap",
                 float_format: str = "%.3f", max_width: str | None = r"\linewidth") -> Path:
    """Write Table 1 (within-participant Q4 coverage by own score) as LaTeX.

    Rows are the participants and a Mean row; columns are (k, predictor) groups as in the
    paper. The caption is ``caption`` followed by the backends that ran (from the
    ``backend`` column), the calibration and test frame counts and the fallback rates.

    Parameters
    ----------
    gap_df : pandas.DataFrame
        :func:`egocp.study.tables.gap.gap_table` output.
    path : str or Path
    caption : str, optional
        Leading caption text; default a description of the table.
    label : str
    max_width : str or None
        Shrink the table to this width where it is wider (see :func:`~egocp.study.report.latex.latex_table`).
    """
    shown, vacuous = _without_vacuous(gap_df, ("q4_own", "coverage", "q4_displacement"))
    has_intervals = {"q4_own_lo", "q4_own_hi"} <= set(shown.columns)
    table = interval_frame(shown, "q4_own") if has_intervals else table1_frame(shown, "q4_own")
    labels = _labels(gap_df)
    table.columns = pd.MultiIndex.from_tuples(
        [(f"$k={k}$", labels.get(p, p)) for k, p in table.columns])
    table.index.name = "P"
    if caption is None:
        caption = (r"Within-participant Q4 coverage by own score (standard split CP, geodesic score, "
                   r"first half calibrates, second half tests).")
    n_part = int(gap_df.participant.nunique())
    counts = (f"{n_part} participants; per evaluation {int(gap_df.n_cal.min())}--{int(gap_df.n_cal.max())} "
              f"calibration and {int(gap_df.n_test.min())}--{int(gap_df.n_test.max())} test anchor frames "
              f"({int(gap_df.n_test.sum())} test frames over all {len(gap_df)} evaluations)."
              if {"n_cal", "n_test"} <= set(gap_df.columns) else "")
    spread = ""
    if has_intervals:
        block = int(gap_df["block_frames"].dropna().iloc[0]) if "block_frames" in gap_df else 100
        spread = (f"Sub- and superscripts: the 95% interval of a block bootstrap of the test frames (blocks of "
                  f"{block} video frames within each video, the calibration fixed); the Mean row's from the "
                  "cells' intervals (normal approximation).")
        if {"coverage_resplit_lo", "coverage_resplit_hi"} <= set(gap_df.columns) and gap_df.coverage_resplit_lo.notna().any():
            n = int(gap_df["n_resplits"].dropna().iloc[0]) if "n_resplits" in gap_df else 0
            spread += (f" Over {n} random halves made of whole {block}-frame blocks ($k$-frame guards at their "
                       f"boundaries) a cell's coverage spans {gap_df.coverage_resplit_lo.median():.2f}--"
                       f"{gap_df.coverage_resplit_hi.median():.2f} (the central 95%, median over cells): the "
                       "chronological split is one draw of these.")
    full = " ".join(t for t in (caption.strip(), spread, _backend_text(gap_df), counts, _fallback_text(gap_df),
                                vacuous, region_text(gap_df)) if t)
    return latex_table(table, path, full, label, float_format=float_format, midrules=[len(table) - 1],
                       max_width=max_width)


def table2_frame(summary_df: pd.DataFrame, metrics=("coverage", "q4_own", "overlap_with_geodesic")) -> pd.DataFrame:
    """Table 2 as a DataFrame: rows (predictor, score), columns (k, metric).

    Parameters
    ----------
    summary_df : pandas.DataFrame
        The first output of :func:`egocp.study.tables.scores.geo_vs_euclidean_table`.
    metrics : sequence of str
        Columns of ``summary_df`` shown for each k.
    """
    need = {"predictor", "k", "score", *metrics}
    missing = need - set(summary_df.columns)
    if missing:
        raise ValueError(f"summary_df: missing columns {sorted(missing)}")
    wide = summary_df.pivot(index=["predictor", "score"], columns="k", values=list(metrics))
    wide = wide.swaplevel(0, 1, axis=1)
    ks = sorted(summary_df.k.unique())
    wide = wide.reindex(columns=pd.MultiIndex.from_tuples([(k, m) for k in ks for m in metrics],
                                                          names=["k", "metric"]))
    scores = [s for s in SCORE_LABELS if s in set(summary_df.score)] + \
             [s for s in dict.fromkeys(summary_df.score) if s not in SCORE_LABELS]
    rows = [(p, s) for p in _predictor_order(summary_df.predictor) for s in scores if (p, s) in wide.index]
    return wide.reindex(index=pd.MultiIndex.from_tuples(rows, names=["predictor", "score"]))


_METRIC_LABELS = {"coverage": "Cov.", "q4_own": "Q4", "overlap_with_geodesic": "Overlap",
                  "radius_deg": "Rot.", "radius_trans": "Trans.",
                  "q4_displacement": "Q4 disp.", "q4_mean_displacement": "Q4 mean disp."}


def _renamed(frame: pd.DataFrame, metrics, end: str) -> pd.DataFrame:
    """``frame`` with each ``<metric><end>`` column in place of ``<metric>``."""
    return frame.drop(columns=list(metrics)).rename(columns={f"{m}{end}": m for m in metrics})


def table2_latex(summary_df: pd.DataFrame, path, caption: str | None = None, label: str = "tab:geo",
                 metrics=None, float_format: str = "%.3f",
                 max_width: str | None = r"\linewidth") -> Path:
    """Write Table 2 (geodesic against chordal and raw-vector scores) as LaTeX.

    Rows are (predictor, score); for each k the columns are overall test coverage, Q4
    coverage by the score's own top quartile, the overlap of that quartile with the
    geodesic one and, where the table has them, the region's rotation bound (degrees, at an
    exact centre) and translation bound (scene units, at an exact rotation), one decimal.
    Frame counts are appended to the caption; ``max_width`` shrinks the table to that width
    where it is wider (:func:`~egocp.study.report.latex.latex_table`).
    """
    if metrics is None:
        metrics = ("coverage", "q4_own", "overlap_with_geodesic") + tuple(
            m for m in ("radius_deg", "radius_trans") if m in summary_df.columns)
    shown, vacuous = _without_vacuous(summary_df, ("coverage", "q4_own", "q4_identity", "q4_displacement",
                                                   "radius_deg", "radius_trans"))
    table = table2_frame(shown, metrics).astype(object)
    with_ci = [m for m in metrics if {f"{m}_lo", f"{m}_hi"} <= set(shown.columns)]
    if with_ci:   # each number with its block-bootstrap interval
        lo = table2_frame(_renamed(shown, with_ci, "_lo"), metrics)
        hi = table2_frame(_renamed(shown, with_ci, "_hi"), metrics)
        for col in [c for c in table.columns if c[1] in with_ci]:
            table[col] = [with_interval(v, a, b) for v, a, b in zip(table[col], lo[col], hi[col])]
    for col in [c for c in table.columns if c[1] in ("radius_deg", "radius_trans")]:
        table[col] = [None if pd.isna(v) else f"{float(v):.1f}" for v in table[col]]
    table.columns = pd.MultiIndex.from_tuples(
        [(f"$k={k}$", _METRIC_LABELS.get(m, m)) for k, m in table.columns])
    table.index = pd.MultiIndex.from_tuples(
        [(_labels(summary_df).get(p, p), SCORE_LABELS.get(s, s)) for p, s in table.index], names=["Predictor", "Score"])
    if caption is None:
        caption = "Cross-participant standard split CP with geodesic, chordal and raw-vector scores."
    counts = ""
    if {"n_cal", "n_test"} <= set(summary_df.columns):
        counts = (f"Calibration {int(summary_df.n_cal.min())}--{int(summary_df.n_cal.max())} and test "
                  f"{int(summary_df.n_test.min())}--{int(summary_df.n_test.max())} anchor frames per horizon.")
    explain = ("Cov.: overall test coverage; Q4: coverage of the top quarter of test frames by the score's "
               "own value; Overlap: share of the geodesic top quarter that the score's top quarter contains.")
    if with_ci:
        blocks = (f" of {int(summary_df['block_frames'].dropna().iloc[0])} video frames"
                  if "block_frames" in summary_df and summary_df["block_frames"].notna().any() else "")
        explain += (" Sub- and superscripts: the 95% interval of a block bootstrap (blocks" + blocks
                    + " of the test frames within each video, the calibration fixed).")
    if "radius_deg" in metrics:
        explain += (" Rot., Trans.: the region's rotation bound (deg, at an exact centre; 180 is no bound) and "
                    "translation bound (scene units, at an exact rotation); the raw-vector score has no rotation "
                    "bound.")
    if "balanced" in set(summary_df.score):
        w = summary_df.loc[summary_df.score == "balanced", "w_rot"].dropna() if "w_rot" in summary_df else []
        explain += (r" Geodesic, balanced: the geodesic score with $w_R = \ell^2$, $\ell$ the ratio of the median "
                    "centre error to the median rotation angle on the calibration participant"
                    + (rf" ($\ell$ = {np.sqrt(w.min()):.3g}--{np.sqrt(w.max()):.3g} scene units per rad)" if len(w) else "")
                    + ".")
    full = " ".join(t for t in (caption.strip(), explain, _backend_text(summary_df), counts,
                                _test_fallback_text(summary_df), vacuous) if t)
    return latex_table(table, path, full, label, float_format=float_format, max_width=max_width)


_T3_METRICS = {"coverage": "Cov.", "q4_own": "Q4 own", "q4_sigma": r"Q4 $\sigma$"}


def _of_score(adaptive_df: pd.DataFrame, score: str) -> pd.DataFrame:
    """The rows of one score kind (tables written before the ``score`` column are geodesic)."""
    if "score" not in adaptive_df.columns:
        return adaptive_df
    return adaptive_df[adaptive_df.score == score]


def table3_frame(adaptive_df: pd.DataFrame, splits: dict, predictors, horizons, methods=None,
                 score: str = "geodesic") -> pd.DataFrame:
    """Table 3 as a frame: rows (split, predictor, method), columns (k, metric), of one score
    kind (``score``: the ``score`` column of :func:`egocp.study.tables.adaptive.adaptive_table`).

    Parameters
    ----------
    adaptive_df : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table` output.
    splits : dict
        ``{name: (calibration participant, test participants)}`` in row order.
    predictors, horizons, methods : sequence
        Which rows and columns, in order; ``methods`` default every registered method in
        table order (:func:`egocp.study.methods.method_names`).
    """
    methods = method_names() if methods is None else methods
    rows = _of_score(adaptive_df, score)
    rows = rows[rows.predictor.isin(list(predictors))]
    tex = rows.pivot_table(index=["split", "predictor", "method"], columns="k", values=list(_T3_METRICS),
                           sort=False, dropna=False)
    tex = tex.swaplevel(0, 1, axis=1)
    tex = tex.reindex(columns=pd.MultiIndex.from_tuples([(k, m) for k in horizons for m in _T3_METRICS]))
    return tex.reindex(index=pd.MultiIndex.from_tuples([(s, p, m) for s in splits for p in predictors
                                                        for m in methods]))


def table3_latex(adaptive_df: pd.DataFrame, path, caption: str, label: str, splits: dict, predictors, horizons,
                 methods=None, float_format: str = "%.3f", score: str = "geodesic") -> Path:
    """Write Table 3 (adaptive CP across participants) as LaTeX.

    The caption is ``caption`` followed by the anchor counts of each split (standard CP's
    calibration and test sizes) and the number of cells whose threshold was infinite, so
    that a coverage of 1 there reads as the vacuous region it is.

    Parameters
    ----------
    adaptive_df : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table` output.
    path : str or Path
    caption, label : str
    splits : dict
        ``{name: (calibration participant, test participants)}``.
    predictors, horizons, methods : sequence
        ``methods`` default every registered method in table order.
    score : str
        The score kind whose rows are shown (``"geodesic"`` or ``"balanced"``).
    """
    methods = method_names() if methods is None else list(methods)
    adaptive_df = _of_score(adaptive_df, score)
    shown, _ = _without_vacuous(adaptive_df, list(_T3_METRICS))
    tex = table3_frame(shown, splits, predictors, horizons, methods, score)
    has_intervals = all({f"{m}_lo", f"{m}_hi"} <= set(shown.columns) for m in _T3_METRICS)
    if has_intervals:   # each cell with its block-bootstrap interval
        ends = [table3_frame(shown.assign(**{m: shown[f"{m}_{end}"] for m in _T3_METRICS}), splits, predictors,
                             horizons, methods, score) for end in ("lo", "hi")]
        cells = tex.astype(object)
        for i in range(tex.shape[0]):
            for j in range(tex.shape[1]):
                cells.iat[i, j] = with_interval(tex.iat[i, j], ends[0].iat[i, j], ends[1].iat[i, j], float_format)
        tex = cells
    tex.columns = pd.MultiIndex.from_tuples([(f"$k={k}$", _T3_METRICS[m]) for k, m in tex.columns])
    labels, tex_names = _labels(adaptive_df), method_tex()
    tex.index = pd.MultiIndex.from_tuples([(f"cal {splits[s][0]}", labels.get(p, p), tex_names.get(m, m))
                                           for s, p, m in tex.index], names=["Split", "Predictor", "Method"])
    rows = adaptive_df[adaptive_df.predictor.isin(list(predictors))]
    std = rows[rows.method == "std-cp"]
    counts = "; ".join(
        f"cal {cal} (test {'+'.join(tests)}): {int(d.n_cal.min())}--{int(d.n_cal.max())} calibration and "
        f"{int(d.n_test.min())}--{int(d.n_test.max())} test anchors"
        for (cal, tests), d in ((splits[s], std[std.split == s]) for s in splits) if len(d))
    notes = rows["note"].fillna("").astype(str) if "note" in rows else pd.Series([], dtype=str)
    infinite = int(notes.str.contains("infinite threshold").sum())
    spread = ""
    if has_intervals:   # which rows' intervals resample the calibration too, and why the others do not
        from egocp.study.tables.adaptive_intervals import interval_caption

        frames = (int(shown["block_frames"].dropna().iloc[0])
                  if "block_frames" in shown and shown["block_frames"].notna().any() else 100)
        drawn = shown[shown.predictor.isin(list(predictors)) & shown.method.isin(methods)]
        spread = interval_caption(drawn, frames, shown=(_T3_METRICS["coverage"],),
                                  test_edged=[v for m, v in _T3_METRICS.items() if m != "coverage"])
    full = " ".join(t for t in (caption.strip(), spread, f"Anchors per horizon: {counts}." if counts else "",
                                _test_fallback_text(std),
                                (f"-- marks the {infinite} of {len(rows)} cells that have an infinite threshold (too "
                                 "few calibration scores): their coverage of 1 would be vacuous." if infinite else ""),
                                region_text(rows[rows.method.isin(list(methods))], "radius_deg_median",
                                            "radius_trans_median").replace("Regions:", "Median regions:"))
                    if t)
    groups = len(splits) * len(list(predictors))
    return latex_table(tex, path, full, label, float_format=float_format,
                       midrules=[len(methods) * g for g in range(1, groups)], max_width=r"\linewidth")


def write_table3s(adaptive: pd.DataFrame, balanced: pd.DataFrame, tables_dir, caption_of, splits: dict, horizons,
                  methods=None) -> list:
    """Write the LaTeX versions of Table 3: const-vel in the paper's layout
    (``table3_adaptive.tex``), every predictor (``table3_adaptive_all.tex``) and, where
    ``balanced`` has rows, const-vel with the balanced score (``table3_adaptive_balanced.tex``).

    Parameters
    ----------
    adaptive, balanced : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table` with the geodesic and the balanced score.
    tables_dir : Path
    caption_of : callable
        ``caption_of(predictors) -> str``, the caption of a table of those predictors
        (:func:`egocp.study.pages.adaptive_summary.table3_caption`).
    splits : dict
    horizons, methods : sequence
        ``methods`` default every registered method in table order.

    Returns
    -------
    list of Path
        The files written.
    """
    predictors = list(dict.fromkeys(adaptive.predictor))
    paper = ["const-vel"] if "const-vel" in predictors else predictors[:1]
    out = [table3_latex(adaptive, tables_dir / "table3_adaptive.tex", caption_of(paper), "tab:adaptive", splits,
                               paper, horizons, methods),
           table3_latex(adaptive, tables_dir / "table3_adaptive_all.tex", caption_of(predictors),
                               "tab:adaptive-all", splits, predictors, horizons, methods)]
    if len(balanced):
        lead = ("The same evaluation with the balanced geodesic score (rotation weighted so that a median rotation error "
                "counts as much as a median centre error on the calibration participant). ")
        out.append(table3_latex(balanced, tables_dir / "table3_adaptive_balanced.tex",
                                       lead + caption_of(["const-vel"]), "tab:adaptive-balanced", splits, ["const-vel"],
                                       horizons, methods, score="balanced"))
    return out


_RM_TASKS = {"forecast": "const-vel", "tracking": "tracking"}


def real_motion_frame(table: pd.DataFrame, k: int = 10) -> pd.DataFrame:
    """The real-motion table of the paper: one row per (sequence, task, method), k = ``k`` only.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/real_motion_coverage.csv`` (:data:`egocp.study.real_motion.COLUMNS`).
    k : int
        The forecasting horizon shown (the tracking rows have none).

    Returns
    -------
    pandas.DataFrame
        Index (Sequence, Task, Method); columns ``Cov.`` and ``Q4 disp.`` (each with its
        interval, :class:`~egocp.study.report.latex.Tex`), ``Rot.`` (deg) and ``Trans.`` (m): the
        mean radius, ``Block`` (rows, ``*`` where capped); a method with a note has ``--``.
    """
    from egocp.study.real_motion import METHOD_LABELS

    missing = {"sequence", "task", "k", "method", "quartile", "coverage", "lo", "hi", "radius_deg", "radius_m",
               "block", "capped"} - set(table.columns)
    if missing:
        raise ValueError(f"table: missing columns {sorted(missing)}")
    t = table.copy()
    t["quartile"] = t["quartile"].astype(str)
    keep = (t["task"] == "tracking") | (t["k"] == int(k))
    t = t[keep]
    overall, q4 = t[t["quartile"] == "all"], t[t["quartile"] == "4"].set_index(["sequence", "task", "k", "method"])
    rows, index = [], []
    for r in overall.itertuples(index=False):
        key = (r.sequence, r.task, r.k, r.method)
        top = q4.loc[key] if key in q4.index else None
        block = "--" if pd.isna(r.block) else f"{int(r.block)}{'*' if bool(r.capped) else ''}"
        rows.append({"Cov.": with_interval(r.coverage, r.lo, r.hi) if np.isfinite(r.coverage) else None,
                     "Q4 disp.": (with_interval(top.coverage, top.lo, top.hi)
                                  if top is not None and np.isfinite(top.coverage) else None),
                     "Rot.": None if not np.isfinite(r.radius_deg) else f"{r.radius_deg:.2f}",
                     "Trans.": None if not np.isfinite(r.radius_m) else f"{r.radius_m:.3f}", "Block": block})
        index.append((str(r.sequence).replace("_", " "),
                      f"{_RM_TASKS.get(r.task, r.task)}" + (f" $k={int(r.k)}$" if r.task == "forecast" else ""),
                      METHOD_LABELS.get(r.method, str(r.method))))
    return pd.DataFrame(rows, index=pd.MultiIndex.from_tuples(index, names=["Sequence", "Task", "Method"]))


def real_motion_latex(table: pd.DataFrame | None, path, k: int = 10, skipped: str | None = None,
                      label: str = "tab:real-motion") -> Path:
    """Write the real-motion table (:func:`real_motion_frame`) as LaTeX, or a one-row note where
    the run had no real trajectories (``skipped``: why), so that the paper always compiles."""
    if table is None or table.empty:
        frame = pd.DataFrame({"": [f"not computed: {skipped or 'no real trajectories'}"]})
        return latex_table(frame, path, "Adaptive CP on real camera motion.", label, column_format="l",
                           index=False)
    frame = real_motion_frame(table, k)
    caption = (f"Adaptive CP on real camera motion: const-vel forecasting at $k={int(k)}$ frames (30 frames/s; "
               "KITTI 00 at its 10 frames/s, a car as a non-head control) and the Quest 2 headset's own tracking "
               "against its OptiTrack ground truth (SE(3)-aligned on the calibration pairs). Each sequence in "
               "time order: the first quarter fits $\\sigma$, the second calibrates, the second half tests, no "
               "forecast reading frames of two parts. Cov.: test coverage; Q4 disp.: coverage of the test "
               "frames in the top calibration-edged quartile of the camera displacement known before the "
               "outcome; sub- and superscripts: 95% intervals of a bootstrap that resamples calibration and test "
               "blocks together and recomputes the threshold (Block: rows per block, chosen on the calibration "
               "part; * where capped at a quarter of the shorter part). Rot., Trans.: the mean region's rotation "
               "bound (deg; 180: no rotation bound) and translation bound (m). Mondrian (displacement): one threshold per calibration-edged "
               "displacement quartile. Every horizon: results/real_motion_coverage.csv.")
    return latex_table(frame, path, caption, label, max_width=r"\linewidth")
