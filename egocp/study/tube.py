"""The uncertainty tube of page 03: one test video's path with each anchor's region.

What the tube figure (:func:`egocp.study.pages.adaptive.tube_figure`, its inputs gathered by
:func:`egocp.study.pages.adaptive_summary.tube`) draws: from the stream of
:func:`egocp.study.streams.stored_streams`, the video that travels furthest
(:func:`tube_video`, walks as well as pauses; paths from :func:`video_paths`), and the
Bridge-normalized CP region of each of its anchors (:func:`tube_regions`: the result table has
no per-anchor radius in metres, so this is the one calibration done here).

Units: camera centres, radii and scores in the data's scene unit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.conformal import SplitCP, region_size

__all__ = ["video_paths", "tube_video", "tube_regions"]


def video_paths(anchors: pd.DataFrame, participant: str, predictor: str = "const-vel", k: int = 10) -> dict:
    """Each video's true camera path from the per-anchor table: the centres of frame i + k of
    the predictor's anchors (const-vel has one at every registered frame), in time order.

    Returns
    -------
    dict of str to numpy.ndarray, shape (N, 3)
        Scene units.
    """
    rows = anchors[(anchors.participant == participant) & (anchors.predictor == predictor) & (anchors.k == k)]
    return {str(v): g.sort_values("anchor")[["true_cx", "true_cy", "true_cz"]].to_numpy(float)
            for v, g in rows.groupby("video", sort=False)}


def tube_video(paths: dict, videos, min_anchors: int = 50) -> str:
    """The video of a stream that travels furthest (walks as well as pauses).

    Parameters
    ----------
    paths : dict of str to array_like, shape (N, 3)
        Each video's camera centres in time order (scene units), e.g. :func:`video_paths`.
    videos : array_like of str, shape (T,)
        The video id of every anchor of the stream.
    min_anchors : int
        Only videos with at least this many anchors count (or with the most anchors, where
        none has that many).

    Returns
    -------
    str
        The video id.
    """
    vids, counts = np.unique(np.asarray(videos), return_counts=True)
    eligible = [v for v, n in zip(vids, counts) if n >= min(min_anchors, counts.max())]

    def path_length(v):
        return float(np.linalg.norm(np.diff(np.asarray(paths[v], float), axis=0), axis=1).sum())

    return str(max(eligible, key=path_length))


def tube_regions(cal_scores, cal_sigma, scores, sigma, alpha: float) -> tuple:
    """Bridge-normalized CP regions of some anchors: translation radius and coverage.

    Parameters
    ----------
    cal_scores, cal_sigma : array_like, shape (n,)
        Calibration scores and sigma (score units).
    scores, sigma : array_like, shape (M,)
        The anchors' realised scores and sigma.
    alpha : float

    Returns
    -------
    tuple of numpy.ndarray
        ``(radius, covered)``, each shape (M,): the largest centre error a region admits when
        the rotation is exact (scene units), and whether the realised score was inside.
    """
    threshold = SplitCP(alpha).calibrate(cal_scores, sigma=cal_sigma).threshold(sigma=sigma)
    return region_size(threshold).translation, np.asarray(scores) <= threshold
