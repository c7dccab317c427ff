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

import numba
import numpy as np

from ..data.model import Video
from ..geometry import Poses, compose, relative_pose, se3_exp, se3_log
from .base import Prediction, Predictor, valid_anchors

__all__ = ["ConstantVelocity", "extrapolate_constant_velocity"]


@numba.njit(cache=True, fastmath=False)
def _extrapolate_kernel(R_prev, c_prev, R_cur, c_cur, k, out_R, out_c):  # pragma: no cover - compiled
    D = np.empty((3, 3))
    Rk = np.empty((3, 3))
    for n in range(R_prev.shape[0]):
        # D = R_prev^T R_cur, t = R_prev^T (c_cur - c_prev)
        for a in range(3):
            for b in range(3):
                D[a, b] = R_prev[n, 0, a] * R_cur[n, 0, b] + R_prev[n, 1, a] * R_cur[n, 1, b] + R_prev[n, 2, a] * R_cur[n, 2, b]
        d0 = c_cur[n, 0] - c_prev[n, 0]
        d1 = c_cur[n, 1] - c_prev[n, 1]
        d2 = c_cur[n, 2] - c_prev[n, 2]
        t0 = R_prev[n, 0, 0] * d0 + R_prev[n, 1, 0] * d1 + R_prev[n, 2, 0] * d2
        t1 = R_prev[n, 0, 1] * d0 + R_prev[n, 1, 1] * d1 + R_prev[n, 2, 1] * d2
        t2 = R_prev[n, 0, 2] * d0 + R_prev[n, 1, 2] * d1 + R_prev[n, 2, 2] * d2
        # quaternion of D by Shepperd's method, sign w >= 0
        tr = D[0, 0] + D[1, 1] + D[2, 2]
        p0, p1, p2, p3 = 1 + tr, 1 + D[0, 0] - D[1, 1] - D[2, 2], 1 - D[0, 0] + D[1, 1] - D[2, 2], 1 - D[0, 0] - D[1, 1] + D[2, 2]
        if p0 >= p1 and p0 >= p2 and p0 >= p3:
            w, x, y, z = p0, D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]
        elif p1 >= p2 and p1 >= p3:
            w, x, y, z = D[2, 1] - D[1, 2], p1, D[0, 1] + D[1, 0], D[0, 2] + D[2, 0]
        elif p2 >= p3:
            w, x, y, z = D[0, 2] - D[2, 0], D[0, 1] + D[1, 0], p2, D[1, 2] + D[2, 1]
        else:
            w, x, y, z = D[1, 0] - D[0, 1], D[0, 2] + D[2, 0], D[1, 2] + D[2, 1], p3
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if w < 0:
            norm = -norm
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        nv = math.sqrt(x * x + y * y + z * z)
        theta = 2.0 * math.atan2(nv, w)
        s = 2.0 / w if nv < 1e-8 else theta / nv
        o0, o1, o2 = s * x, s * y, s * z
        # rho = V^{-1} t = t - 0.5 w x t + C w x (w x t)
        th2 = theta * theta
        if theta < 1e-3:
            C = 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0
        else:
            C = (1.0 - theta * math.sin(theta) / (2.0 * (1.0 - math.cos(theta)))) / th2
        a0, a1, a2 = o1 * t2 - o2 * t1, o2 * t0 - o0 * t2, o0 * t1 - o1 * t0
        b0, b1, b2 = o1 * a2 - o2 * a1, o2 * a0 - o0 * a2, o0 * a1 - o1 * a0
        r0, r1, r2 = t0 - 0.5 * a0 + C * b0, t1 - 0.5 * a1 + C * b1, t2 - 0.5 * a2 + C * b2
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
        if int(window) != window or window < 1:
            raise ValueError(f"window: must be a positive integer, got {window!r}")
        self.window = int(window)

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
        idx = valid_anchors(video, k, history=self.window)
        pred = self.extrapolate(video, idx, k)
        target = np.searchsorted(video.frames, video.frames[idx] + int(k))
        return Prediction(video.id, int(k), video.frames[idx], pred, video.poses[target],
                          np.zeros(len(idx), dtype=bool), self.name)
