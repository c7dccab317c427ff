"""Figures, summary tables and sentences of page 01 (the conditional coverage gap).

The participant page's figures are in :mod:`egocp.study.pages.gap_participant`, the paper's
Table 1 beside this run's in :mod:`egocp.study.reported`; the notebook reaches those names
here too.

Every function takes the rows it draws or summarises and returns a
:class:`matplotlib.figure.Figure`, a :class:`pandas.DataFrame` or the text it builds; none of
them saves or shows anything (the notebook's ``show`` does). The inputs are the study's tables
(``tables``: :mod:`egocp.study.tables`):

============  ======================================================================  ==========================================
name          one row per                                                             made by
============  ======================================================================  ==========================================
``gap``       (participant, predictor, k): ``coverage, q4_own, q4_identity, ...``     ``tables.gap.gap_table``
``strata``    (participant, predictor, k, stratifier, quartile): ``n, coverage``      ``quartiles.quartile_coverage``
``regions``   anchor, with ``role``, ``threshold`` and ``covered``                    ``tables.gap.within_participant_regions``
``rule``      participant: ``median_calibration_score, group``                        ``protocol.motion_groups``
``reported``  (participant, predictor, k) of the paper: ``reported_q4, implied_...``  ``reported.reported_table1``
============  ======================================================================  ==========================================

Units: coverages are fractions in [0, 1]; scores, thresholds and radii are in the data's length
unit (scene units on the synthetic set, ``unit_mm`` millimetres each; COLMAP units on
EPIC-Fields); horizons ``k`` in video frames.

``labels`` (``{predictor: label}``, :func:`egocp.study.notebook.predictor_labels`) names the predictors
(a name without one is shown as it is); ``colours`` (``{predictor: colour}``,
:func:`egocp.study.pages.predictor_colours`) colours them. ``rng`` draws the horizontal jitter of dot plots;
pass one generator through the page's figures to draw them exactly as the page did.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from egocp.conformal import q4_identity
from egocp.study.pages import GROUP_COLOURS, predictor_colours
from egocp.study.reported import merge_reported

# re-exported for the notebooks (01_gap calls them as plots.<name>)
from egocp.study.pages.gap_participant import (page_quartiles_figure, page_scores_figure,  # noqa: F401
                                               page_trajectory_figure)
from egocp.study.reported import compare_reported, reported_table1  # noqa: F401

__all__ = ["table1_caption", "coverage_summary", "coverage_figure", "identity_note", "q4_identity_figure",
           "group_summary", "motion_groups_figure", "quartile_coverage_figure", "reported_figure",
           "summary_markdown"]

_QUARTILES = ([1, 2, 3, 4], ["Q1", "Q2", "Q3", "Q4"])


def _label(labels: Mapping | None, name: str) -> str:
    return (labels or {}).get(name, name)


def _rng(rng) -> np.random.Generator:
    return np.random.default_rng(0) if rng is None else rng


def _colours(colours: Mapping | None, names) -> dict:
    return dict(colours) if colours is not None else predictor_colours(names)


def table1_caption(alpha: float, data_label: str) -> str:
    """The LaTeX caption of Table 1 (``report.table1_latex``).

    Parameters
    ----------
    alpha : float
        Target miscoverage.
    data_label : str
        What the data are, e.g. ``"the synthetic egocentric kitchens (not EPIC-Fields)"``.

    Returns
    -------
    str
    """
    return (rf"Within-participant Q4 coverage by own score of standard split CP ($\alpha={alpha:g}$, geodesic "
            rf"score; the first half of each participant's anchors calibrates, the second half, from k frames "
            rf"after the last calibration anchor, tests) on "
            rf"{data_label}. For standard CP this value equals $(c-0.75)/0.25$ of the test coverage $c$.")


def coverage_summary(gap: pd.DataFrame, alpha: float, unit_mm: float | None = None) -> pd.DataFrame:
    """Test coverage over participants, one row per (predictor, k), in the order they ran.

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table (:func:`egocp.study.tables.gap.gap_table`).
    alpha : float
        Target miscoverage: ``below_target`` counts participants with coverage < 1 - alpha.
    unit_mm : float, optional
        Millimetres per scene unit (synthetic data): the median radius is then given in mm
        (``median_radius_mm``) instead of scene units (``median_radius``).

    Returns
    -------
    pandas.DataFrame
        ``predictor, k, participants, mean, min, max, below_target, fallback`` (mean fallback
        share), ``mean_without_fallbacks`` (mean test coverage over frames without fallback) and
        the median translation radius.
    """
    cov = (gap.groupby(["predictor", "k"], sort=False)
           .agg(participants=("participant", "nunique"), mean=("coverage", "mean"), min=("coverage", "min"),
                max=("coverage", "max"), below_target=("coverage", lambda c: int((c < 1 - alpha).sum())),
                fallback=("fallback_rate", "mean"), mean_without_fallbacks=("coverage_no_fallback", "mean"),
                median_radius=("radius_trans", "median"))
           .reset_index())
    if unit_mm is not None:   # scene units -> mm
        cov["median_radius_mm"] = cov.pop("median_radius") * unit_mm
    return cov


def coverage_figure(gap: pd.DataFrame, alpha: float, labels: Mapping | None = None,
                    colours: Mapping | None = None, rng: np.random.Generator | None = None) -> Figure:
    """Each participant's test coverage per (predictor, k), with the mean as a bar.

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table: ``predictor, k, coverage`` (one dot per row).
    alpha : float
        Target miscoverage; the dashed line is 1 - alpha.
    labels, colours, rng
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One axes; one scatter and one mean line per (predictor, k), x tick ``"<label>\\nk=<k>"``.
    """
    combos = list(gap[["predictor", "k"]].drop_duplicates().itertuples(index=False, name=None))
    colours, rng = _colours(colours, dict.fromkeys(gap.predictor)), _rng(rng)
    fig, ax = plt.subplots(figsize=(max(5.5, 0.9 * len(combos) + 2), 3.8))
    for x, (name, k) in enumerate(combos):
        d = gap[(gap.predictor == name) & (gap.k == k)]
        ax.scatter(x + rng.uniform(-0.15, 0.15, len(d)), d.coverage, s=16, color=colours[name], alpha=0.8)
        ax.plot([x - 0.3, x + 0.3], [d.coverage.mean()] * 2, color="k", lw=1.5)
    ax.axhline(1 - alpha, color="k", ls="--", lw=1)
    ax.set_xticks(range(len(combos)), [f"{_label(labels, n)}\nk={k}" for n, k in combos], fontsize=8)
    ax.set_ylabel("test coverage")
    ax.set_title(f"Within-participant test coverage (target {1 - alpha:.2f}; bar: mean over participants)")
    fig.tight_layout()
    return fig


def identity_note(gap: pd.DataFrame) -> str:
    """How far the paper's Q4 is from (c - 0.75)/0.25: the largest residual over the evaluations.

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table: ``q4_own, q4_identity, n_test``.

    Returns
    -------
    str
    """
    resid = (gap.q4_own - gap.q4_identity).abs().max()
    return (f"largest |Q4 own - (c - 0.75)/0.25| over {len(gap)} evaluations: {resid:.4f} "
            f"(test sets of {gap.n_test.min()}..{gap.n_test.max()} frames)")


def q4_identity_figure(gap: pd.DataFrame, alpha: float, labels: Mapping | None = None,
                       colours: Mapping | None = None) -> Figure:
    """The paper's Q4 against (c - 0.75)/0.25 (left) and against the test coverage c (right).

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table: ``predictor, coverage, q4_own, q4_identity`` (one dot per row).
    alpha : float
        Target miscoverage: the dotted lines on the right mark c = 1 - alpha and its Q4.
    labels, colours
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes; each has one scatter per predictor (legend: its label) and the identity line.
    """
    colours = _colours(colours, dict.fromkeys(gap.predictor))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    ax = axes[0]
    for name, d in gap.groupby("predictor", sort=False):
        ax.scatter(d.q4_identity, d.q4_own, s=18, alpha=0.8, color=colours[name], label=_label(labels, name))
    lo = max(0.0, min(gap.q4_identity.min(), gap.q4_own.min()) - 0.05)
    ax.plot([lo, 1], [lo, 1], "k--", lw=1, label="y = x")
    ax.set_xlabel("(c − 0.75) / 0.25 from the test coverage c")
    ax.set_ylabel("Q4 coverage by own score (paper's metric)")
    ax.set_title("Q4 by own score is fixed by c")
    ax.legend(fontsize=8)
    ax = axes[1]
    c = np.linspace(0.7, 1.0, 301)
    ax.plot(c, q4_identity(c), "k-", lw=1, label="(c − 0.75) / 0.25")
    for name, d in gap.groupby("predictor", sort=False):
        ax.scatter(d.coverage, d.q4_own, s=18, alpha=0.8, color=colours[name], label=_label(labels, name))
    ax.axvline(1 - alpha, color="0.4", ls=":", lw=1)
    ax.axhline(q4_identity(1 - alpha), color="0.4", ls=":", lw=1)
    ax.set_xlim(min(0.7, gap.coverage.min() - 0.01), 1.0)
    ax.set_xlabel("test coverage c")
    ax.set_ylabel("Q4 coverage by own score")
    ax.set_title(f"At c = {1 - alpha:.2f} the identity gives {q4_identity(1 - alpha):.2f}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def group_summary(gap: pd.DataFrame, rule: pd.DataFrame) -> pd.DataFrame:
    """Mean coverage and top-quartile coverages per motion group, predictor and horizon.

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table: ``participant, predictor, k, coverage, q4_own, q4_displacement``.
    rule : pandas.DataFrame
        The motion groups (:func:`egocp.study.protocol.motion_groups`): ``participant, group``.

    Returns
    -------
    pandas.DataFrame
        ``group, predictor, k, participants, coverage, q4_own, q4_displacement`` (means over the
        group's participants), sorted by predictor, k and group.
    """
    return (gap.merge(rule[["participant", "group"]], on="participant")
            .groupby(["group", "predictor", "k"], sort=False)
            .agg(participants=("participant", "nunique"), coverage=("coverage", "mean"),
                 q4_own=("q4_own", "mean"), q4_displacement=("q4_displacement", "mean"))
            .reset_index().sort_values(["predictor", "k", "group"]))


def motion_groups_figure(by_group: pd.DataFrame, alpha: float, predictors: Sequence | None = None,
                         horizons: Sequence | None = None, labels: Mapping | None = None) -> Figure:
    """Top-quartile coverage (by own score, by displacement) per motion group: one panel per predictor.

    Parameters
    ----------
    by_group : pandas.DataFrame
        :func:`group_summary`: ``group, predictor, k, q4_own, q4_displacement``.
    alpha : float
        Target miscoverage (dashed: 1 - alpha; dotted: its Q4 under the identity).
    predictors, horizons : sequence, optional
        Panels and bar positions, in order; default those of ``by_group``.
    labels
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One row of axes (shared y); per group two bar sets, Q4 by own score (solid) and Q4 by
        displacement (hatched), coloured by :data:`egocp.study.pages.GROUP_COLOURS`.
    """
    predictors = list(dict.fromkeys(by_group.predictor)) if predictors is None else list(predictors)
    horizons = sorted(set(by_group.k)) if horizons is None else list(horizons)
    groups_present = [g for g in GROUP_COLOURS if g in set(by_group.group)]
    fig, axes = plt.subplots(1, len(predictors), figsize=(4.6 * len(predictors), 3.8), squeeze=False, sharey=True)
    width = 0.8 / (2 * len(groups_present))
    for ax, name in zip(axes[0], predictors):
        for j, (metric, hatch) in enumerate([("q4_own", None), ("q4_displacement", "//")]):
            for g_i, g in enumerate(groups_present):
                d = by_group[(by_group.predictor == name) & (by_group.group == g)]
                pos = (np.array([horizons.index(k) for k in d.k]) + (j * len(groups_present) + g_i) * width
                       - 0.4 + width / 2)
                ax.bar(pos, d[metric], width, color=GROUP_COLOURS[g], alpha=0.75 if hatch is None else 0.35,
                       hatch=hatch, edgecolor="k" if hatch else None, lw=0.5,
                       label=f"{g}: {'Q4 by own score' if hatch is None else 'Q4 by displacement'}")
        ax.axhline(1 - alpha, color="k", ls="--", lw=1)
        ax.axhline(q4_identity(1 - alpha), color="0.4", ls=":", lw=1)
        ax.set_xticks(range(len(horizons)), [f"k={k}" for k in horizons])
        ax.set_title(_label(labels, name))
        ax.set_ylim(0, 1.05)
    axes[0, 0].set_ylabel("mean top-quartile coverage")
    axes[0, -1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Top-quartile coverage by motion group (dashed: 1 − α; dotted: (0.9 − 0.75)/0.25)", fontsize=10)
    fig.tight_layout()
    return fig


def quartile_coverage_figure(strata: pd.DataFrame, predictor: str, k: int, alpha: float,
                             labels: Mapping | None = None, rng: np.random.Generator | None = None) -> Figure:
    """Coverage per quartile of the own score and of the true displacement, for one (predictor, k).

    Parameters
    ----------
    strata : pandas.DataFrame
        :func:`egocp.study.quartiles.quartile_coverage` with stratifiers ``"own score"`` and
        ``"displacement"``: ``participant, predictor, k, stratifier, quartile, coverage``.
    predictor : str
    k : int
        Horizon in frames.
    alpha : float
        Target miscoverage (dashed line at 1 - alpha).
    labels, rng
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: per stratifier, bars of the mean over participants at quartiles 1-4 and one
        dot per participant.
    """
    rng = _rng(rng)
    d = strata[(strata.predictor == predictor) & (strata.k == k)]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for j, (stratifier, colour) in enumerate([("own score", "0.6"), ("displacement", "tab:purple")]):
        s = d[d.stratifier == stratifier]
        mean = s.groupby("quartile").coverage.mean()
        pos = mean.index.to_numpy() + (j - 0.5) * 0.38
        ax.bar(pos, mean.to_numpy(), 0.36, color=colour, alpha=0.8, label=f"quartiles of {stratifier}")
        ax.scatter(s.quartile + (j - 0.5) * 0.38 + rng.uniform(-0.08, 0.08, len(s)), s.coverage, s=9, color="k",
                   alpha=0.5, zorder=3)
    ax.axhline(1 - alpha, color="k", ls="--", lw=1)
    ax.set_xticks(*_QUARTILES)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("test coverage")
    ax.set_title(f"{_label(labels, predictor)}, k = {k}: coverage per quartile "
                 f"(bars: mean over {d.participant.nunique()} participant(s), dots: each)", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return fig


def reported_figure(reported: pd.DataFrame, gap: pd.DataFrame, alpha: float, labels: Mapping | None = None,
                    colours: Mapping | None = None, rng: np.random.Generator | None = None) -> Figure:
    """The paper's Q4 against this run's (left); implied against observed test coverage (right).

    Parameters
    ----------
    reported : pandas.DataFrame
        :func:`egocp.study.reported.reported_table1`.
    gap : pandas.DataFrame
        The gap table.
    alpha : float
        Target miscoverage (dashed line at 1 - alpha on the right).
    labels, colours, rng
        See the module docstring; a predictor without a colour is drawn in black.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: left, one scatter per predictor over the evaluations both have, and y = x;
        right, per predictor the paper's implied coverages (grey dots) and this run's (squares).
    """
    colours, rng = _colours(colours, dict.fromkeys(gap.predictor)), _rng(rng)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    shared = merge_reported(reported, gap).dropna(subset=["reported_q4", "q4_own"])
    for name, dd in shared.groupby("predictor", sort=False):
        ax.scatter(dd.reported_q4, dd.q4_own, s=18, alpha=0.8, color=colours.get(name, "k"),
                   label=_label(labels, name))
    ax.plot([0, 1], [0, 1], "k--", lw=1)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("paper's Q4 (EPIC-Fields)")
    ax.set_ylabel("reproduced Q4 (this run)")
    ax.set_title("Per participant × predictor × k")
    if len(shared):
        ax.legend(fontsize=8)
    ax = axes[1]
    names = list(dict.fromkeys(list(reported.predictor) + list(gap.predictor)))
    for x, name in enumerate(names):
        r = reported[reported.predictor == name].implied_coverage
        g = gap[gap.predictor == name].coverage
        ax.scatter(np.full(len(r), x - 0.15) + rng.uniform(-0.06, 0.06, len(r)), r, s=10, color="0.5")
        ax.scatter(np.full(len(g), x + 0.15) + rng.uniform(-0.06, 0.06, len(g)), g, s=10,
                   color=colours.get(name, "k"), marker="s")
    ax.axhline(1 - alpha, color="k", ls="--", lw=1)
    ax.set_xticks(range(len(names)), [_label(labels, n) for n in names])
    ax.set_ylabel("test coverage")
    ax.set_title("Coverage implied by the paper's Q4 vs observed here")
    ax.legend(handles=[Line2D([], [], marker="o", ls="", color="0.5", label="paper: 0.75 + 0.25·Q4"),
                       Line2D([], [], marker="s", ls="", color="k", label="this run: observed c")], fontsize=8)
    fig.tight_layout()
    return fig


def summary_markdown(gap: pd.DataFrame, alpha: float, horizons, data_label: str, score_unit: str,
                     synthetic: bool = False, failed=(), reported: pd.DataFrame | None = None) -> str:
    """The page's summary: a Markdown bullet list of what the numbers say.

    Parameters
    ----------
    gap : pandas.DataFrame
        The gap table.
    alpha : float
        Target miscoverage.
    horizons : list of int
        Horizons in frames, as run.
    data_label : str
        What the data are.
    score_unit : str
        The unit of scores, thresholds and radii (e.g. ``"scene units of 0.5 mm"``).
    synthetic : bool
        Whether the unit comes from the synthetic set's metadata (``score_unit_mm``).
    failed : sequence of str
        Predictors that could not be built (skipped).
    reported : pandas.DataFrame, optional
        :func:`egocp.study.reported.reported_table1`; adds the coverages implied by the paper's values where non-empty.

    Returns
    -------
    str
    """
    resid = (gap.q4_own - gap.q4_identity).abs().max()
    lines = [
        f"- Data: {data_label}; {gap.participant.nunique()} participant(s), predictors "
        f"{', '.join(sorted(set(gap.predictor)))} ({', '.join(sorted(set(gap.backend)))}), horizons {horizons}."
        + (f" Skipped: {', '.join(failed)}." if failed else ""),
        f"- Test coverage over the {len(gap)} evaluations: mean {gap.coverage.mean():.3f} "
        f"(range {gap.coverage.min():.3f}–{gap.coverage.max():.3f}; target {1 - alpha:.2f}).",
        f"- Q4 by own score: mean {gap.q4_own.mean():.3f}, range {gap.q4_own.min():.3f}–{gap.q4_own.max():.3f}; "
        f"it differs from (c − 0.75)/0.25 by at most {resid:.4f}, so it carries no information "
        f"beyond the test coverage.",
        f"- Q4 by camera displacement (the honest top-quartile coverage): mean {gap.q4_displacement.mean():.3f}, "
        f"range {gap.q4_displacement.min():.3f}–{gap.q4_displacement.max():.3f}; "
        f"{int((gap.q4_displacement < 1 - alpha).sum())} of {len(gap)} evaluations below {1 - alpha:.2f}.",
        f"- Units: scores, thresholds and radii are in {score_unit}"
        + (" (`score_unit_mm` in the set's metadata)." if synthetic else "."),
    ]
    if reported is not None and len(reported):
        lines.append(f"- The paper's Q4 values here ({len(reported)}) imply test coverages of "
                     f"{reported.implied_coverage.min():.3f}–{reported.implied_coverage.max():.3f} under the identity.")
    return "\n".join(lines)
