"""The figures and page text of ``notebooks/00_data.ipynb`` (the data section).

Every figure function takes the tables it draws and returns a
:class:`matplotlib.figure.Figure`, made with :mod:`matplotlib.pyplot` so that a notebook's
``show`` displays it inline; nothing here saves or shows a figure. The text functions return
the sentences (plain text or Markdown) that the page chooses from its numbers.

The statistics come from elsewhere: speeds, gaps and sharpness from
:mod:`egocp.study.dataset`, motion statistics, coverage by displacement, predictor accuracy
and the world's checks from :mod:`egocp.study.world`, the motion-group rule from
:func:`egocp.study.experiments.motion_groups`.

Units, as on the page: lengths in metres (or the data's units where a reconstruction has
no metric scale: pass ``length_unit``), speeds in m/s and deg/s, rotation errors in
degrees, time in video frames at :data:`~egocp.data.synthetic.FPS` frames per second.

==================================  =========================================================
figure (page label)                 function
==================================  =========================================================
``fig-trajectories``                :func:`trajectories_figure` (:func:`first_video_paths`)
``fig-speeds``                      :func:`speeds_figure`
``fig-real-motion``                 :func:`real_motion_figure`
``fig-displacement-coverage``       :func:`displacement_coverage_figure`
``fig-fallback-causes``             :func:`fallback_causes_figure`
``fig-motion-groups``               :func:`motion_groups_figure` (:func:`motion_group_table`)
``fig-frames-easy``, ``-hard``      :func:`frame_grid_figure`
``fig-sharpness-speed``             :func:`sharpness_figure`
``fig-depth``                       :func:`depth_figure`
``fig-gaps``                        :func:`gaps_figure` (:func:`gaps_per_participant`)
==================================  =========================================================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from egocp.study import dataset as summary
from egocp.data.synthetic import FPS
from egocp.study.pages import GROUP_COLOURS

__all__ = [
    "SOURCE_COLOURS", "GROUP_BANDS", "world_facts", "fallback_summary", "overview_table", "source_sentence", "first_video_paths", "draw_kitchen",
    "trajectories_figure", "speeds_figure", "real_motion_figure", "displacement_coverage_figure",
    "fallback_causes_figure", "checks_sentence", "checks_view", "motion_group_table", "motion_groups_figure",
    "agreement_sentence", "frame_grid_figure", "sharpness_figure", "depth_figure", "gaps_per_participant",
    "gaps_figure", "summary_markdown",
]

def world_facts(meta: Mapping | None, participants) -> tuple:
    """The data's motion groups, video lengths and kitchen, as the page draws them.

    Parameters
    ----------
    meta : dict or None
        The synthetic set's metadata; None for EPIC-Fields data (groups then by the paper's
        :data:`~egocp.data.synthetic.HIGH_GROUP`, no lengths, no kitchen).
    participants : iterable of str

    Returns
    -------
    tuple
        ``(groups, lengths, kitchen)``: ``{participant: "High" | "Low"}``, ``{video: frames}``
        or None, a :class:`~egocp.data.synthetic.Kitchen` or None.
    """
    from egocp.data.synthetic import HIGH_GROUP, Kitchen

    if meta is None:
        return {pid: ("High" if pid in HIGH_GROUP else "Low") for pid in participants}, None, None
    return ({pid: info["group"] for pid, info in meta["participants"].items()}, summary.synthetic_lengths(meta),
            Kitchen.from_json(meta["scene"]))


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


#: Colour of each row group of the motion tables: the motion groups, and black for real trajectories.
SOURCE_COLOURS = {**GROUP_COLOURS, "real": "k"}

#: Target band of the median angular speed of each group [deg/s] (shaded in :func:`real_motion_figure`).
GROUP_BANDS = {"High": (15, 45), "Low": (4, 20)}


def _group_colours(keys, groups: Mapping, default: str = "0.6") -> list:
    """The group colour of each of ``keys`` (participants) under ``groups``."""
    return [GROUP_COLOURS.get(groups.get(k), default) for k in keys]


def _legend_patches(alpha: float | None = None, suffix: str = "") -> list:
    from matplotlib.patches import Patch

    return [Patch(color=c, alpha=alpha, label=f"{g}{suffix}") for g, c in GROUP_COLOURS.items()]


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
         "video frames": sum(summary.video_length(v, lengths) for v in p.videos)}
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


# -- where people walk -----------------------------------------------------------------------

def first_video_paths(dataset: Mapping, length_scale: float = 1e-3) -> pd.DataFrame:
    """The camera centres of each participant's first video, one row per registered frame.

    Parameters
    ----------
    dataset : dict of str to Participant
    length_scale : float
        Plot units per data unit (``1e-3`` for millimetres to metres).

    Returns
    -------
    pandas.DataFrame
        ``participant, video, frame, x, y``: the camera centre's x and y (camera-to-world) in
        plot units, participants in the order of ``dataset``.
    """
    parts = []
    for pid, p in dataset.items():
        v = p.videos[0]
        xy = v.poses.c[:, :2] * length_scale
        parts.append(pd.DataFrame({"participant": pid, "video": v.id, "frame": np.asarray(v.frames),
                                   "x": xy[:, 0], "y": xy[:, 1]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["participant", "video", "frame", "x", "y"])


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
        :func:`first_video_paths`: ``participant, video, x, y`` (plot units), one video per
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
    handles = _legend_patches(suffix=" group")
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
        for box, colour in zip(bp["boxes"], _group_colours(pids, groups, "0.8")):
            box.set_facecolor(colour)
            box.set_alpha(0.6)
        ax.set_ylabel(label)
    axes[1].axhline(glance_deg_s, ls="--", lw=0.8, color="k")
    axes[1].text(0.6, glance_deg_s + 5, f"{glance_deg_s:g} deg/s", fontsize=8, va="bottom")
    axes[1].set_xticks(range(1, len(pids) + 1), pids)
    axes[1].set_xlabel("participant")
    axes[0].legend(handles=_legend_patches(alpha=0.6), loc="upper right")
    axes[0].set_title("Head speed between adjacent registered frames (30 fps)")
    fig.tight_layout()
    return fig


# -- does the world move like real video? ----------------------------------------------------

def real_motion_figure(motion: pd.DataFrame, horizons: Sequence[int]):
    """Angular speed per source (left) and const-vel rotation error by horizon (right).

    Parameters
    ----------
    motion : pandas.DataFrame
        :func:`egocp.study.world.motion_comparison`: ``source, group`` (``"High"``, ``"Low"`` or
        ``"real"``), ``angular_median, angular_p90`` [deg/s] and ``cv_rot_median_<k>`` [deg]
        for every k of ``horizons``.
    horizons : sequence of int
        Horizons k [frames] of the right panel.

    Returns
    -------
    matplotlib.figure.Figure
        Left: bars of the median (dark) and p90 (pale) with the groups' target bands
        (:data:`GROUP_BANDS`); right: one line per source, the real ones bold and labelled.
    """
    import matplotlib.pyplot as plt

    colours = [SOURCE_COLOURS.get(g, "0.6") for g in motion.group]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    ax = axes[0]
    x = np.arange(len(motion))
    ax.bar(x, motion.angular_p90, color=colours, alpha=0.3, label="p90")
    ax.bar(x, motion.angular_median, color=colours, alpha=0.85, label="median")
    for g, (lo, hi) in GROUP_BANDS.items():
        ax.axhspan(lo, hi, color=GROUP_COLOURS[g], alpha=0.07, lw=0)
    ax.set_xticks(x, [s if len(s) < 12 else s.split(" (")[0] for s in motion.source], rotation=60, ha="right",
                  fontsize=8)
    ax.set_ylabel("angular speed [deg/s]")
    ax.set_title("Angular speed (bars: median, pale: p90; bands: target medians)")
    ax.legend(loc="upper right")
    ax = axes[1]
    for r in motion.itertuples():
        ys = [getattr(r, f"cv_rot_median_{k}") for k in horizons]
        real = r.group == "real"
        ax.plot(horizons, ys, "-o", ms=3, lw=1.5 if real else 0.8, color=SOURCE_COLOURS.get(r.group, "0.6"),
                alpha=1.0 if real else 0.6, label=r.source if real else None)
    ax.set_xlabel("horizon k [frames]")
    ax.set_ylabel("const-vel rotation error, median [deg]")
    ax.set_title("Constant-velocity error grows with the horizon")
    if (motion.group == "real").any():   # the real trajectories, where ../shared has them
        ax.legend(fontsize=7, loc="upper left")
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


# -- fallbacks -------------------------------------------------------------------------------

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
        :func:`egocp.study.experiments.motion_groups`: ``participant, median_calibration_score, group``.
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
    ax.legend(handles=_legend_patches(alpha=0.8, suffix=" (metadata)"), loc="upper center", ncol=2)
    fig.tight_layout()
    return fig


def agreement_sentence(group_table: pd.DataFrame) -> str:
    """For how many participants the rule agrees with the metadata, and which it does not."""
    disagree = group_table.loc[~group_table.agree, "participant"].tolist()
    return (f"rule agrees with the metadata for {int(group_table.agree.sum())} of "
            f"{len(group_table)} participants" + (f"; disagrees for {disagree}" if disagree else ""))


# -- easy and hard frames --------------------------------------------------------------------

def frame_grid_figure(rows: pd.DataFrame, images: Sequence[np.ndarray], title: str):
    """A row of rendered frames, each titled with its angular speed and sharpness.

    Parameters
    ----------
    rows : pandas.DataFrame
        :func:`egocp.study.dataset.sharpness_table` rows: ``video, frame, angular_deg_s``
        (deg/s) and ``sharpness`` (variance of the Laplacian, grey levels²).
    images : sequence of numpy.ndarray
        The frames of ``rows``, in order: RGB (H, W, 3) uint8.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        One panel per frame, axes in pixels.
    """
    import matplotlib.pyplot as plt

    n = len(rows)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 2.4), squeeze=False)
    for ax, row, img in zip(axes[0], rows.itertuples(), images):
        ax.imshow(img)
        ax.set_title(f"{row.video} frame {row.frame}\n{row.angular_deg_s:.0f} deg/s, "
                     f"sharpness {row.sharpness:.0f}", fontsize=8)
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.grid(False)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def sharpness_figure(sharp: pd.DataFrame, participant: str, group: str | None = None):
    """Image sharpness against angular speed for the sampled frames (log sharpness axis).

    Parameters
    ----------
    sharp : pandas.DataFrame
        :func:`egocp.study.dataset.sharpness_table`: ``angular_deg_s`` (deg/s) and
        ``sharpness`` (variance of the Laplacian, grey levels²).
    participant : str
        Whose frames (for the title).
    group : str, optional
        The participant's motion group: the points' colour.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.scatter(sharp.angular_deg_s, sharp.sharpness, s=12, alpha=0.7, color=GROUP_COLOURS.get(group))
    ax.set_yscale("log")
    ax.set_xlabel("angular speed [deg/s]")
    ax.set_ylabel("sharpness (variance of Laplacian, grey levels²)")
    ax.set_title(f"{participant}: image sharpness vs head rotation speed")
    fig.tight_layout()
    return fig


def depth_figure(rgb: np.ndarray, depth: np.ndarray, title: str, depth_unit: str = "m"):
    """A rendered frame beside its z-depth map.

    Parameters
    ----------
    rgb : numpy.ndarray
        (H, W, 3) image.
    depth : numpy.ndarray
        (H, W) z-depth in ``depth_unit``.
    title : str
        The frame's name (``"P01_01 frame 123"``); the panels add ``RGB`` and ``z-depth``.
    depth_unit : str

    Returns
    -------
    matplotlib.figure.Figure
        Two panels in pixels; a colour bar for the depth.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    axes[0].imshow(rgb)
    axes[0].set_title(f"{title}: RGB")
    im = axes[1].imshow(depth, cmap="viridis")
    axes[1].set_title(f"{title}: z-depth")
    fig.colorbar(im, ax=axes[1], label=f"depth [{depth_unit}]")
    for ax in axes:
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.grid(False)
    fig.tight_layout()
    return fig


# -- registration gaps -----------------------------------------------------------------------

def gaps_per_participant(gaps: pd.DataFrame) -> pd.DataFrame:
    """:func:`egocp.study.dataset.gap_table` summed per participant (in order of appearance).

    Returns
    -------
    pandas.DataFrame
        Indexed by participant: ``n_frames, n_missing, n_holes`` (counts) and
        ``missing_fraction = n_missing / n_frames``.
    """
    per = gaps.groupby("participant", sort=False)[["n_frames", "n_missing", "n_holes"]].sum()
    per["missing_fraction"] = per.n_missing / per.n_frames
    return per


def gaps_figure(per_participant: pd.DataFrame, holes: pd.DataFrame, groups: Mapping,
                nominal: Mapping | None = None, fps: float = FPS):
    """The fraction of frames without a pose per participant (left), the holes' lengths (right).

    Parameters
    ----------
    per_participant : pandas.DataFrame
        :func:`gaps_per_participant`: ``missing_fraction`` (fraction) by participant.
    holes : pandas.DataFrame
        :func:`egocp.study.dataset.hole_table`: ``participant, length`` [frames], one row per
        run of consecutive missing frames.
    groups : dict of str to str
        Participant -> motion group: bar colours; the histogram stacks the groups.
    nominal : dict of str to float, optional
        Participant -> the generator's gap rate (fraction): black ticks over the bars.
    fps : float
        Frame rate, for the axis label.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), gridspec_kw={"width_ratios": [1.2, 1]})
    ax = axes[0]
    ax.bar(per_participant.index, 100 * per_participant.missing_fraction,
           color=_group_colours(per_participant.index, groups), alpha=0.8)
    if nominal is not None:
        ax.plot(per_participant.index, [100 * nominal[p] for p in per_participant.index], "k_", ms=14, mew=2,
                label="nominal gap rate")
        ax.legend(loc="upper left")
    ax.set_ylim(0, 1.3 * max(100 * per_participant.missing_fraction.max(), 1.0))
    ax.set_xlabel("participant")
    ax.set_ylabel("unregistered frames [% of video frames]")
    ax.set_title("Fraction of frames without a pose")
    ax = axes[1]
    if len(holes):
        bins = np.arange(0.5, holes.length.max() + 1.5, 1 if holes.length.max() <= 60 else 5)
        by_group = [(g, c, holes.length[holes.participant.map(groups) == g]) for g, c in GROUP_COLOURS.items()]
        by_group = [(g, c, x) for g, c, x in by_group if len(x)]
        ax.hist([x for _, _, x in by_group], bins=bins, stacked=True, color=[c for _, c, _ in by_group],
                alpha=0.75, label=[f"{g} group" for g, _, _ in by_group])
        ax.legend()
    ax.set_xlabel(f"hole length [frames] ({fps:g} frames = 1 s)")
    ax.set_ylabel("holes (count)")
    ax.set_title("Runs of consecutive missing frames")
    fig.tight_layout()
    return fig


# -- summary ---------------------------------------------------------------------------------

def _span(values: pd.Series, fmt: str) -> str:
    return f"{values.min():{fmt}}-{values.max():{fmt}}"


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
