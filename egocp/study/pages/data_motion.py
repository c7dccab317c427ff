"""The motion figures of the data page (``notebooks/00_data.ipynb``): where people walk, how fast
their heads move, whether the world moves like real video, and what that does to coverage.

================================  =========================================================
figure (page label)               function
================================  =========================================================
``fig-trajectories``              :func:`trajectories_figure` (over :func:`draw_kitchen`)
``fig-speeds``                    :func:`speeds_figure`
``fig-real-motion``               :func:`real_motion_figure`
``fig-displacement-coverage``     :func:`displacement_coverage_figure`
================================  =========================================================

Every function takes the table it draws (from :mod:`egocp.study.dataset` and
:mod:`egocp.study.world`) and returns a :class:`matplotlib.figure.Figure`; nothing here saves
or shows a figure. Units, as on the page: lengths in metres (or the data's units where a
reconstruction has no metric scale: pass ``length_unit``), speeds in m/s and deg/s, rotation
errors in degrees, horizons in video frames at :data:`~egocp.data.synthetic.FPS` frames per second.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from egocp.data.synthetic import FPS
from egocp.study.pages import GROUP_COLOURS, group_colours, group_legend
from egocp.study.world import HEAD_WORN_BAND, HEAD_WORN_P90_DEG_S, MOTION_TARGETS

__all__ = ["SOURCE_COLOURS", "GROUP_BANDS", "draw_kitchen", "trajectories_figure", "speeds_figure",
           "real_motion_figure", "displacement_coverage_figure"]

#: Colour of each row group of the motion tables: the motion groups, and black for real trajectories.
SOURCE_COLOURS = {**GROUP_COLOURS, "real": "k"}

#: Target band of the median angular speed of each group [deg/s] (shaded in :func:`real_motion_figure`).
GROUP_BANDS = {g: MOTION_TARGETS[g]["angular_median"] for g in ("High", "Low")}



# -- where people walk -----------------------------------------------------------------------

def draw_kitchen(ax, kitchen, scale: float = 1e-3) -> None:
    """Draw a kitchen's footprint on ``ax``: the room, its furniture and (crosses) its stations.

    Floor-standing boxes are dark, wall-hung ones (``lo[2] > 1`` mm) pale; metal grey, wood tan.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    kitchen : egocp.data.synthetic.Kitchen
        Room bounds, boxes and stations in millimetres.
    scale : float
        Plot units per millimetre (``1e-3``: metres).
    """
    from matplotlib.patches import Rectangle

    lo, hi = np.array(kitchen.room_lo) * scale, np.array(kitchen.room_hi) * scale
    ax.add_patch(Rectangle(lo[:2], *(hi - lo)[:2], fill=False, lw=1.2, color="k"))
    for b in kitchen.boxes:
        blo, bhi = np.array(b.lo) * scale, np.array(b.hi) * scale
        on_floor = b.lo[2] <= 1.0
        colour = "0.55" if "metal" in b.side else ("tan" if "wood" in b.side else "0.7")
        ax.add_patch(Rectangle(blo[:2], *(bhi - blo)[:2], facecolor=colour,
                               alpha=0.6 if on_floor else 0.25, edgecolor="0.3", lw=0.5))
    st = np.array([s.stand for s in kitchen.stations]) * scale
    ax.plot(st[:, 0], st[:, 1], "kx", ms=4, mew=1)


def trajectories_figure(paths: pd.DataFrame, groups: Mapping, kitchen=None, length_unit: str = "m",
                        fps: float = FPS, share: bool = True):
    """Top-down camera paths, one panel per participant, over the kitchen's furniture.

    Parameters
    ----------
    paths : pandas.DataFrame
        :func:`egocp.study.dataset.first_video_paths`: ``participant, video, x, y`` (plot units), one video per
        participant, one row per registered frame.
    groups : dict of str to str
        Participant -> motion group: the path's colour (black where unknown).
    kitchen : egocp.data.synthetic.Kitchen, optional
        Drawn under each path (millimetres, shown in metres) with :func:`draw_kitchen`.
    length_unit : str
        Unit of ``x`` and ``y`` for the axis labels.
    fps : float
        Frame rate: a title gives the video's registered frames as seconds.
    share : bool
        Whether the panels share their axes (true for one kitchen).

    Returns
    -------
    matplotlib.figure.Figure
        Up to four panels a row (unused ones hidden); a start dot at the first frame; a legend.
    """
    import matplotlib.pyplot as plt

    pids = list(dict.fromkeys(paths.participant))
    ncols = min(4, len(pids))
    nrows = int(np.ceil(len(pids) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 2.9 * nrows), squeeze=False,
                             sharex=share, sharey=share)
    for ax, pid in zip(axes.flat, pids):
        rows = paths[paths.participant == pid]
        xy = rows[["x", "y"]].to_numpy()
        if kitchen is not None:
            draw_kitchen(ax, kitchen, 1e-3)                 # the scene is in mm
        ax.plot(xy[:, 0], xy[:, 1], "-", lw=0.7, color=GROUP_COLOURS.get(groups.get(pid), "k"))
        ax.plot(*xy[0], "o", ms=4, color="k")
        ax.set_aspect("equal")
        ax.set_title(f"{rows.video.iloc[0]} ({groups.get(pid)}, {len(rows) / fps:.0f} s)", fontsize=9)
        ax.set_xlabel(f"x [{length_unit}]")
        ax.set_ylabel(f"y [{length_unit}]")
    for ax in list(axes.flat)[len(pids):]:
        ax.axis("off")
    handles = group_legend(suffix=" group")
    handles.append(plt.Line2D([], [], marker="o", ls="", color="k", label="start"))
    if kitchen is not None:
        handles.append(plt.Line2D([], [], marker="x", ls="", color="k", label="station"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    fig.suptitle("Top-down camera trajectories, first video of each participant")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


# -- how fast heads move ---------------------------------------------------------------------

def speeds_figure(speeds: pd.DataFrame, participants: Sequence[str], groups: Mapping,
                  speed_unit: str = "m/s", glance_deg_s: float = 300.0):
    """Box plots of translational (top) and angular (bottom) head speed per participant.

    Parameters
    ----------
    speeds : pandas.DataFrame
        :func:`egocp.study.dataset.step_speeds`: ``participant, speed_m_s`` (``speed_unit``)
        and ``angular_deg_s`` (deg/s), one row per step between adjacent registered frames.
    participants : sequence of str
        The boxes, left to right.
    groups : dict of str to str
        Participant -> motion group: the box's colour.
    speed_unit : str
        Unit of ``speed_m_s`` for the axis label.
    glance_deg_s : float
        A dashed reference line on the angular panel [deg/s].

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the participant axis.
    """
    import matplotlib.pyplot as plt

    pids = list(participants)
    fig, axes = plt.subplots(2, 1, figsize=(max(6, 0.7 * len(pids) + 2), 7), sharex=True)
    for ax, col, label in [(axes[0], "speed_m_s", f"translational speed [{speed_unit}]"),
                           (axes[1], "angular_deg_s", "angular speed [deg/s]")]:
        values = [speeds.loc[speeds.participant == pid, col].to_numpy() for pid in pids]
        bp = ax.boxplot(values, patch_artist=True, widths=0.6,
                        flierprops=dict(marker=".", ms=2, alpha=0.3, mec="0.4"),
                        medianprops=dict(color="k"))
        for box, colour in zip(bp["boxes"], group_colours(pids, groups, "0.8")):
            box.set_facecolor(colour)
            box.set_alpha(0.6)
        ax.set_ylabel(label)
    axes[1].axhline(glance_deg_s, ls="--", lw=0.8, color="k")
    axes[1].text(0.6, glance_deg_s + 5, f"{glance_deg_s:g} deg/s", fontsize=8, va="bottom")
    axes[1].set_xticks(range(1, len(pids) + 1), pids)
    axes[1].set_xlabel("participant")
    axes[0].legend(handles=group_legend(alpha=0.6), loc="upper right")
    axes[0].set_title("Head speed between adjacent registered frames (30 fps)")
    fig.tight_layout()
    return fig


# -- does the world move like real video? ----------------------------------------------------

def real_motion_figure(motion: pd.DataFrame, horizons: Sequence[int]):
    """Angular speed per source (left), const-vel rotation error by horizon (middle) and
    rho(displacement, const-vel score) by horizon (right).

    Parameters
    ----------
    motion : pandas.DataFrame
        :func:`egocp.study.world.motion_comparison`: ``source, group`` (``"High"``, ``"Low"`` or
        ``"real"``), ``angular_median, angular_p90`` [deg/s], ``cv_rot_median_<k>`` [deg] and
        ``rho_displacement_score_<k>`` (Spearman; the panel is left out where absent) for every k
        of ``horizons``.
    horizons : sequence of int
        Horizons k [frames] of the right panels.

    Returns
    -------
    matplotlib.figure.Figure
        Left: bars of the median (dark) and p90 (pale) with the groups' target bands for the median
        (:data:`GROUP_BANDS`) and the head-worn band for the p90 (hatched, [0.5x, 2x] of
        :data:`~egocp.study.world.HEAD_WORN_P90_DEG_S`); right: one line per source, the real ones
        bold and labelled.
    """
    import matplotlib.pyplot as plt

    with_rho = all(f"rho_displacement_score_{k}" in motion for k in horizons)
    colours = [SOURCE_COLOURS.get(g, "0.6") for g in motion.group]
    ratios = [1.6, 1, 1] if with_rho else [1.6, 1]
    fig, axes = plt.subplots(1, len(ratios), figsize=(6.5 * sum(ratios) / 1.3, 4.2),
                             gridspec_kw={"width_ratios": ratios})
    ax = axes[0]
    x = np.arange(len(motion))
    ax.bar(x, motion.angular_p90, color=colours, alpha=0.3, label="p90")
    ax.bar(x, motion.angular_median, color=colours, alpha=0.85, label="median")
    for g, (lo, hi) in GROUP_BANDS.items():
        ax.axhspan(lo, hi, color=GROUP_COLOURS[g], alpha=0.07, lw=0)
    lo, hi = (f * HEAD_WORN_P90_DEG_S for f in HEAD_WORN_BAND)
    ax.axhspan(lo, hi, fill=False, hatch="..", edgecolor="0.75", lw=0, label="head-worn p90 band")
    ax.axhline(HEAD_WORN_P90_DEG_S, color="k", lw=0.8, ls=":")
    ax.set_xticks(x, [s if len(s) < 12 else s.split(" (")[0] for s in motion.source], rotation=60, ha="right",
                  fontsize=8)
    ax.set_ylabel("angular speed [deg/s]")
    ax.set_title("Angular speed (bars: median, pale: p90; dotted: head-worn p90)", fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
    panels = [(axes[1], "cv_rot_median", "const-vel rotation error, median [deg]",
               "Constant-velocity error grows with the horizon")]
    if with_rho:
        panels.append((axes[2], "rho_displacement_score", "Spearman rho(displacement, const-vel score)",
                       "Does the displacement rank the score?"))
    for ax, col, ylabel, title in panels:
        for r in motion.itertuples():
            ys = [getattr(r, f"{col}_{k}") for k in horizons]
            real = r.group == "real"
            ax.plot(horizons, ys, marker="o", ms=3, lw=1.5 if real else 0.8, color=SOURCE_COLOURS.get(r.group, "0.6"),
                    alpha=1.0 if real else 0.6, ls="-" if not real else "--", label=r.source if real else None)
        ax.set_xlabel("horizon k [frames]")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
    if with_rho:
        axes[2].axhline(0.0, color="k", lw=0.6)
    if (motion.group == "real").any():   # the real trajectories, where the real-data folder has them
        axes[1].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def displacement_coverage_figure(coverage: pd.DataFrame, horizons: Sequence[int] = (10, 30),
                                 target: float = 0.9):
    """Standard CP's coverage by displacement quartile, one panel per horizon, one line per source.

    Parameters
    ----------
    coverage : pandas.DataFrame
        :func:`egocp.study.world.displacement_coverage_table`: ``source, k, Q1, Q2, Q3, Q4``
        (coverage, fractions). Sources named ``"synthetic <group>"`` take their group's
        colour (solid); the others are real trajectories (black, dashed).
    horizons : sequence of int
        The panels' horizons k [frames].
    target : float
        The nominal coverage ``1 - alpha`` (dotted line).

    Returns
    -------
    matplotlib.figure.Figure
        Panels sharing the coverage axis; the last one carries the legend.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(horizons), figsize=(11, 3.6), sharey=True, squeeze=False)
    axes = axes[0]
    for ax, k in zip(axes, horizons):
        for r in coverage[coverage.k == k].itertuples():
            group = r.source.split()[-1] if r.source.startswith("synthetic") else "real"
            ax.plot([1, 2, 3, 4], [r.Q1, r.Q2, r.Q3, r.Q4], marker="o", ms=4, color=SOURCE_COLOURS.get(group, "0.5"),
                    ls="-" if group != "real" else "--", label=r.source)
        ax.axhline(target, color="k", lw=0.8, ls=":")
        ax.set_xticks([1, 2, 3, 4], ["Q1 (slowest)", "Q2", "Q3", "Q4 (fastest)"])
        ax.set_title(f"k = {k}")
        ax.set_xlabel("displacement quartile")
    axes[0].set_ylabel("coverage (mean over splits)")
    axes[-1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig
