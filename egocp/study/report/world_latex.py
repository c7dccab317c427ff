"""The paper's head-motion table: the synthetic participants beside real trajectories.

Read from ``results/world_motion.csv`` (:func:`egocp.study.world.head_motion_table`); written as
``paper/tables/table_world_motion.tex`` by the ``world-motion`` stage.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["WORLD_MOTION_TEX", "world_motion_latex_frame", "world_motion_latex"]

#: File name under ``paper/tables``.
WORLD_MOTION_TEX = "table_world_motion.tex"


def _num(x, fmt: str):
    return None if x is None or not np.isfinite(x) else format(float(x), fmt)


def world_motion_latex_frame(table: pd.DataFrame, horizons=(10, 20, 30)) -> pd.DataFrame:
    """The head-motion table as the paper shows it.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`egocp.study.world.head_motion_table`.
    horizons : iterable of int
        The horizons of the rho columns shown (those the table has).

    Returns
    -------
    pandas.DataFrame
        Index (Group, Source); columns: angular speed p50 and p90 (deg/s), linear speed p50 and p90
        (m/s) and rho(displacement, const-vel score) at each horizon, as text.
    """
    ks = [int(k) for k in horizons if f"rho_displacement_score_{int(k)}" in table.columns]
    rows, index = [], []
    for r in table.itertuples(index=False):
        row = {"Ang. p50": _num(r.angular_median, ".1f"), "Ang. p90": _num(r.angular_p90, ".1f"),
               "Lin. p50": _num(r.linear_median / 1000.0, ".2f"), "Lin. p90": _num(r.linear_p90 / 1000.0, ".2f")}
        for k in ks:
            row[f"$\\rho_{{{k}}}$"] = _num(getattr(r, f"rho_displacement_score_{k}"), ".2f")
        rows.append(row)
        index.append(("real" if r.group == "real" else str(r.group), str(r.source)))
    return pd.DataFrame(rows, index=pd.MultiIndex.from_tuples(index, names=["Group", "Source"]))


def world_motion_latex(table: pd.DataFrame | None, path, reference: str, reference_p90: float,
                       band=(0.5, 2.0), horizons=(10, 20, 30), label: str = "tab:world-motion") -> Path:
    """Write the head-motion table (:func:`world_motion_latex_frame`), or a one-row note where the
    run has no synthetic participants, so that the paper always compiles.

    Parameters
    ----------
    reference : str
        The real head-worn trajectory the participants are held against (named in the caption).
    reference_p90 : float
        Its p90 angular speed (deg/s).
    band : (float, float)
        The factors on ``reference_p90`` every participant's p90 must lie within.
    """
    from egocp.study.report.latex import latex_table

    if table is None or table.empty:
        frame = pd.DataFrame({"": ["not computed: the run has no synthetic participants"]})
        return latex_table(frame, path, "Head motion of the synthetic world and of real trajectories.", label,
                           column_format="l", index=False)
    lo, hi = band[0] * reference_p90, band[1] * reference_p90
    caption = ("Head motion of the synthetic participants beside real camera trajectories, all at 30 frames/s "
               "(KITTI 00, a car, at its 10 frames/s resampled, as a non-head control): median (p50) and p90 of the "
               "angular speed (deg/s) and of the camera-centre speed (m/s) between consecutive frames, every video "
               "of a participant pooled, and $\\rho_k$, Spearman's rank correlation between the camera displacement "
               "$\\|c_i - c_{i-1}\\|$ known at the anchor and const-vel's geodesic score at horizon $k$. The world "
               f"is calibrated so that every participant's p90 angular speed lies within [{band[0]:g}x, {band[1]:g}x] "
               f"of the real head-worn reference ({reference}, {reference_p90:.1f} deg/s: "
               f"{lo:.1f}-{hi:.1f} deg/s). Every statistic: results/world_motion.csv.")
    return latex_table(world_motion_latex_frame(table, horizons), path, caption, label, max_width=r"\linewidth")
