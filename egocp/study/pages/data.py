"""The data page (``notebooks/00_data.ipynb``): its tables and sentences, the visual predictors'
fallbacks, the world's checks, the motion-group rule and the page's summary.

Its other figures are in :mod:`egocp.study.pages.data_motion` (trajectories, head speeds,
synthetic vs real motion, coverage by displacement) and :mod:`egocp.study.pages.data_frames`
(easy and hard frames, sharpness, depth, registration gaps); the data's facts (groups,
lengths, kitchen, the first videos' paths) in :mod:`egocp.study.dataset`. Those names are
also reachable here, where the notebook calls them.

Every figure function takes the tables it draws and returns a
:class:`matplotlib.figure.Figure`, made with :mod:`matplotlib.pyplot` so that a notebook's
``show`` displays it inline; nothing here saves or shows a figure. The text functions return
the sentences (plain text or Markdown) that the page chooses from its numbers.

The statistics come from elsewhere: speeds, gaps and sharpness from
:mod:`egocp.study.dataset`, motion statistics, coverage by displacement, predictor accuracy
and the world's checks from :mod:`egocp.study.world`, the motion-group rule from
:func:`egocp.study.protocol.motion_groups`.

Units, as on the page: median scores in score units (≈ mm at k = 10), fallbacks as
fractions of anchors, horizons in video frames.

==================================  =========================================================
figure (page label)                 function
==================================  =========================================================
``fig-fallback-causes``             :func:`fallback_causes_figure` (:func:`fallback_summary`)
``fig-motion-groups``               :func:`motion_groups_figure` (:func:`motion_group_table`)
==================================  =========================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from egocp.study.dataset import video_length
from egocp.study.pages import GROUP_COLOURS, group_legend

# re-exported for the notebooks (00_data calls them as plots.<name>)
from egocp.study.dataset import first_video_paths, world_facts  # noqa: F401
from egocp.study.pages.data_frames import (depth_figure, frame_grid_figure, gaps_figure,  # noqa: F401
                                           gaps_per_participant, sharpness_figure)
from egocp.study.pages.data_motion import (GROUP_BANDS, SOURCE_COLOURS, displacement_coverage_figure,  # noqa: F401
                                           draw_kitchen, real_motion_figure, speeds_figure, trajectories_figure)

__all__ = ["fallback_summary", "overview_table", "source_sentence", "fallback_causes_figure", "checks_sentence",
           "checks_view", "motion_group_table", "motion_groups_figure", "agreement_sentence", "summary_markdown"]


# -- loading ---------------------------------------------------------------------------------

def overview_table(dataset: Mapping, groups: Mapping, lengths: Mapping | None = None) -> pd.DataFrame:
    """One row per participant: its group, number of videos, registered and video frames.

    Parameters
    ----------
    dataset : dict of str to Participant
    groups : dict of str to str
        Participant -> ``"High"`` or ``"Low"`` (missing: ``None``).
    lengths : dict of str to int, optional
        Video id -> number of video frames (:func:`egocp.study.dataset.synthetic_lengths`);
        without it a video's length is its last registered frame.

    Returns
    -------
    pandas.DataFrame
        ``participant, group, videos, registered frames, video frames`` (counts).
    """
    return pd.DataFrame([
        {"participant": pid, "group": groups.get(pid), "videos": len(p.videos),
         "registered frames": p.n_frames,
         "video frames": sum(video_length(v, lengths) for v in p.videos)}
        for pid, p in dataset.items()
    ])


def source_sentence(root, meta: Mapping | None, unit_mm: float | None = None) -> str:
    """Which data the page shows: synthetic (its generator and unit) or EPIC-Fields.

    Parameters
    ----------
    root : str or Path
        The data's folder.
    meta : dict or None
        The synthetic set's metadata; ``None`` for EPIC-Fields data.
    unit_mm : float, optional
        Millimetres per scene (and score) unit of the synthetic set.
    """
    if meta is not None:
        return (f"synthetic data from {root}; generator {meta['generator_version']}, "
                f"one scene/score unit = {unit_mm:g} mm")
    return f"EPIC-Fields data from {root}; lengths in COLMAP units (arbitrary per video)"



# -- fallbacks -------------------------------------------------------------------------------

def fallback_summary(anchors: pd.DataFrame, horizons) -> tuple:
    """The visual predictors' accuracy and fallbacks, from the per-anchor table.

    Returns
    -------
    tuple of pandas.DataFrame
        ``(accuracy, by_cause, causes)``: :func:`egocp.study.world.predictor_accuracy` per
        (predictor, k); the fallback fraction by cause per (predictor, k) over all
        participants (causes that never occur left out); and the fractions per (predictor,
        participant, k) (:func:`egocp.study.anchors.fallback_overview`).
    """
    from egocp.predictors import FALLBACK_CAUSES
    from egocp.study.anchors import fallback_overview
    from egocp.study.world import predictor_accuracy

    by_cause = fallback_overview(anchors, horizons).set_index(["predictor", "k"])[["fallback", *FALLBACK_CAUSES]]
    return (predictor_accuracy(anchors), by_cause.loc[:, (by_cause != 0).any()],
            fallback_overview(anchors, horizons, by_participant=True))


def fallback_causes_figure(by_cause: pd.DataFrame):
    """Stacked bars of the visual predictors' fallback rates by cause, per (predictor, k).

    Parameters
    ----------
    by_cause : pandas.DataFrame
        Indexed by ``(predictor, k)``; a column per cause (fraction of anchors, see
        :data:`egocp.predictors.FALLBACK_CAUSES`) and optionally ``fallback`` (their total).
        The ``const-vel`` rows and the ``fallback`` column are not drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One bar per (predictor, k) in percent of anchors, a segment per cause.
    """
    import matplotlib.pyplot as plt

    visual = by_cause.drop(index="const-vel", level=0, errors="ignore").drop(columns="fallback", errors="ignore")
    fig, ax = plt.subplots(figsize=(max(6, 0.8 * len(visual) + 2), 3.6))
    bottom = np.zeros(len(visual))
    labels = [f"{p}\nk={k}" for p, k in visual.index]
    for cause in visual.columns:
        ax.bar(labels, 100 * visual[cause], bottom=bottom, label=cause)
        bottom += 100 * visual[cause].to_numpy()
    ax.set_ylabel("fallbacks [% of anchors]")
    ax.set_title("Where the visual predictors fell back to const-vel, and why")
    if len(visual.columns):
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# -- checks ----------------------------------------------------------------------------------

def _failed(checks: pd.DataFrame) -> pd.Series:
    return checks.ok == False  # noqa: E712  (ok may be None: not a failure)


def checks_sentence(checks: pd.DataFrame) -> str:
    """How many of the world's checks pass (:func:`egocp.study.world.world_checks`), e.g.
    ``"7 of 8 checks pass; 1 fail:"``."""
    n_bad = int(_failed(checks).sum())
    return f"{len(checks) - n_bad} of {len(checks)} checks pass" + (f"; {n_bad} fail:" if n_bad else "")


def checks_view(checks: pd.DataFrame) -> pd.DataFrame:
    """The rows of the failed checks, or, where none failed, ``size`` and ``all`` per check."""
    failed = _failed(checks)
    return checks.loc[failed] if failed.any() else checks.groupby("check").ok.agg(["size", "all"])


# -- the motion-group rule -------------------------------------------------------------------

def motion_group_table(rule: pd.DataFrame, groups: Mapping) -> pd.DataFrame:
    """The rule's groups beside the metadata's.

    Parameters
    ----------
    rule : pandas.DataFrame
        :func:`egocp.study.protocol.motion_groups`: ``participant, median_calibration_score, group``.
    groups : dict of str to str
        Participant -> group recorded in the metadata.

    Returns
    -------
    pandas.DataFrame
        ``participant, group`` (metadata), ``median_score`` (the rule's, ≈ mm),
        ``rule_group`` and ``agree`` (bool).
    """
    table = pd.DataFrame({"participant": rule.participant, "group": rule.participant.map(groups),
                          "median_score": rule.median_calibration_score, "rule_group": rule.group})
    table["agree"] = table.group == table.rule_group
    return table


def motion_groups_figure(group_table: pd.DataFrame, threshold: float = 50.0):
    """Bars of each participant's median const-vel score against the rule's threshold.

    Parameters
    ----------
    group_table : pandas.DataFrame
        :func:`motion_group_table`: ``participant, group, median_score, agree``. A bar has
        its metadata group's colour and is hatched where the rule disagrees.
    threshold : float
        The rule's threshold (dashed line), in score units (≈ mm at k = 10).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    n = len(group_table)
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * n + 2), 3.8))
    bars = ax.bar(group_table.participant, group_table.median_score,
                  color=[GROUP_COLOURS.get(g, "0.6") for g in group_table.group], alpha=0.8)
    for bar, ok in zip(bars, group_table.agree):
        if not ok:
            bar.set_hatch("//")
            bar.set_edgecolor("k")
    ax.axhline(threshold, color="k", ls="--", lw=1)
    ax.text(n - 0.5, threshold + 1, f"rule: High if > {threshold:g}", ha="right", va="bottom", fontsize=8)
    ax.set_ylim(0, 1.3 * np.nanmax([group_table.median_score.max(), 60.0]))
    ax.set_xlabel("participant")
    ax.set_ylabel("median geodesic score (≈ mm)")
    ax.set_title("Const-vel, k = 10: median score over each participant's calibration half")
    ax.legend(handles=group_legend(alpha=0.8, suffix=" (metadata)"), loc="upper center", ncol=2)
    fig.tight_layout()
    return fig


def agreement_sentence(group_table: pd.DataFrame) -> str:
    """For how many participants the rule agrees with the metadata, and which it does not."""
    disagree = group_table.loc[~group_table.agree, "participant"].tolist()
    return (f"rule agrees with the metadata for {int(group_table.agree.sum())} of "
            f"{len(group_table)} participants" + (f"; disagrees for {disagree}" if disagree else ""))


# -- summary ---------------------------------------------------------------------------------

def _span(values: pd.Series, fmt: str) -> str:
    return f"{values.min():{fmt}}-{values.max():{fmt}}"


def _head_worn_lines(motion: pd.DataFrame) -> list:
    """The bullet that holds the participants' p90 angular speed and rho(displacement, const-vel
    score) at k = 10 against the real trajectories (none where ``motion`` has no participant or
    no rho column)."""
    from egocp.study.world import HEAD_WORN_BAND, HEAD_WORN_P90_DEG_S, HEAD_WORN_REFERENCE, REAL_TRAJECTORIES

    synth, real = motion[motion.group != "real"], motion[motion.group == "real"]
    if not len(synth) or "rho_displacement_score_10" not in motion:
        return []
    lo, hi = (f * HEAD_WORN_P90_DEG_S for f in HEAD_WORN_BAND)
    inside = synth.angular_p90.between(lo, hi)
    text = (f"- **Against real head motion.** The participants' p90 angular speed spans {_span(synth.angular_p90, '.0f')} "
            f"deg/s ({int(inside.sum())} of {len(synth)} within [{HEAD_WORN_BAND[0]:g}x, {HEAD_WORN_BAND[1]:g}x] of "
            f"{REAL_TRAJECTORIES[HEAD_WORN_REFERENCE][0]}'s {HEAD_WORN_P90_DEG_S:.1f}, i.e. {lo:.1f}-{hi:.1f}); "
            f"rho(displacement, const-vel score) at k = 10 spans {_span(synth.rho_displacement_score_10, '.2f')}")
    if len(real):
        text += "; on the real trajectories " + ", ".join(
            f"{r.source} {r.rho_displacement_score_10:.2f} (p90 {r.angular_p90:.0f} deg/s)" for r in real.itertuples())
    return [text + "."]


def summary_markdown(group_table: pd.DataFrame, motion: pd.DataFrame, coverage: pd.DataFrame,
                     accuracy: pd.DataFrame, checks: pd.DataFrame, horizon: int) -> str:
    """The page's summary: one Markdown bullet per finding, each chosen by the numbers.

    Parameters
    ----------
    group_table : pandas.DataFrame
        :func:`motion_group_table` (median scores ≈ mm).
    motion : pandas.DataFrame
        :func:`egocp.study.world.motion_comparison` (``angular_median`` in deg/s).
    coverage : pandas.DataFrame
        :func:`egocp.study.world.displacement_coverage_table` (the k = 10 rows are reported).
    accuracy : pandas.DataFrame
        :func:`egocp.study.world.predictor_accuracy` (fallback fraction, ``rot_median_deg``).
    checks : pandas.DataFrame
        :func:`egocp.study.world.world_checks`.
    horizon : int
        The horizon k [frames] at which the visual predictors' fallbacks are reported.

    Returns
    -------
    str
        Markdown bullets: motion groups (where both groups have scores), head motion (where
        there are High rows), coverage by motion (where there are k = 10 rows), one per visual
        predictor at ``horizon``, and the checks.
    """
    g = group_table.dropna(subset=["median_score"])
    hi, lo = g[g.group == "High"].median_score, g[g.group == "Low"].median_score
    order = g.sort_values("median_score", ascending=False).participant.tolist()
    lines = []
    if len(hi) and len(lo):
        lines.append(f"- **Motion groups.** The rule (median const-vel score at k = 10 on the calibration half > 50) "
                     f"{'agrees with' if g.agree.all() else 'disagrees with'} the generator's groups for "
                     f"{int(g.agree.sum())} of {len(g)} participants; High medians span {_span(hi, '.1f')}, "
                     f"Low {_span(lo, '.1f')} (the paper: 70.9-141.1 and 8.0-34.5), and the hardest three are "
                     f"{', '.join(order[:3])} (the paper: P06, P08, P07).")
    speed = {grp: motion[motion.group == grp].angular_median for grp in ("High", "Low", "real")}
    if len(speed["High"]):
        lines.append(f"- **Head motion.** High participants turn at a median {_span(speed['High'], '.0f')} deg/s, "
                     f"Low ones at {_span(speed['Low'], '.0f')} deg/s"
                     + (f"; the real handheld sequences at {_span(speed['real'], '.0f')} deg/s."
                        if len(speed["real"]) else "."))
    lines.extend(_head_worn_lines(motion))
    c10 = coverage[coverage.k == 10].set_index("source")
    if len(c10):
        worst = c10[["Q1", "Q2", "Q3", "Q4"]].idxmin(axis=1)
        lines.append("- **Coverage by motion (k = 10, exchangeable split).** " + "; ".join(
            f"{s}: lowest in {worst[s]} ({c10.loc[s, worst[s]]:.2f}), marginal {c10.loc[s, 'marginal']:.2f}"
            for s in c10.index) + ".")
    for r in accuracy[accuracy.predictor != "const-vel"].itertuples():
        if r.k == horizon:
            lines.append(f"- **{r.predictor}** ({r.backend}) fell back on {r.fallback:.1%} of anchors at k = {r.k} "
                         f"(median rotation error {r.rot_median_deg:.2f} deg where it did not).")
    failed = checks[_failed(checks)]
    lines.append(f"- **Checks.** {len(checks) - len(failed)} of {len(checks)} targets of the world are met"
                 + (": " + "; ".join(f"{r.check} for {r.subject} ({r.value:.3g}, target {r.target})"
                                     for r in failed.itertuples()) if len(failed) else "."))
    return "\n".join(lines)
