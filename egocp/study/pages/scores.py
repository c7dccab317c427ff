"""Figures, summary tables and sentences of page 02 (geodesic vs Euclidean scores).

Every function takes the rows it draws or summarises and returns a
:class:`matplotlib.figure.Figure`, a :class:`pandas.DataFrame` or the text it builds; none of
them saves or shows anything (the notebook's ``show`` does). The inputs are the study's tables
(``experiments``: :mod:`egocp.study.tables`):

=============  ===================================================================  ======================================
name           one row per                                                          made by
=============  ===================================================================  ======================================
``anatomy``    (participant, predictor, k): medians, rank correlations, overlaps    ``experiments.score_anatomy``
``geo``        (predictor, k, score) of the cross split: ``coverage, q4_own, ...``  ``experiments.geo_vs_euclidean_table``
``quartiles``  (predictor, k, score, quartile): ``mean_displacement, n``            ``experiments.geo_vs_euclidean_table``
=============  ===================================================================  ======================================

Units: overlaps, coverages and shares are fractions in [0, 1]; rotation errors in degrees;
centre errors, scores and displacements in the data's length unit (scene units on the
synthetic set, COLMAP units on EPIC-Fields); horizons ``k`` in video frames. ``labels``
(``{predictor: label}``, :attr:`egocp.study.facts.StudyFacts.labels`) names the predictors (a name
without one is shown as it is).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from egocp.study.labels import SCORE_LABELS

__all__ = ["SCORES", "anatomy_summary", "with_split_and_backend", "table2_caption", "overlap_figure",
           "quartile_displacement_figure", "q4_displacement_ratio", "reported_table2", "summary_markdown",
           "balanced_lines"]

#: The score kinds compared on the page, in the order of its tables and panels.
SCORES = ("geodesic", "chordal", "vector")

#: Decimals of :func:`anatomy_summary`'s columns (the others as computed).
_ANATOMY_DIGITS = {"theta_deg": 2, "centre_err": 1, "rho_chordal": 4, "rho_vector": 3, "overlap_chordal": 4,
                   "overlap_vector": 3, "overlap_vector_min": 3, "overlap_vector_max": 3, "overlap_rotation_only": 4}


def _label(labels: Mapping | None, name: str) -> str:
    return (labels or {}).get(name, name)


def anatomy_summary(anatomy: pd.DataFrame, rounded: bool = True) -> pd.DataFrame:
    """What the scores are made of, over participants: one row per (predictor, k), in run order.

    Parameters
    ----------
    anatomy : pandas.DataFrame
        :func:`egocp.study.tables.scores.score_anatomy`.
    rounded : bool
        Round for display (degrees to 0.01, centre errors to 0.1 length units, rank
        correlations and overlaps to 3-4 decimals).

    Returns
    -------
    pandas.DataFrame
        ``predictor, k, participants, theta_deg, centre_err, rot_share`` (medians of the
        participants' medians), ``rho_chordal, rho_vector, overlap_chordal, overlap_vector``
        (means), ``overlap_vector_min, overlap_vector_max`` and ``overlap_rotation_only`` (min).
    """
    out = (anatomy.groupby(["predictor", "k"], sort=False)
           .agg(participants=("participant", "nunique"), theta_deg=("theta_deg_median", "median"),
                centre_err=("centre_err_median", "median"), rot_share=("rot_share_median", "median"),
                rho_chordal=("spearman_chordal", "mean"), rho_vector=("spearman_vector", "mean"),
                overlap_chordal=("overlap_chordal", "mean"), overlap_vector=("overlap_vector", "mean"),
                overlap_vector_min=("overlap_vector", "min"), overlap_vector_max=("overlap_vector", "max"),
                overlap_rotation_only=("overlap_rotation_only", "min"))
           .reset_index())
    return out.round(_ANATOMY_DIGITS) if rounded else out


def with_split_and_backend(geo: pd.DataFrame, anchors: pd.DataFrame, split_cal: str,
                           split_test: Sequence) -> pd.DataFrame:
    """The cross-split table with the split (first column) and each row's backend (third).

    Parameters
    ----------
    geo : pandas.DataFrame
        The summary of :func:`egocp.study.tables.scores.geo_vs_euclidean_table`: ``predictor, k, ...``.
    anchors : pandas.DataFrame
        The per-anchor table (``predictor, k, backend``; ``results/anchors.parquet``).
    split_cal : str
        The calibration participant.
    split_test : sequence of str
        The test participants.

    Returns
    -------
    pandas.DataFrame
        A copy of ``geo`` with ``split`` (``"cal=P06 test=P07+P08"``) and ``backend`` (the
        backends that made the predictor's predictions at that k, comma-separated).
    """
    backend_of = {(name, int(k)): ", ".join(sorted(set(g)))
                  for (name, k), g in anchors.groupby(["predictor", "k"], sort=False)["backend"]}
    out = geo.copy()
    out.insert(1, "backend", [backend_of.get((n, k), "") for n, k in zip(out.predictor, out.k)])
    out.insert(0, "split", f"cal={split_cal} test={'+'.join(split_test)}")
    return out


def table2_caption(alpha: float, split_cal: str, split_test: Sequence, data_label: str) -> str:
    """The LaTeX caption of Table 2 (``report.table2_latex``).

    Parameters
    ----------
    alpha : float
        Target miscoverage.
    split_cal : str
    split_test : sequence of str
        The cross split.
    data_label : str
        What the data are.

    Returns
    -------
    str
    """
    return (rf"Cross-participant standard split CP ($\alpha={alpha:g}$; calibration {split_cal}, test "
            rf"{'+'.join(split_test)}) with geodesic (the paper's weights and balanced), chordal and raw-vector scores "
            rf"on {data_label}. Q4 by own "
            rf"score equals $(c-0.75)/0.25$ of each score's coverage $c$.")


def overlap_figure(anatomy: pd.DataFrame, participants: Sequence | None = None, predictors: Sequence | None = None,
                   horizons: Sequence | None = None, labels: Mapping | None = None) -> Figure:
    """Top-quartile overlap of the chordal and raw-vector scores with the geodesic one, per participant.

    Parameters
    ----------
    anatomy : pandas.DataFrame
        :func:`egocp.study.tables.scores.score_anatomy`: ``participant, predictor, k, overlap_chordal,
        overlap_vector``.
    participants, predictors, horizons : sequence, optional
        x positions, panels (one row each) and colours, in order; default those of ``anatomy``.
    labels
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One column of axes (shared x), one per predictor: per horizon (colour ``C<j>``) filled
        circles for the chordal and open squares for the raw-vector overlap, the chance level
        0.25 dotted.
    """
    pids = list(dict.fromkeys(anatomy.participant)) if participants is None else list(participants)
    predictors = list(dict.fromkeys(anatomy.predictor)) if predictors is None else list(predictors)
    horizons = list(dict.fromkeys(anatomy.k)) if horizons is None else list(horizons)
    # one row per predictor: a row of panels would be too wide to read on a page
    fig, axes = plt.subplots(len(predictors), 1, figsize=(max(6.0, 0.6 * len(pids) + 3.0), 2.9 * len(predictors)),
                             squeeze=False, sharex=True)
    markers = {"overlap_chordal": ("o", "chordal"), "overlap_vector": ("s", "raw vector")}
    for ax, name in zip(axes[:, 0], predictors):
        for j, k in enumerate(horizons):
            d = anatomy[(anatomy.predictor == name) & (anatomy.k == k)].set_index("participant").reindex(pids)
            x = np.arange(len(pids)) + (j - (len(horizons) - 1) / 2) * 0.18
            for col, (marker, label) in markers.items():
                ax.scatter(x, d[col], marker=marker, s=22, color=f"C{j}", alpha=0.85,
                           facecolors="none" if col == "overlap_vector" else None,
                           label=f"{label}, k={k}")
        ax.axhline(0.25, color="0.4", ls=":", lw=1)
        ax.text(len(pids) - 0.5, 0.26, "chance (0.25)", ha="right", fontsize=7, color="0.3")
        ax.set_xticks(range(len(pids)), pids, fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_title(_label(labels, name), fontsize=9)
        ax.set_ylabel("overlap with\nthe geodesic Q4")
    axes[0, 0].legend(fontsize=7, ncol=3, loc="center right")
    fig.suptitle("Top-quartile overlap with the geodesic score, per participant (all anchors)", fontsize=10)
    fig.tight_layout()
    return fig


def quartile_displacement_figure(quartiles: pd.DataFrame, k: int, split_cal: str, split_test: Sequence,
                                 scale: float = 1.0, unit: str = "COLMAP units",
                                 predictors: Sequence | None = None, labels: Mapping | None = None) -> Figure:
    """Mean true camera displacement per own-score quartile, one panel per score kind.

    Parameters
    ----------
    quartiles : pandas.DataFrame
        The quartile table of :func:`egocp.study.tables.scores.geo_vs_euclidean_table`: ``predictor, k,
        score, quartile, mean_displacement``.
    k : int
        Horizon in frames.
    split_cal : str
    split_test : sequence of str
        The cross split (for the title).
    scale : float
        Data units to ``unit`` (``unit_mm`` for millimetres on the synthetic data).
    unit : str
        The y axis' unit (``"mm"``), per frame.
    predictors : sequence of str, optional
        The bars in each quartile (colour ``C<j>``), in order; default those of ``quartiles``.
    labels
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One row of axes (shared y) over :data:`SCORES`, one bar per predictor at each quartile 1-4.
    """
    predictors = list(dict.fromkeys(quartiles.predictor)) if predictors is None else list(predictors)
    fig, axes = plt.subplots(1, len(SCORES), figsize=(4.0 * len(SCORES), 3.6), sharey=True)
    width = 0.8 / len(predictors)
    for ax, kind in zip(axes, SCORES):
        for j, name in enumerate(predictors):
            d = quartiles[(quartiles.predictor == name) & (quartiles.k == k) & (quartiles.score == kind)]
            ax.bar(d.quartile - 0.4 + (j + 0.5) * width, d.mean_displacement * scale, width, color=f"C{j}",
                   alpha=0.8, label=_label(labels, name))
        ax.set_xticks([1, 2, 3, 4], ["Q1", "Q2", "Q3", "Q4"])
        ax.set_title(f"quartiles of the {SCORE_LABELS[kind].lower()} score", fontsize=9)
    axes[0].set_ylabel(f"mean true displacement [{unit} / frame]")
    axes[-1].legend(fontsize=8)
    fig.suptitle(f"Test frames of cal {split_cal} / test {'+'.join(split_test)}, k = {k}", fontsize=10)
    fig.tight_layout()
    return fig


def q4_displacement_ratio(quartiles: pd.DataFrame) -> pd.DataFrame:
    """The paper's summary: mean displacement of the top quartile over that of Q1-Q3 (frame-weighted).

    Parameters
    ----------
    quartiles : pandas.DataFrame
        As :func:`quartile_displacement_figure`, with ``n`` (frames per quartile).

    Returns
    -------
    pandas.DataFrame
        Index ``(predictor, k)``, one column per score of :data:`SCORES`: the ratio (unitless).
    """
    ratio = quartiles.assign(part=np.where(quartiles.quartile == 4, "Q4", "Q1-Q3"),
                             total=quartiles.mean_displacement * quartiles.n)
    ratio = ratio.groupby(["predictor", "k", "score", "part"])[["total", "n"]].sum()
    ratio = (ratio.total / ratio.n).unstack("part")
    ratio["Q4 / Q1-Q3"] = ratio["Q4"] / ratio["Q1-Q3"]
    return ratio.unstack("score")["Q4 / Q1-Q3"][list(SCORES)]


def reported_table2(paper: pd.DataFrame, geo: pd.DataFrame, horizons) -> tuple[pd.DataFrame, str]:
    """The paper's Table 2 (Q4 by own score), the coverage it implies, and this run's Q4.

    Parameters
    ----------
    paper : pandas.DataFrame
        The paper's numbers (:func:`egocp.study.notebook.reported_numbers`): ``table, metric, method,
        setting, predictor, k, value``; ``method`` ends in ``/<score>``.
    geo : pandas.DataFrame
        The cross-split table: ``predictor, k, score, q4_own``.
    horizons : iterable of int
        Horizons in frames.

    Returns
    -------
    compare : pandas.DataFrame
        Index ``(predictor, k)``: ``paper_<score>``, ``paper_<score>_implied_c`` (``0.75 + 0.25 Q4``)
        and ``here_<score>``.
    setting : str
        The paper's split (``"?"`` where it has no rows here).
    """
    t2 = paper[(paper["table"].astype(str) == "2") & (paper.metric == "q4_coverage_by_own_score")].copy()
    t2["score"] = t2.method.str.split("/").str[-1]
    t2 = t2[t2.k.isin(list(horizons))]
    rep = t2.pivot_table(index=["predictor", "k"], columns="score", values="value").add_prefix("paper_")
    rep = rep.join((0.75 + 0.25 * rep).add_suffix("_implied_c"))
    ours = geo.pivot_table(index=["predictor", "k"], columns="score", values="q4_own").add_prefix("here_")
    return rep.join(ours, how="outer"), (str(t2.setting.iloc[0]) if len(t2) else "?")


def summary_markdown(anatomy: pd.DataFrame, geo: pd.DataFrame, data_label: str, split_cal: str,
                     split_test: Sequence, predictors: Sequence, horizons, unit_text: str, failed=()) -> str:
    """The page's summary: a Markdown bullet list of what the numbers say.

    Parameters
    ----------
    anatomy : pandas.DataFrame
        :func:`egocp.study.tables.scores.score_anatomy`.
    geo : pandas.DataFrame
        The cross-split table: ``score, coverage``.
    data_label : str
        What the data are.
    split_cal : str
    split_test : sequence of str
        The cross split.
    predictors : sequence of str
        The predictors as run.
    horizons : list of int
        Horizons in frames.
    unit_text : str
        The length unit (e.g. ``"scene units of 0.5 mm"``).
    failed : sequence of str
        Predictors that could not be built (skipped).

    Returns
    -------
    str
    """
    g = anatomy
    cov = {kind: geo[geo.score == kind].coverage for kind in ("geodesic", "vector")}
    lines = [
        f"- Data: {data_label}; overlap survey over {g.participant.nunique()} participant(s); cross split cal "
        f"{split_cal} / test {'+'.join(split_test)}; predictors {', '.join(predictors)}, horizons {horizons}."
        + (f" Skipped: {', '.join(failed)}." if failed else ""),
        f"- Rotation's share of the squared geodesic score: median {g.rot_share_median.median():.2e} (largest "
        f"participant median {g.rot_share_median.max():.2e}); translation (centre error in {unit_text}) dominates.",
        f"- Geodesic vs chordal: rank correlation ≥ {g.spearman_chordal.min():.4f}, top-quartile overlap "
        f"≥ {g.overlap_chordal.min():.3f}; rotation terms alone overlap ≥ {g.overlap_rotation_only.min():.3f}.",
        f"- Geodesic vs raw vector: rank correlation {g.spearman_vector.min():.2f}–{g.spearman_vector.max():.2f}, "
        f"top-quartile overlap {g.overlap_vector.min():.2f}–{g.overlap_vector.max():.2f} (chance 0.25).",
        f"- Cross split coverage (geodesic): {cov['geodesic'].min():.3f}–{cov['geodesic'].max():.3f}; "
        f"raw vector: {cov['vector'].min():.3f}–{cov['vector'].max():.3f}.",
    ]
    lines += balanced_lines(g, geo, split_cal)
    return "\n".join(lines)


def balanced_lines(anatomy: pd.DataFrame, geo: pd.DataFrame, split_cal: str) -> list:
    """What the rotation weight does: the paper's weights against the balanced one (Markdown bullets).

    Parameters
    ----------
    anatomy : pandas.DataFrame
        :func:`egocp.study.tables.scores.score_anatomy` (``rot_share_median``).
    geo : pandas.DataFrame
        The cross-split table with ``score, coverage, radius_deg, overlap_with_geodesic, w_rot``
        (:func:`egocp.study.tables.scores.geo_vs_euclidean_table`); empty list without a balanced row.
    split_cal : str
        The calibration participant the weight was fitted on.
    """
    if "radius_deg" not in geo or not (geo.score == "balanced").any():
        return []
    paper, bal = geo[geo.score == "geodesic"].dropna(subset=["radius_deg"]), geo[geo.score == "balanced"].dropna(
        subset=["radius_deg"])
    if not len(paper) or not len(bal):
        return []
    share = float(anatomy.rot_share_median.max())
    unbounded = int((paper.radius_deg >= 180.0 - 1e-9).sum())
    ell = np.sqrt(bal.w_rot.to_numpy(float))
    effect = ("is, in effect, the centre distance" if share < 1e-3 else
              "is dominated by the centre distance" if share < 0.1 else "weighs rotation and translation")
    return [f"- With the paper's weights (w_R = w_t = 1) the geodesic score {effect} (rotation's share of the squared "
            f"score at most {share:.1e}): its region bounds rotation at 180 deg, i.e. not at all, in {unbounded} of "
            f"{len(paper)} cells.",
            f"- The balanced weight, fitted on {split_cal}'s calibration rows only (l = {ell.min():.3g}–{ell.max():.3g} "
            f"scene units per radian), makes a median rotation error count as much as a median centre error: coverage "
            f"{bal.coverage.min():.3f}–{bal.coverage.max():.3f}, rotation bound {bal.radius_deg.min():.1f}–"
            f"{bal.radius_deg.max():.1f} deg, and its top quartile shares {bal.overlap_with_geodesic.min():.2f}–"
            f"{bal.overlap_with_geodesic.max():.2f} of the geodesic top quartile's frames (it calls other frames hard)."]
