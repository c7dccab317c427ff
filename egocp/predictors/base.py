"""The predictor interface: estimate the pose of frame ``i + k`` from what is known at ``i``.

A predictor returns a :class:`Prediction` over every valid anchor of a video: frame ``i``
and frame ``i + k`` (video frame numbers) both registered, plus whatever history the
predictor needs. Frames the predictor cannot handle are flagged (``fallback``), never
dropped, and ``backend`` names what actually ran.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.model import Video
from ..geometry import Poses

__all__ = ["Prediction", "Predictor", "valid_anchors", "check_anchor_stride", "thin_anchors"]


@dataclass(frozen=True)
class Prediction:
    """Predictions of one video at one horizon.

    Attributes
    ----------
    video_id : str
    k : int
        Horizon in video frames.
    anchors : numpy.ndarray of int, shape (N,)
        Frame numbers ``i`` of the anchors (the target is frame ``i + k``).
    pred, true : Poses, length N
        Predicted and ground-truth camera-to-world poses of frames ``i + k``.
    fallback : numpy.ndarray of bool, shape (N,)
        Where the predictor fell back to its simple default (for example const-vel when
        feature matching failed).
    backend : str
        What ran (``"const-vel"``, ``"lightglue-disk"``, ``"sift"``, ...).
    """

    video_id: str
    k: int
    anchors: np.ndarray
    pred: Poses
    true: Poses
    fallback: np.ndarray
    backend: str

    def __len__(self) -> int:
        return len(self.anchors)

    @property
    def n_fallback(self) -> int:
        return int(self.fallback.sum())


class Predictor:
    """Base class: subclasses implement :meth:`predict` and set :attr:`name`."""

    name = "predictor"

    def predict(self, video: Video, k: int) -> Prediction:  # pragma: no cover - interface
        raise NotImplementedError

    def predict_many(self, video: Video, ks) -> dict:
        """Predictions for several horizons, ``{k: Prediction}``.

        Feature-based predictors override this to compute each frame's features once and
        reuse them across horizons; the default simply loops.
        """
        return {int(k): self.predict(video, int(k)) for k in ks}

    def config(self) -> dict:
        """Parameters that change the predictions (used as the cache key)."""
        return {"name": self.name}


def valid_anchors(video: Video, k: int, history: int = 1) -> np.ndarray:
    """Indices (into ``video.frames``) of anchors with ``history`` past frames and ``i + k``.

    An anchor at frame number ``f`` is valid when frames ``f - history, ..., f`` and
    ``f + k`` are all registered (gaps are never bridged).

    Parameters
    ----------
    video : Video
    k : int
        Horizon in frames (>= 1).
    history : int
        Consecutive registered frames needed before the anchor (0 for none).

    Returns
    -------
    numpy.ndarray of int, shape (N,)
    """
    if int(k) != k or k < 1:
        raise ValueError(f"k: the horizon must be a positive integer number of frames, got {k!r}")
    f = video.frames
    ok = np.isin(f + int(k), f)
    for h in range(1, int(history) + 1):
        ok &= np.isin(f - h, f)
    return np.flatnonzero(ok)


def check_anchor_stride(anchor_stride, name: str = "anchor_stride") -> int:
    """A stride in frames as a positive int, or a ``ValueError`` naming the argument ``name``."""
    try:
        ok = not isinstance(anchor_stride, bool) and int(anchor_stride) == anchor_stride and anchor_stride >= 1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{name}: must be a positive integer number of frames, got {anchor_stride!r}")
    return int(anchor_stride)


def thin_anchors(pred: Prediction, anchor_stride: int) -> Prediction:
    """The anchors of ``pred`` whose frame number is a multiple of ``anchor_stride``.

    The expensive predictors evaluate a subset of anchors this way when time is short
    (``egocp reproduce`` profiles). Selecting by frame number, not by position, keeps the
    subset the same for every horizon; with a stride that divides the horizons (10 for
    k = 10, 20, 30) the targets ``i + k`` are anchors too, so each frame's features serve
    several pairs.

    Parameters
    ----------
    pred : Prediction
    anchor_stride : int
        1 keeps every anchor.

    Returns
    -------
    Prediction
    """
    s = check_anchor_stride(anchor_stride)
    if s == 1:
        return pred
    keep = pred.anchors % s == 0
    return Prediction(pred.video_id, pred.k, pred.anchors[keep], pred.pred[keep], pred.true[keep],
                      pred.fallback[keep], pred.backend)
