"""The frame figures of the data page (``notebooks/00_data.ipynb``): easy and hard frames, image
sharpness against head speed, a rendered depth map, and the frames without a pose
(registration gaps).

================================  =========================================================
figure (page label)               function
================================  =========================================================
``fig-frames-easy``, ``-hard``    :func:`frame_grid_figure`
``fig-sharpness-speed``           :func:`sharpness_figure`
``fig-depth``                     :func:`depth_figure`
``fig-gaps``                      :func:`gaps_figure` (:func:`gaps_per_participant`)
================================  =========================================================

Every figure function takes the table or images it draws (the tables from
:mod:`egocp.study.dataset`) and returns a :class:`matplotlib.figure.Figure`; nothing here saves
or shows a figure. Images are in pixels, depths in ``depth_unit``, angular speeds in deg/s,
hole lengths in video frames at :data:`~egocp.data.synthetic.FPS` frames per second.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from egocp.data.synthetic import FPS
from egocp.study.pages import GROUP_COLOURS, group_colours

__all__ = ["frame_grid_figure", "sharpness_figure", "depth_figure", "gaps_per_participant", "gaps_figure"]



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
           color=group_colours(per_participant.index, groups), alpha=0.8)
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
