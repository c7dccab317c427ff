"""Compiled (numba) per-pose SE(3) kernels shared by the predictors and the features.

:func:`relative_twist_at` is the closed form of ``se3_log(T_a^{-1} T_b)`` for one pair of
poses taken from (N, 3, 3)/(N, 3) arrays: the quaternion logarithm by Shepperd's method
(sign ``w >= 0``, angle in [0, pi]) and ``rho = V^{-1} t`` with the closed-form inverse of
the SO(3) left Jacobian (series below 1e-3 rad). It agrees with
:func:`egocp.geometry.se3_log` to rounding.
"""

from __future__ import annotations

import math

from egocp._jit import njit

__all__ = ["relative_twist_at"]


@njit(inline="always")
def relative_twist_at(Ra, ca, ia, Rb, cb, ib):  # pragma: no cover - compiled
    """Twist ``(rho0, rho1, rho2, omega0, omega1, omega2)`` of ``T_a[ia]^{-1} T_b[ib]``."""
    # D = Ra^T Rb and t = Ra^T (cb - ca), entry by entry
    D00 = Ra[ia, 0, 0] * Rb[ib, 0, 0] + Ra[ia, 1, 0] * Rb[ib, 1, 0] + Ra[ia, 2, 0] * Rb[ib, 2, 0]
    D01 = Ra[ia, 0, 0] * Rb[ib, 0, 1] + Ra[ia, 1, 0] * Rb[ib, 1, 1] + Ra[ia, 2, 0] * Rb[ib, 2, 1]
    D02 = Ra[ia, 0, 0] * Rb[ib, 0, 2] + Ra[ia, 1, 0] * Rb[ib, 1, 2] + Ra[ia, 2, 0] * Rb[ib, 2, 2]
    D10 = Ra[ia, 0, 1] * Rb[ib, 0, 0] + Ra[ia, 1, 1] * Rb[ib, 1, 0] + Ra[ia, 2, 1] * Rb[ib, 2, 0]
    D11 = Ra[ia, 0, 1] * Rb[ib, 0, 1] + Ra[ia, 1, 1] * Rb[ib, 1, 1] + Ra[ia, 2, 1] * Rb[ib, 2, 1]
    D12 = Ra[ia, 0, 1] * Rb[ib, 0, 2] + Ra[ia, 1, 1] * Rb[ib, 1, 2] + Ra[ia, 2, 1] * Rb[ib, 2, 2]
    D20 = Ra[ia, 0, 2] * Rb[ib, 0, 0] + Ra[ia, 1, 2] * Rb[ib, 1, 0] + Ra[ia, 2, 2] * Rb[ib, 2, 0]
    D21 = Ra[ia, 0, 2] * Rb[ib, 0, 1] + Ra[ia, 1, 2] * Rb[ib, 1, 1] + Ra[ia, 2, 2] * Rb[ib, 2, 1]
    D22 = Ra[ia, 0, 2] * Rb[ib, 0, 2] + Ra[ia, 1, 2] * Rb[ib, 1, 2] + Ra[ia, 2, 2] * Rb[ib, 2, 2]
    d0, d1, d2 = cb[ib, 0] - ca[ia, 0], cb[ib, 1] - ca[ia, 1], cb[ib, 2] - ca[ia, 2]
    t0 = Ra[ia, 0, 0] * d0 + Ra[ia, 1, 0] * d1 + Ra[ia, 2, 0] * d2
    t1 = Ra[ia, 0, 1] * d0 + Ra[ia, 1, 1] * d1 + Ra[ia, 2, 1] * d2
    t2 = Ra[ia, 0, 2] * d0 + Ra[ia, 1, 2] * d1 + Ra[ia, 2, 2] * d2
    # quaternion of D (Shepperd), sign w >= 0
    p0, p1 = 1 + D00 + D11 + D22, 1 + D00 - D11 - D22
    p2, p3 = 1 - D00 + D11 - D22, 1 - D00 - D11 + D22
    if p0 >= p1 and p0 >= p2 and p0 >= p3:
        w, x, y, z = p0, D21 - D12, D02 - D20, D10 - D01
    elif p1 >= p2 and p1 >= p3:
        w, x, y, z = D21 - D12, p1, D01 + D10, D02 + D20
    elif p2 >= p3:
        w, x, y, z = D02 - D20, D01 + D10, p2, D12 + D21
    else:
        w, x, y, z = D10 - D01, D02 + D20, D12 + D21, p3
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
    return t0 - 0.5 * a0 + C * b0, t1 - 0.5 * a1 + C * b1, t2 - 0.5 * a2 + C * b2, o0, o1, o2
