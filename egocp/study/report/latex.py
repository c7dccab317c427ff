"""LaTeX of the study: escaping, booktabs tables and the ``\\newcommand`` macros of the paper's prose.

The LaTeX is written here rather than by :meth:`pandas.DataFrame.to_latex`, which needs
jinja2 (not a dependency of egocp) and does not escape math or emit ``\\cmidrule``
under grouped headers. The output needs ``\\usepackage{booktabs}`` (and ``adjustbox``
for tables written with ``max_width``, as the study's tables are: wide ones shrink to the
line width). Each file is written atomically (:func:`egocp.study.report.files.write_text`).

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

from egocp.study.report.files import write_text

__all__ = ["latex_escape", "Tex", "with_interval", "latex_table", "latex_macros"]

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
