"""Constant-velocity extrapolation on SE(3).

The last inter-frame motion ``D = T_{i-1}^{-1} T_i`` (or the mean twist of the last ``m``
steps) is repeated ``k`` times: ``T_{i+k} = T_i exp(k log D)``. Exact on trajectories of
constant twist; vectorised over all anchors of a video.
"""

from __future__ import annotations

import numpy as np

from ..data.model import Video
from ..geometry import Poses, compose, relative_pose, se3_exp, se3_log
from .base import Prediction, Predictor, valid_anchors

__all__ = ["ConstantVelocity"]


class ConstantVelocity(Predictor):
    """Constant-velocity predictor.

    Parameters
    ----------
    window : int
        Number of past one-frame steps whose twists are averaged (1: the last step only).
    """

    name = "const-vel"

    def __init__(self, window: int = 1):
        if int(window) != window or window < 1:
            raise ValueError(f"window: must be a positive integer, got {window!r}")
        self.window = int(window)

    def config(self) -> dict:
        return {"name": self.name, "window": self.window}

    def predict(self, video: Video, k: int) -> Prediction:
        """Predict frame ``i + k`` at every anchor with ``window`` past steps registered."""
        idx = valid_anchors(video, k, history=self.window)
        P = video.poses
        xi = np.zeros((len(idx), 6))
        for s in range(self.window):
            step = relative_pose(P[idx - s - 1], P[idx - s])
            xi += se3_log(step)
        xi /= self.window
        pred = compose(P[idx], se3_exp(xi * int(k)))
        target = np.searchsorted(video.frames, video.frames[idx] + int(k))
        return Prediction(video.id, int(k), video.frames[idx], pred, P[target],
                          np.zeros(len(idx), dtype=bool), self.name)
