"""The participant page of page 01: one participant's coverage per quartile, its scores with
the CP threshold, and its test trajectory with the missed frames.

=============================  ============================================================
figure (page label)            function
=============================  ============================================================
``fig-page-quartiles``         :func:`page_quartiles_figure`
``fig-page-scores``            :func:`page_scores_figure`
``fig-page-trajectory``        :func:`page_trajectory_figure`
=============================  ============================================================

Every function takes the rows it draws (``strata``: :func:`egocp.study.quartiles.quartile_coverage`;
``rows``: one evaluation's anchors from :func:`egocp.study.tables.gap.within_participant_regions`)
and returns a :class:`matplotlib.figure.Figure`; none saves or shows it. Coverages are fractions
in [0, 1]; scores and thresholds in the data's length unit; horizons ``k`` in video frames.
``labels`` (``{predictor: label}``) names the predictors, ``colours`` (``{predictor: colour}``,
:func:`egocp.study.pages.predictor_colours`) colours them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from egocp.study.pages import predictor_colours

__all__ = ["page_quartiles_figure", "page_scores_figure", "page_trajectory_figure"]

_QUARTILES = ([1, 2, 3, 4], ["Q1", "Q2", "Q3", "Q4"])


def _label(labels: Mapping | None, name: str) -> str:
    return (labels or {}).get(name, name)


def _colours(colours: Mapping | None, names) -> dict:
    return dict(colours) if colours is not None else predictor_colours(names)


def page_quartiles_figure(strata: pd.DataFrame, participant: str, k: int, alpha: float,
                          predictors: Sequence | None = None, labels: Mapping | None = None,
                          colours: Mapping | None = None) -> Figure:
    """One participant's coverage per quartile of its own score (left) and of the displacement (right).

    Parameters
    ----------
    strata : pandas.DataFrame
        As :func:`quartile_coverage_figure`.
    participant : str
    k : int
        Horizon in frames.
    alpha : float
        Target miscoverage (dashed line at 1 - alpha).
    predictors : sequence of str, optional
        The bars in each quartile, in order; default those of ``strata``.
    labels, colours
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (shared y), one bar per predictor at each quartile 1-4.
    """
    predictors = list(dict.fromkeys(strata.predictor)) if predictors is None else list(predictors)
    colours = _colours(colours, predictors)
    d = strata[(strata.participant == participant) & (strata.k == k)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    width = 0.8 / len(predictors)
    for ax, stratifier in zip(axes, ["own score", "displacement"]):
        for j, name in enumerate(predictors):
            s = d[(d.stratifier == stratifier) & (d.predictor == name)]
            ax.bar(s.quartile - 0.4 + (j + 0.5) * width, s.coverage, width, color=colours[name], alpha=0.8,
                   label=_label(labels, name))
        ax.axhline(1 - alpha, color="k", ls="--", lw=1)
        ax.set_xticks(*_QUARTILES)
        ax.set_ylim(0, 1.05)
        ax.set_title(f"quartiles of {'the own score' if stratifier == 'own score' else 'camera displacement'}")
    axes[0].set_ylabel("test coverage")
    axes[1].legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{participant}, k = {k}: coverage per quartile", fontsize=10)
    fig.tight_layout()
    return fig


def _cell_name(rows: pd.DataFrame, labels: Mapping | None) -> str:
    """``"<participant>, <predictor label>, k = <k>"`` of one evaluation's rows."""
    return f"{rows.participant.iloc[0]}, {_label(labels, rows.predictor.iloc[0])}, k = {int(rows.k.iloc[0])}"


def page_scores_figure(rows: pd.DataFrame, unit_mm: float | None = None, score_unit: str = "scene units",
                       labels: Mapping | None = None) -> Figure:
    """Histograms of one evaluation's calibration and test scores with its CP threshold.

    Parameters
    ----------
    rows : pandas.DataFrame
        The anchors of one (participant, predictor, k) from
        :func:`egocp.study.tables.gap.within_participant_regions`: ``role, score_geodesic,
        threshold, covered``.
    unit_mm : float, optional
        Millimetres per scene unit: the threshold's legend entry then gives it in mm too.
    score_unit : str
        The score's unit for the x label (e.g. ``"scene units of 0.5 mm"``).
    labels
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One axes, log-scaled x: two step histograms (calibration, test) over 60 geometric bins
        and the threshold as a dashed vertical line; the legend's title is the test coverage.
    """
    q_hat = float(rows.threshold.iloc[0])
    score = rows.score_geodesic
    bins = np.geomspace(max(score[score > 0].min(), 1e-3), score.max() * 1.01, 60)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for split, colour in (("calibration", "0.5"), ("test", "tab:orange")):
        ax.hist(score[rows.role == split].clip(lower=bins[0]), bins=bins, histtype="step", lw=1.5, color=colour,
                label=f"{split} ({int((rows.role == split).sum())} frames)")
    ax.axvline(q_hat, color="k", ls="--", lw=1.2, label=f"CP threshold {q_hat:.0f}"
               + (f" (≈ {q_hat * unit_mm:.0f} mm)" if unit_mm is not None else ""))
    ax.set_xscale("log")
    ax.set_xlabel(f"geodesic score (≈ centre error in {score_unit})")
    ax.set_ylabel("frames")
    ax.set_title(f"{_cell_name(rows, labels)}: scores and the CP threshold", fontsize=10)
    test = rows[rows.role == "test"]
    ax.legend(fontsize=8, loc="upper left", title=f"test coverage {test.covered.mean():.3f}", title_fontsize=8)
    fig.tight_layout()
    return fig


def page_trajectory_figure(rows: pd.DataFrame, length_scale: float = 1.0, length_unit: str = "COLMAP units",
                           shared_frame: bool = False, labels: Mapping | None = None) -> Figure:
    """Top view of one evaluation's test-half camera centres, missed frames marked.

    Parameters
    ----------
    rows : pandas.DataFrame
        As :func:`page_scores_figure` (only ``role == "test"`` rows are drawn), with
        ``video, true_cx, true_cy`` (the target frame's camera centre, data units).
    length_scale : float
        Data units to ``length_unit`` (e.g. ``unit_mm * 1e-3`` for metres).
    length_unit : str
        The axes' unit.
    shared_frame : bool
        True where every video shares one world frame (the synthetic kitchen): one panel.
        Otherwise (EPIC-Fields: a COLMAP frame and scale per video) one panel per video.
    labels
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        One row of axes (equal aspect), each with the path in grey, covered frames in blue and
        missed ones in red, titled ``"<videos>: <missed> of <n> missed"``.
    """
    test = rows[rows.role == "test"]
    videos = list(dict.fromkeys(test.video))
    panels = [videos] if shared_frame else [[v] for v in videos]
    fig, axes = plt.subplots(1, len(panels), figsize=(max(5.5, 4.2 * len(panels)), 4.6), squeeze=False)
    for ax, group in zip(axes[0], panels):
        for vid in group:
            xy = test.loc[test.video == vid, ["true_cx", "true_cy"]].to_numpy() * length_scale
            ax.plot(xy[:, 0], xy[:, 1], "-", lw=0.5, color="0.75", zorder=1)
        v = test[test.video.isin(group)]
        xy, ok = v[["true_cx", "true_cy"]].to_numpy() * length_scale, v.covered.to_numpy(bool)
        ax.scatter(xy[ok, 0], xy[ok, 1], s=3, color="tab:blue", label="covered", zorder=2)
        ax.scatter(xy[~ok, 0], xy[~ok, 1], s=14, color="tab:red", label="missed", zorder=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{', '.join(group)}: {int((~ok).sum())} of {len(v)} missed", fontsize=9)
        ax.set_xlabel(f"x [{length_unit}]")
        ax.set_ylabel(f"y [{length_unit}]")
    axes[0, 0].legend(fontsize=8, markerscale=2)
    fig.suptitle(f"{_cell_name(rows, labels)}: test-half camera centres (target frames i + k), top view",
                 fontsize=10)
    fig.tight_layout()
    return fig
