"""Torch twins of :mod:`egocp.geometry`: differentiable, batched, on any device.

The formulas are the numpy ones (same conventions, same numerically safe forms); in
float64 the results agree with numpy to 1e-10. Square roots and norms are clamped at the
smallest positive float so that gradients stay finite at zero rotation or zero error (the
gradient there is 0). Inputs with ``.R`` and ``.c`` (a numpy :class:`~egocp.geometry.Poses`
or a :class:`TorchPoses`) are accepted wherever poses are expected; numpy arrays are moved
to torch as float64 on the CPU.

Validation (orthonormality, finiteness) is the numpy side's job: these functions are meant
for training loops where the inputs come from already validated poses.
"""

from __future__ import annotations

from egocp._extras import needs

needs("torch", extra="vision", what="egocp.geometry.torch")   # one line naming the extra, not a bare error

import math
from typing import NamedTuple

import torch

__all__ = [
    "TorchPoses",
    "as_torch_poses",
    "hat",
    "quat_wxyz_to_matrix",
    "matrix_to_quat_wxyz",
    "so3_exp",
    "so3_log",
    "rotation_angle",
    "geodesic_score",
    "euclidean_score",
    "relative_pose",
    "compose",
    "se3_log",
    "se3_exp",
    "se3_power",
]


class TorchPoses(NamedTuple):
    """Camera-to-world poses as tensors: ``R`` (N, 3, 3) and centres ``c`` (N, 3)."""

    R: torch.Tensor
    c: torch.Tensor


def _t(x, like: torch.Tensor | None = None) -> torch.Tensor:
    """A tensor of ``x``: float64 on the CPU for numpy input, or ``like``'s dtype and device."""
    if like is not None:
        return torch.as_tensor(x).to(dtype=like.dtype, device=like.device)
    if isinstance(x, torch.Tensor):
        return x
    return torch.as_tensor(x, dtype=torch.float64)


def as_torch_poses(p, device=None, dtype=None) -> TorchPoses:
    """Convert anything with ``.R`` and ``.c`` to :class:`TorchPoses`."""
    R, c = _t(p.R), _t(p.c)
    return TorchPoses(R.to(device=device, dtype=dtype or R.dtype), c.to(device=device, dtype=dtype or c.dtype))


def _safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    return torch.sqrt(torch.clamp(x, min=torch.finfo(x.dtype).tiny))


def _safe_norm(v: torch.Tensor, dim: int = -1, keepdim: bool = False) -> torch.Tensor:
    return _safe_sqrt((v * v).sum(dim=dim, keepdim=keepdim))


def hat(omega: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrices (..., 3, 3) of vectors (..., 3)."""
    x, y, z = omega.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(omega.shape[:-1] + (3, 3))


def quat_wxyz_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (N, 3, 3) from quaternions (N, 4), w first (normalised here)."""
    q = _t(q)
    q = q / _safe_norm(q, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(q.shape[:-1] + (3, 3))


def _canonical(q: torch.Tensor) -> torch.Tensor:
    key = q[..., 0]
    for j in (1, 2, 3):
        key = torch.where(key == 0, q[..., j], key)
    return torch.where((key < 0)[..., None], -q, q)


def matrix_to_quat_wxyz(R: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (N, 4), w first with ``w >= 0``, by Shepperd's method."""
    R = _t(R)
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    piv = torch.stack([1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22,
                       1 - r00 - r11 + r22], dim=-1)
    d21, d02, d10 = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    s01, s02, s12 = R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1]
    cand = torch.stack(
        [
            torch.stack([piv[..., 0], d21, d02, d10], dim=-1),
            torch.stack([d21, piv[..., 1], s01, s02], dim=-1),
            torch.stack([d02, s01, piv[..., 2], s12], dim=-1),
            torch.stack([d10, s02, s12, piv[..., 3]], dim=-1),
        ],
        dim=-2,
    )
    idx = piv.argmax(dim=-1)
    q = torch.gather(cand, -2, idx[..., None, None].expand(idx.shape + (1, 4))).squeeze(-2)
    return _canonical(q / _safe_norm(q, keepdim=True))


def so3_exp(omega: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (N, 3, 3) from rotation vectors (N, 3) in radians."""
    omega = _t(omega)
    theta = _safe_norm(omega)
    half = 0.5 * torch.sinc(theta / (2 * math.pi))
    q = torch.cat([torch.cos(0.5 * theta)[..., None], half[..., None] * omega], dim=-1)
    return quat_wxyz_to_matrix(q)


def _quat_log(q: torch.Tensor) -> torch.Tensor:
    w, v = q[..., 0], q[..., 1:]
    n = _safe_norm(v)
    angle = 2.0 * torch.atan2(n, w)
    small = n < 1e-8
    scale = torch.where(small, 2.0 / torch.where(small, w, torch.ones_like(w)),
                        angle / torch.where(small, torch.ones_like(n), n))
    return scale[..., None] * v


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (N, 3), angle in [0, pi], from rotation matrices (N, 3, 3)."""
    return _quat_log(matrix_to_quat_wxyz(_t(R)))


def rotation_angle(Ra: torch.Tensor, Rb: torch.Tensor | None = None) -> torch.Tensor:
    """Angle (N,) of ``Ra^T Rb`` in radians via ``atan2(|vee(M - M^T)|, tr M - 1)``."""
    Ra = _t(Ra)
    if Rb is None:
        Rb = torch.eye(3, dtype=Ra.dtype, device=Ra.device).expand_as(Ra)
    Rb = _t(Rb, Ra)
    two_cos = (Ra * Rb).sum(dim=(-2, -1)) - 1.0
    # sum_i b_i x a_i over rows, from separately rounded products: with Ra == Rb every
    # difference is exactly 0 (a fused multiply-add in linalg.cross would leave ~1e-17
    # and a random gradient at zero error).
    a0, a1, a2 = Ra.unbind(-1)
    b0, b1, b2 = Rb.unbind(-1)
    v = torch.stack([b1 * a2 - b2 * a1, b2 * a0 - b0 * a2, b0 * a1 - b1 * a0], dim=-1).sum(dim=-2)
    return torch.atan2(_safe_norm(v), two_cos)


def geodesic_score(true, pred, w_rot: float = 1.0, w_trans: float = 1.0) -> torch.Tensor:
    """``sqrt(w_rot theta^2 + w_trans ||c - c_hat||^2)`` (N,), see the numpy twin."""
    t, p = as_torch_poses(true), as_torch_poses(pred)
    theta = rotation_angle(t.R, _t(p.R, t.R))
    d = t.c - _t(p.c, t.c)
    return _safe_sqrt(w_rot * theta * theta + w_trans * (d * d).sum(-1))


def euclidean_score(true, pred, kind: str = "chordal", w_rot: float = 1.0,
                    w_trans: float = 1.0) -> torch.Tensor:
    """Chordal or stored-vector baseline scores (N,), see the numpy twin."""
    t, p = as_torch_poses(true), as_torch_poses(pred)
    if kind == "chordal":
        dR = t.R - _t(p.R, t.R)
        rot2 = (dR * dR).sum(dim=(-2, -1))
        d = t.c - _t(p.c, t.c)
    elif kind == "vector":
        qa, ta = _to_w2c(t)
        qb, tb = _to_w2c(TorchPoses(_t(p.R, t.R), _t(p.c, t.c)))
        rot2 = ((qa - qb) ** 2).sum(-1)
        d = ta - tb
    else:
        raise ValueError(f"kind: expected 'chordal' or 'vector', got {kind!r}")
    return _safe_sqrt(w_rot * rot2 + w_trans * (d * d).sum(-1))


def _to_w2c(p: TorchPoses) -> tuple[torch.Tensor, torch.Tensor]:
    R_cw = p.R.transpose(-1, -2)
    return matrix_to_quat_wxyz(R_cw), -(R_cw @ p.c[..., None])[..., 0]


def relative_pose(a, b) -> TorchPoses:
    """``T_a^{-1} T_b``: rotation ``R_a^T R_b``, translation ``R_a^T (c_b - c_a)``."""
    a, b = as_torch_poses(a), as_torch_poses(b)
    RaT = a.R.transpose(-1, -2)
    return TorchPoses(RaT @ b.R, (RaT @ (b.c - a.c)[..., None])[..., 0])


def compose(a, rel) -> TorchPoses:
    """``T_a T_rel``: inverse of :func:`relative_pose`."""
    a, rel = as_torch_poses(a), as_torch_poses(rel)
    return TorchPoses(a.R @ rel.R, a.c + (a.R @ rel.c[..., None])[..., 0])


def _left_jacobian(omega: torch.Tensor) -> torch.Tensor:
    theta = _safe_norm(omega)
    small = theta < 1e-3
    t = torch.where(small, torch.ones_like(theta), theta)
    t2 = theta * theta
    A = torch.where(small, 0.5 - t2 / 24 + t2 * t2 / 720, 2.0 * torch.sin(0.5 * t) ** 2 / (t * t))
    B = torch.where(small, 1 / 6 - t2 / 120 + t2 * t2 / 5040, (t - torch.sin(t)) / (t * t * t))
    W = hat(omega)
    eye = torch.eye(3, dtype=omega.dtype, device=omega.device)
    return eye + A[..., None, None] * W + B[..., None, None] * (W @ W)


def se3_log(T) -> torch.Tensor:
    """Twists ``[rho, omega]`` (N, 6) of relative motions, see the numpy twin."""
    T = as_torch_poses(T)
    omega = so3_log(T.R)
    rho = torch.linalg.solve(_left_jacobian(omega), T.c[..., None])[..., 0]
    return torch.cat([rho, omega], dim=-1)


def se3_exp(xi: torch.Tensor) -> TorchPoses:
    """Poses from twists ``[rho, omega]`` (N, 6)."""
    xi = _t(xi)
    rho, omega = xi[..., :3], xi[..., 3:]
    return TorchPoses(so3_exp(omega), (_left_jacobian(omega) @ rho[..., None])[..., 0])


def se3_power(T, k) -> TorchPoses:
    """``exp(k log T)`` for a scalar or per-pose (N,) exponent ``k``."""
    xi = se3_log(T)
    k = _t(k, xi)
    return se3_exp(xi * (k[..., None] if k.ndim else k))
