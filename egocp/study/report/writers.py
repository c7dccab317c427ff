"""Writers of the study's tables and figures: LaTeX (booktabs), CSV, PNG and PDF.

Every writer is atomic: the content goes to a temporary file in the destination folder,
which is then renamed over the destination (:func:`os.replace`), so an interrupted run
never leaves a half-written table that a later ``latexmk`` would pick up.

The LaTeX is written here rather than by :meth:`pandas.DataFrame.to_latex`, which needs
jinja2 (not a dependency of egocp) and does not escape math or emit ``\\cmidrule``
under grouped headers. The output needs ``\\usepackage{booktabs}`` (and ``adjustbox``
for tables written with ``max_width``, as the study's tables are: wide ones shrink to the
line width).

Text in cells, headers and captions is escaped (``\\ & % $ # _ { } ~ ^``) except inside
``$...$`` math, which is kept as written where the text has an even number of
unescaped dollar signs (``"$k=10$"`` stays math, ``"cost $5"`` becomes ``cost \\$5``).
"""

from __future__ import annotations

import math
import numbers
import re
from pathlib import Path

import numpy as np
import pandas as pd

from egocp._io import atomic_write, atomic_write_text
from egocp.study.labels import PREDICTOR_LABELS, SCORE_LABELS
from egocp.study.methods import method_names, method_tex

__all__ = ["latex_escape", "latex_table", "table1_frame", "table1_latex", "table2_frame", "table2_latex",
           "table3_frame", "table3_latex", "save_figure", "write_csv", "write_parquet", "write_text", "reported_vs_reproduced",
           "latex_macros", "write_table3s", "predictor_label", "PREDICTOR_LABELS", "SCORE_LABELS", "METHOD_TEX",
           "Tex", "with_interval", "interval_frame"]

_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
            "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}
_SPECIAL_RE = re.compile(r"[\\&%$#_{}~^]")
_DOLLAR_RE = re.compile(r"(?<!\\)\$")


def _escape_plain(text: str) -> str:
    return _SPECIAL_RE.sub(lambda m: _SPECIAL[m.group(0)], text)


def latex_escape(text) -> str:
    """Escape LaTeX's special characters in ``text``, keeping ``$...$`` math as written.

    Math is recognised only where the text has an even, non-zero number of unescaped
    ``$``; otherwise every ``$`` is escaped too.

    Examples
    --------
    >>> latex_escape("q4_own & 90% target")
    'q4\\\\_own \\\\& 90\\\\% target'
    >>> latex_escape("$k=10$, n_test")
    '$k=10$, n\\\\_test'
    """
    text = str(text)
    if len(_DOLLAR_RE.findall(text)) % 2 == 1 or "$" not in text:
        return _escape_plain(text)
    parts = _DOLLAR_RE.split(text)  # even indices: text, odd indices: math
    return "".join(_escape_plain(p) if i % 2 == 0 else f"${p}$" for i, p in enumerate(parts))


def write_text(text: str, path) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_text(path, text)


def write_csv(df: pd.DataFrame, path, index: bool = False) -> Path:
    """Write a DataFrame as CSV atomically (tidy results: ``index=False``)."""
    return atomic_write(path, lambda tmp: df.to_csv(tmp, index=index))


def write_parquet(df, path) -> Path:
    """Write a DataFrame (or the rows of several, one after another) as Parquet atomically
    (no index; pyarrow)."""
    if not isinstance(df, pd.DataFrame):
        df = pd.concat(list(df), ignore_index=True)
    return atomic_write(path, lambda tmp: df.to_parquet(tmp, index=False), suffix=".parquet")


class Tex(str):
    """A table cell that is LaTeX already (written as it is, not escaped)."""


def with_interval(value: float, lo: float, hi: float, float_format: str = "%.3f", end_format: str = "%.2f") -> Tex:
    """A number with its interval as one compact table cell, ``$0.912_{0.88}^{0.94}$``
    (``--`` where the value is NaN; the number alone where the interval is)."""
    if value is None or not np.isfinite(value):
        return Tex("--")
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return Tex(float_format % value)
    return Tex(f"${float_format % value}_{{{end_format % lo}}}^{{{end_format % hi}}}$")


def interval_frame(gap_df: pd.DataFrame, value: str = "q4_own") -> pd.DataFrame:
    """:func:`table1_frame` of ``value`` with each cell's interval (``<value>_lo``,
    ``<value>_hi``) as :class:`Tex` cells; the ``Mean`` row's interval is the normal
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


def _cell(value, float_format: str) -> str:
    if isinstance(value, Tex):
        return str(value)
    if value is None:
        return "--"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        v = float(value)
        if math.isnan(v):
            return "--"
        if math.isinf(v):
            return r"$\infty$" if v > 0 else r"$-\infty$"
        return float_format % v
    try:
        if pd.isna(value):
            return "--"
    except (TypeError, ValueError):
        pass
    return latex_escape(value)


def _header_rows(columns: pd.Index, n_lead: int, lead_names) -> list[str]:
    """Header lines: grouped levels as \\multicolumn with \\cmidrule, the last level plain."""
    levels = columns.nlevels
    tuples = list(columns) if levels > 1 else [(c,) for c in columns]
    lines = []
    for lev in range(levels):
        if lev == levels - 1:
            lead = [latex_escape(n) if n is not None else "" for n in lead_names]
            lines.append(" & ".join(lead + [latex_escape(t[lev]) for t in tuples]) + r" \\")
            continue
        cells, rules = [""] * n_lead, []
        j = 0
        while j < len(tuples):
            # a group: consecutive columns that agree on this level and every level above it
            key = tuples[j][: lev + 1]
            span = 1
            while j + span < len(tuples) and tuples[j + span][: lev + 1] == key:
                span += 1
            label = latex_escape(tuples[j][lev])
            if span == 1:
                cells.append(label)
            else:
                cells.append(rf"\multicolumn{{{span}}}{{c}}{{{label}}}")
                a = n_lead + j + 1
                rules.append(rf"\cmidrule(lr){{{a}-{a + span - 1}}}")
            j += span
        lines.append(" & ".join(cells) + r" \\")
        if rules:
            lines.append(" ".join(rules))
    return lines


def latex_table(df: pd.DataFrame, path, caption: str, label: str, column_format: str | None = None,
                float_format: str = "%.3f", midrules=(), placement: str = "t", index: bool | None = None,
                max_width: str | None = None) -> Path:
    """Write a DataFrame as a booktabs LaTeX table (``table`` float) atomically.

    Parameters
    ----------
    df : pandas.DataFrame
        Columns may be a MultiIndex (upper levels become ``\\multicolumn`` groups with a
        ``\\cmidrule`` under each). A named or non-default index is written as the leading
        column(s), repeated labels of a MultiIndex index left blank.
    path : str or Path
        Destination ``.tex`` (parent folders are created).
    caption : str
        Caption text (escaped; ``$...$`` math kept).
    label : str
        ``\\label`` key, for example ``"tab:gap"`` (used verbatim).
    column_format : str, optional
        The tabular column spec; default ``l`` per index level and ``r`` per column.
    float_format : str
        %-format of float cells; NaN is written as ``--``.
    midrules : iterable of int
        Body row positions before which a ``\\midrule`` goes (for example a Mean row).
    placement : str
        Float placement.
    index : bool, optional
        Write the index; default: unless it is an unnamed ``RangeIndex``.
    max_width : str, optional
        A LaTeX length (``r"\\linewidth"``): the tabular is shrunk to it where it is wider
        (``adjustbox`` environment; the document then needs ``\\usepackage{adjustbox}``).

    Returns
    -------
    Path
        The written file. The table compiles with ``\\usepackage{booktabs}`` (and
        ``adjustbox`` with ``max_width``).
    """
    if index is None:
        index = not (isinstance(df.index, pd.RangeIndex) and all(n is None for n in df.index.names))
    n_lead = df.index.nlevels if index else 0
    lead_names = list(df.index.names) if index else []
    if column_format is None:
        column_format = "l" * n_lead + "r" * df.shape[1]
    lines = [rf"\begin{{table}}[{placement}]", r"\centering",
             rf"\caption{{{latex_escape(caption)}}}", rf"\label{{{label}}}",
             *([rf"\begin{{adjustbox}}{{max width={max_width}}}"] if max_width else []),
             rf"\begin{{tabular}}{{{column_format}}}", r"\toprule"]
    lines += _header_rows(df.columns, n_lead, lead_names)
    lines.append(r"\midrule")
    rules = set(int(r) for r in midrules)
    previous = None
    for pos, (key, row) in enumerate(zip(df.index, df.itertuples(index=False, name=None))):
        if pos in rules:
            lines.append(r"\midrule")
            previous = None
        lead = []
        if index:
            key = key if isinstance(key, tuple) else (key,)
            for lev, value in enumerate(key):
                same = previous is not None and tuple(previous[: lev + 1]) == tuple(key[: lev + 1])
                lead.append("" if same and lev < len(key) - 1 else _cell(value, float_format))
            previous = key
        lines.append(" & ".join(lead + [_cell(v, float_format) for v in row]) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", *([r"\end{adjustbox}"] if max_width else []), r"\end{table}", ""]
    return write_text("\n".join(lines), path)


# -- the study's tables ------------------------------------------------------------------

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


#: What a backend adds to its predictor's name, so that no table passes off a stand-in as the
#: real thing (MonoDepth2's network against the synthetic world's simulated depth).
BACKEND_QUALIFIERS = {"simulated-depth": "simulated depth", "exact-depth": "renderer depth"}


def predictor_label(name: str, backends=()) -> str:
    """A predictor's name for tables and figures, qualified by what ran where that matters
    (``predictor_label("monodepth2", ["monodepth2-simulated-depth"])`` is
    ``"MonoDepth2 (simulated depth)"``)."""
    label = PREDICTOR_LABELS.get(name, name)
    quals = sorted({q for b in backends for key, q in BACKEND_QUALIFIERS.items() if key in str(b)})
    return f"{label} ({', '.join(quals)})" if quals else label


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
        Shrink the table to this width where it is wider (see :func:`latex_table`).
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
    where it is wider (:func:`latex_table`).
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


# -- figures -----------------------------------------------------------------------------

def __getattr__(name: str):
    # METHOD_TEX: the methods of Table 3 as its rows name them, read from the registry when looked up
    if name == "METHOD_TEX":
        return method_tex()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    spread = ("Sub- and superscripts: the 95% interval of a block bootstrap of the test frames (blocks of "
              f"{int(shown['block_frames'].dropna().iloc[0]) if 'block_frames' in shown and shown['block_frames'].notna().any() else 100} "
              "video frames within each video, the calibration fixed)." if has_intervals else "")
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


def save_figure(fig, path, dpi: int = 150, formats=("png", "pdf"), **savefig_kw) -> list[Path]:
    """Save a matplotlib figure as PNG and PDF next to each other, each atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Destination without suffix, or with one of ``formats`` (which is replaced).
    dpi : int
        Resolution of the raster formats.
    formats : sequence of str

    Returns
    -------
    list of Path
        The written files, in the order of ``formats``.
    """
    path = Path(path)
    if path.suffix.lstrip(".").lower() in formats:
        path = path.with_suffix("")
    kw = {"bbox_inches": "tight", **savefig_kw}
    out = []
    for fmt in formats:
        dest = path.with_name(f"{path.name}.{fmt}")
        out.append(atomic_write(dest, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt, dpi=dpi, **kw)))
    return out


#: Which score of ours stands for the paper's "Euclidean" score in Table 2.
EUCLIDEAN_STAND_INS = ("vector", "chordal")


def reported_vs_reproduced(reported: pd.DataFrame, gap: pd.DataFrame | None = None,
                           geo: pd.DataFrame | None = None, adaptive: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every number of the paper's Tables 1-3 next to the same cell computed here.

    Parameters
    ----------
    reported : pandas.DataFrame
        ``data/paper_reported.csv``: ``table, setting, participant, predictor, k, method,
        metric, value``.
    gap, geo, adaptive : pandas.DataFrame, optional
        ``results/gap.csv``, ``results/geo_vs_euclidean.csv``, ``results/adaptive.csv``;
        a table that is missing leaves its ``here`` values NaN.

    Returns
    -------
    pandas.DataFrame
        One row per reported value (Table 2's Euclidean rows once per stand-in score,
        ``vector`` and ``chordal``): ``table, setting, participant, predictor, k, method,
        metric, here_score, paper, here, difference`` (here - paper). A cell the run did
        not compute (a predictor that was skipped) has ``here`` NaN, never a made-up value.
    """
    rows = []
    metric_col = {"q4_coverage_by_own_score": "q4_own", "overall_coverage": "coverage"}

    def lookup(df, where: dict, col: str) -> float:
        if df is None or col not in df:
            return float("nan")
        m = np.ones(len(df), bool)
        for key, value in where.items():
            m &= (df[key].astype(str) == str(value)).to_numpy()
        return float(df.loc[m, col].iloc[0]) if m.any() else float("nan")

    for r in reported.itertuples(index=False):
        base = {"table": int(r.table), "setting": r.setting, "participant": r.participant, "predictor": r.predictor,
                "k": int(r.k), "method": r.method, "metric": r.metric, "paper": float(r.value)}
        col = metric_col.get(r.metric)
        if int(r.table) == 1:
            here = [("geodesic", lookup(gap, {"participant": r.participant, "predictor": r.predictor, "k": r.k}, col))]
        elif int(r.table) == 2:
            score = str(r.method).split("/")[-1]
            kinds = ("geodesic",) if score == "geodesic" else EUCLIDEAN_STAND_INS
            here = [(kind, lookup(geo, {"predictor": r.predictor, "k": r.k, "score": kind}, col)) for kind in kinds]
        else:
            cal = re.search(r"cal=(P\d+)", str(r.setting))
            split = f"cal-{cal.group(1)}" if cal else str(r.setting)
            here = [("geodesic", lookup(adaptive, {"split": split, "predictor": r.predictor, "k": r.k,
                                                   "method": r.method}, col))]
        for kind, value in here:
            rows.append({**base, "here_score": kind, "here": value, "difference": value - base["paper"]})
    return pd.DataFrame(rows)


def latex_macros(values: dict, path) -> Path:
    """Write ``\\newcommand`` definitions for numbers quoted in the paper's prose.

    Parameters
    ----------
    values : dict of str to object
        Macro name (letters only, without the backslash) to its text; floats are written
        with three decimals, NaN as ``n/a``; text is escaped (``$...$`` math kept).
    path : str or Path

    Returns
    -------
    Path
    """
    lines = ["% Generated by egocp (the index notebook of `egocp reproduce`); do not edit."]
    for name, value in values.items():
        if not re.fullmatch(r"[A-Za-z]+", str(name)):
            raise ValueError(f"values: macro name {name!r} must consist of letters only")
        if isinstance(value, numbers.Real) and not isinstance(value, (bool, numbers.Integral)):
            text = "n/a" if not math.isfinite(float(value)) else f"{float(value):.3f}"
        else:
            text = latex_escape(str(value))
        lines.append(rf"\newcommand{{\{name}}}{{{text}}}")
    return write_text("\n".join(lines) + "\n", path)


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
