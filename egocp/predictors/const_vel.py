"""Constant-velocity extrapolation on SE(3).

The last inter-frame motion ``D = T_{i-1}^{-1} T_i`` (or the mean twist of the last ``m``
steps) is repeated ``k`` times: ``T_{i+k} = T_i exp(k log D)``, a screw motion. Exact on
trajectories of constant twist.

For the common window ``m = 1`` a compiled kernel (numba) computes
``log -> scale -> exp -> compose`` per anchor in closed form (quaternion logarithm, the
closed-form inverse of the SO(3) left Jacobian, Rodrigues), without temporaries: tens of
millions of predictions per second on one core. It agrees with the numpy route
``compose(T_i, se3_power(relative_pose(T_{i-1}, T_i), k))`` to about 1e-14 in rotation and
1e-10 relative in translation (the two use different small-angle series).
"""

from __future__ import annotations

import math

import numpy as np

from egocp._jit import njit
from egocp.data.model import Video
from egocp.geometry import Poses, compose, relative_pose, se3_exp, se3_log
from egocp.geometry.kernels import relative_twist_at
from egocp.geometry.validation import check_int
from egocp.predictors.base import Prediction, Predictor, check_horizon, valid_anchors

__all__ = ["ConstantVelocity", "extrapolate_constant_velocity"]


@njit(fastmath=False)
def _extrapolate_kernel(R_prev, c_prev, R_cur, c_cur, k, out_R, out_c):  # pragma: no cover - compiled
    Rk = np.empty((3, 3))
    for n in range(R_prev.shape[0]):
        r0, r1, r2, o0, o1, o2 = relative_twist_at(R_prev, c_prev, n, R_cur, c_cur, n)
        theta = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        # scale the twist by k and exponentiate
        o0, o1, o2, r0, r1, r2 = k * o0, k * o1, k * o2, k * r0, k * r1, k * r2
        th = k * theta
        th2 = th * th
        if th < 1e-3:
            sa = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
            A = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
            B = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
        else:
            sa = math.sin(th) / th
            A = 2.0 * math.sin(0.5 * th) ** 2 / th2
            B = (th - math.sin(th)) / (th2 * th)
        # Rk = I + sa W + A W^2
        Rk[0, 0] = 1.0 - A * (o1 * o1 + o2 * o2)
        Rk[1, 1] = 1.0 - A * (o0 * o0 + o2 * o2)
        Rk[2, 2] = 1.0 - A * (o0 * o0 + o1 * o1)
        Rk[0, 1] = -sa * o2 + A * o0 * o1
        Rk[1, 0] = sa * o2 + A * o0 * o1
        Rk[0, 2] = sa * o1 + A * o0 * o2
        Rk[2, 0] = -sa * o1 + A * o0 * o2
        Rk[1, 2] = -sa * o0 + A * o1 * o2
        Rk[2, 1] = sa * o0 + A * o1 * o2
        # tk = V rho = rho + A w x rho + B w x (w x rho)
        a0, a1, a2 = o1 * r2 - o2 * r1, o2 * r0 - o0 * r2, o0 * r1 - o1 * r0
        b0, b1, b2 = o1 * a2 - o2 * a1, o2 * a0 - o0 * a2, o0 * a1 - o1 * a0
        k0, k1, k2 = r0 + A * a0 + B * b0, r1 + A * a1 + B * b1, r2 + A * a2 + B * b2
        # compose with the current pose
        for a in range(3):
            for b in range(3):
                out_R[n, a, b] = R_cur[n, a, 0] * Rk[0, b] + R_cur[n, a, 1] * Rk[1, b] + R_cur[n, a, 2] * Rk[2, b]
            out_c[n, a] = c_cur[n, a] + R_cur[n, a, 0] * k0 + R_cur[n, a, 1] * k1 + R_cur[n, a, 2] * k2


def extrapolate_constant_velocity(prev: Poses, cur: Poses, k: float) -> Poses:
    """``T_cur exp(k log(T_prev^{-1} T_cur))`` for every pose pair (compiled kernel).

    Parameters
    ----------
    prev, cur : Poses, length N
        Poses one step apart (the step is repeated ``k`` times).
    k : float
        Number of steps to extrapolate.

    Returns
    -------
    Poses, length N
    """
    if len(prev) != len(cur):
        raise ValueError(f"mismatched lengths: prev={len(prev)}, cur={len(cur)}")
    n = len(cur)
    out_R, out_c = np.empty((n, 3, 3)), np.empty((n, 3))
    _extrapolate_kernel(np.ascontiguousarray(prev.R), np.ascontiguousarray(prev.c),
                        np.ascontiguousarray(cur.R), np.ascontiguousarray(cur.c), float(k), out_R, out_c)
    return Poses(out_R, out_c, validate=False)


class ConstantVelocity(Predictor):
    """Constant-velocity predictor.

    Parameters
    ----------
    window : int
        Number of past one-frame steps whose twists are averaged (1: the last step only).
    """

    name = "const-vel"

    def __init__(self, window: int = 1):
        self.window = check_int(window, "window", minimum=1)

    def config(self) -> dict:
        return {"name": self.name, "window": self.window}

    def extrapolate(self, video: Video, idx: np.ndarray, k: int) -> Poses:
        """Predicted poses of frames ``frames[idx] + k`` (anchors need ``window`` steps)."""
        P = video.poses
        if self.window == 1:
            return extrapolate_constant_velocity(P[idx - 1], P[idx], k)
        xi = np.zeros((len(idx), 6))
        for s in range(self.window):
            xi += se3_log(relative_pose(P[idx - s - 1], P[idx - s]))
        return compose(P[idx], se3_exp(xi * (int(k) / self.window)))

    def predict(self, video: Video, k: int) -> Prediction:
        """Predict frame ``i + k`` at every anchor with ``window`` past steps registered."""
        k = check_horizon(k)
        idx = valid_anchors(video, k, history=self.window)
        pred = self.extrapolate(video, idx, k)
        target = np.searchsorted(video.frames, video.frames[idx] + k)
        return Prediction(video.id, k, video.frames[idx], pred, video.poses[target],
                          np.zeros(len(idx), dtype=bool), self.name)
