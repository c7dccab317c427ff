"""The paper's headline table: standard CP, the recommended causal sigma and Mondrian CP on
displacement, per calibration-edged displacement quartile and overall, with the mean radius.

Read from ``results/adaptive_headline.csv`` (:func:`egocp.study.headline.headline_table`);
written as ``paper/tables/table_headline.tex`` by the Table 3 stage.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["HEADLINE_TEX", "headline_latex_frame", "headline_latex"]

#: File name under ``paper/tables``.
HEADLINE_TEX = "table_headline.tex"

_ROLE_TEX = {"one threshold": "standard CP", "recommended causal sigma": "recommended",
             "Mondrian on displacement": "Mondrian (disp.)"}


def headline_latex_frame(headline: pd.DataFrame) -> pd.DataFrame:
    """The headline as the paper's table.

    Parameters
    ----------
    headline : pandas.DataFrame
        :func:`egocp.study.headline.headline_table`.

    Returns
    -------
    pandas.DataFrame
        Index (Split, Calibration: across or within participants, $k$, Method: role and registry name); columns ``Q1``..``Q4`` and ``All``
        (coverage with its 95% interval, :class:`~egocp.study.report.latex.Tex`) and ``Radius``
        (mean region radius, score units).
    """
    from egocp.study.report.latex import with_interval

    rows, index = [], []
    if "calibration" not in headline:
        headline = headline.assign(calibration="across participants")
    for (split, calibration, k, method), d in headline.groupby(["split", "calibration", "k", "method"], sort=False):
        d = d.sort_values("quartile")
        first = d.iloc[0]
        row = {f"Q{int(r.quartile)}": with_interval(r.coverage, r.coverage_lo, r.coverage_hi) for r in d.itertuples()}
        row["All"] = with_interval(first["overall"], first["overall_lo"], first["overall_hi"])
        radius = float(first["overall_radius"])
        row["Radius"] = None if not np.isfinite(radius) else f"{radius:.3g}"
        rows.append(row)
        index.append((str(split), str(calibration).replace(" participants", ""), f"{int(k)}",
                      f"{_ROLE_TEX.get(first['role'], first['role'])}: {str(method).replace('_', ' ')}"))
    return pd.DataFrame(rows, index=pd.MultiIndex.from_tuples(index, names=["Split", "Calibration", "$k$", "Method"]),
                        columns=["Q1", "Q2", "Q3", "Q4", "All", "Radius"])


def headline_latex(headline: pd.DataFrame | None, path, label: str = "tab:headline") -> Path:
    """Write the headline table as LaTeX, or a one-row note where the run has none (no const-vel
    predictor), so that the paper always compiles."""
    from egocp.study.methods import RULE
    from egocp.study.report.latex import latex_table

    if headline is None or headline.empty:
        frame = pd.DataFrame({"": ["not computed: the run has no const-vel regions"]})
        return latex_table(frame, path, "The headline: coverage by displacement quartile.", label,
                           column_format="l", index=False)
    caption = ("The headline (const-vel, geodesic score): test coverage per quartile of the true camera displacement "
               "(Q1 slowest; edges from the calibration frames, fixed before any outcome) and over every test frame "
               "(All), calibrated across participants (the split's calibration participant) and within them (each test participant's first half calibrates its guarded second half), with 95% intervals of a bootstrap that resamples calibration and test together and recomputes "
               "the threshold, for standard CP, the recommended causal sigma and Mondrian CP on the displacement "
               f"quartiles. The recommended method is picked per cell by one rule: {RULE}. Radius: the mean region "
               "radius (score units).")
    return latex_table(headline_latex_frame(headline), path, caption, label, max_width=r"\linewidth")
