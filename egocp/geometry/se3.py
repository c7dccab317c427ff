"""Camera poses on SE(3): the validated :class:`Poses` container and the group operations.

Convention (docs/conventions.md): a pose is camera-to-world, a rotation ``R_wc`` (N, 3, 3) and a
camera centre ``c`` (N, 3) in world units, float64. EPIC-Fields/COLMAP files store
world-to-camera ``[qw, qx, qy, qz, tx, ty, tz]`` with ``R_wc = R_cw^T`` and
``c = -R_cw^T t_cw``; :meth:`Poses.from_w2c` and :meth:`Poses.to_w2c` convert.

The group helpers (:func:`relative_pose`, :func:`compose`, :func:`se3_log`,
:func:`se3_exp`, :func:`se3_power`) are what constant-velocity extrapolation needs: the
relative motion ``T_a^{-1} T_b`` expressed in frame ``a``, and its real power
``exp(k log T)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egocp.geometry.so3 import (
    _matrix_to_quat_unchecked,
    _quat_log,
    canonical_quat_wxyz,
    hat,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
    so3_exp,
)
from egocp.geometry.validation import as_finite_array, as_real_array, check_rotations, check_same_length

__all__ = ["Poses", "relative_pose", "compose", "se3_log", "se3_exp", "se3_power"]


@dataclass(frozen=True, eq=False)
class Poses:
    """A batch of camera-to-world poses.

    Parameters
    ----------
    R : array_like, shape (N, 3, 3)
        Camera-to-world rotations ``R_wc``.
    c : array_like, shape (N, 3)
        Camera centres in world coordinates (scene units).
    validate : bool, default True
        Check finiteness, orthonormality (``|R^T R - I| <= 1e-6``, ``det > 0``) and
        lengths. Internal code that builds poses from already valid ones may skip it.

    Raises
    ------
    ValueError
        Naming ``R`` or ``c`` and the first bad index.

    Examples
    --------
    >>> p = Poses.identity(3)
    >>> len(p), p[1:].R.shape
    (3, (2, 3, 3))
    """

    R: np.ndarray
    c: np.ndarray
    validate: bool = True

    def __post_init__(self):
        if self.validate:
            R = as_finite_array(self.R, "R", tail=(3, 3))
            c = as_finite_array(self.c, "c", tail=(3,))
            check_same_length(R=R, c=c)
            check_rotations(R, "R")
        else:
            R = np.asarray(self.R, dtype=np.float64)
            c = np.asarray(self.c, dtype=np.float64)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "c", c)

    # construction -------------------------------------------------------------------
    @classmethod
    def identity(cls, n: int) -> "Poses":
        """``n`` identity poses at the origin."""
        return cls(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), validate=False)

    @classmethod
    def from_w2c(cls, q_wxyz, t, name: str = "w2c") -> "Poses":
        """Poses from world-to-camera quaternions and translations (COLMAP convention).

        Parameters
        ----------
        q_wxyz : array_like, shape (N, 4)
            ``R_cw`` as unit quaternions, w first (normalised within 1e-3, refused beyond).
        t : array_like, shape (N, 3)
            ``t_cw``: the world origin in camera coordinates.
        """
        R_cw = quat_wxyz_to_matrix(q_wxyz, name=f"{name} quaternion")
        t = as_finite_array(t, f"{name} translation", tail=(3,))
        check_same_length(q_wxyz=R_cw, t=t)
        R_wc = np.ascontiguousarray(np.swapaxes(R_cw, 1, 2))
        c = -np.einsum("nij,nj->ni", R_wc, t)
        return cls(R_wc, c, validate=False)

    @classmethod
    def from_matrix(cls, T) -> "Poses":
        """Poses from camera-to-world homogeneous matrices, shape (N, 4, 4) or (N, 3, 4)."""
        T = as_real_array(T, "T")
        if T.ndim == 2:
            T = T[None]
        if T.ndim != 3 or T.shape[1:] not in ((4, 4), (3, 4)):
            raise ValueError(f"T: expected shape (N, 4, 4) or (N, 3, 4), got {T.shape}")
        if T.shape[1] == 4:
            bad = np.flatnonzero(~(np.abs(T[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) <= 1e-9))
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"T: the bottom row of matrix {i} is {T[i, 3].tolist()}, not [0, 0, 0, 1] "
                                 "(not a rigid transform)")
        return cls(T[:, :3, :3], T[:, :3, 3])

    @classmethod
    def from_quat_wxyz(cls, q_wxyz, c) -> "Poses":
        """Poses from camera-to-world quaternions (w first) and camera centres."""
        return cls(quat_wxyz_to_matrix(q_wxyz), c)

    @classmethod
    def concatenate(cls, parts) -> "Poses":
        """Join several :class:`Poses` along the frame axis."""
        parts = list(parts)
        if not parts:
            return cls(np.zeros((0, 3, 3)), np.zeros((0, 3)), validate=False)
        return cls(np.concatenate([p.R for p in parts]), np.concatenate([p.c for p in parts]),
                   validate=False)

    # conversion ---------------------------------------------------------------------
    def to_w2c(self) -> tuple[np.ndarray, np.ndarray]:
        """World-to-camera ``(q_wxyz (N, 4) with w >= 0, t (N, 3))`` as COLMAP stores them."""
        R_cw = np.swapaxes(self.R, 1, 2)
        q = canonical_quat_wxyz(_matrix_to_quat_unchecked(R_cw))
        t = -np.einsum("nij,nj->ni", R_cw, self.c)
        return q, t

    def quat_wxyz(self) -> np.ndarray:
        """Camera-to-world rotations as canonical quaternions, shape (N, 4)."""
        return matrix_to_quat_wxyz(self.R, check=False)

    def as_matrix(self) -> np.ndarray:
        """Camera-to-world homogeneous matrices, shape (N, 4, 4)."""
        T = np.zeros((len(self), 4, 4))
        T[:, :3, :3] = self.R
        T[:, :3, 3] = self.c
        T[:, 3, 3] = 1.0
        return T

    def inverse(self) -> "Poses":
        """The inverse transforms (world-to-camera as camera-to-world-shaped poses)."""
        Rt = np.swapaxes(self.R, 1, 2)
        return Poses(Rt, -np.einsum("nij,nj->ni", Rt, self.c), validate=False)

    # container protocol -------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.R)

    def __getitem__(self, index) -> "Poses":
        """Select frames; an integer index returns a batch of one."""
        if isinstance(index, (int, np.integer)):
            n = len(self)
            if not -n <= index < n:
                raise IndexError(f"pose index {index} out of range for {n} poses")
            index = slice(index, index + 1 if index != -1 else None)
        return Poses(self.R[index], self.c[index], validate=False)

    def __repr__(self) -> str:
        return f"Poses(N={len(self)})"

    def allclose(self, other: "Poses", atol: float = 1e-9) -> bool:
        """Whether both rotations and centres agree within ``atol``."""
        return (len(self) == len(other) and np.allclose(self.R, other.R, atol=atol)
                and np.allclose(self.c, other.c, atol=atol))


def relative_pose(a: Poses, b: Poses) -> Poses:
    """Motion from ``a`` to ``b`` in ``a``'s frame: ``T_a^{-1} T_b``.

    Parameters
    ----------
    a, b : Poses, length N (or length 1, broadcast)

    Returns
    -------
    Poses
        ``R = R_a^T R_b`` and ``t = R_a^T (c_b - c_a)`` (the centre of ``b`` seen from ``a``).
    """
    Ra, Rb, ca, cb = _broadcast(a, b)
    RaT = np.swapaxes(Ra, 1, 2)
    return Poses(RaT @ Rb, np.einsum("nij,nj->ni", RaT, cb - ca), validate=False)


def compose(a: Poses, rel: Poses) -> Poses:
    """Apply a relative motion expressed in ``a``'s frame: ``T_a T_rel``.

    Inverse of :func:`relative_pose`: ``compose(a, relative_pose(a, b)) == b``.
    """
    Ra, Rr, ca, tr = _broadcast(a, rel)
    return Poses(Ra @ Rr, ca + np.einsum("nij,nj->ni", Ra, tr), validate=False)


def _broadcast(a: Poses, b: Poses):
    n = max(len(a), len(b))
    if len(a) != len(b) and 1 not in (len(a), len(b)):
        raise ValueError(f"mismatched lengths: {len(a)} and {len(b)} poses")
    return (np.broadcast_to(a.R, (n, 3, 3)), np.broadcast_to(b.R, (n, 3, 3)),
            np.broadcast_to(a.c, (n, 3)), np.broadcast_to(b.c, (n, 3)))


def _left_jacobian_coeffs(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``A = (1 - cos t)/t^2`` and ``B = (t - sin t)/t^3`` of the SO(3)
    left Jacobian ``V = I + A hat(w) + B hat(w)^2``, with series below 1e-3 rad."""
    small = theta < 1e-3
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    A = np.where(small, 0.5 - t2 / 24 + t2 * t2 / 720, 2.0 * np.sin(0.5 * t) ** 2 / (t * t))
    B = np.where(small, 1 / 6 - t2 / 120 + t2 * t2 / 5040, (t - np.sin(t)) / (t * t * t))
    return A, B


def se3_log(T: Poses) -> np.ndarray:
    """Twists ``xi = [rho, omega]`` (N, 6) with ``exp(xi) = T`` (translation part first).

    ``omega`` is the rotation vector (radians, angle in [0, pi]); ``rho = V^{-1} t``.
    """
    q = canonical_quat_wxyz(_matrix_to_quat_unchecked(T.R))
    omega = _quat_log(q)
    theta = np.linalg.norm(omega, axis=1)
    A, B = _left_jacobian_coeffs(theta)
    W = hat(omega.reshape(-1, 3))
    V = np.eye(3) + A[:, None, None] * W + B[:, None, None] * (W @ W)
    rho = np.linalg.solve(V, T.c[..., None])[..., 0]
    return np.concatenate([rho, omega], axis=1)


def se3_exp(xi) -> Poses:
    """Poses from twists ``xi = [rho, omega]`` (N, 6); inverse of :func:`se3_log`."""
    xi = as_finite_array(xi, "xi", tail=(6,))
    rho, omega = xi[:, :3], xi[:, 3:]
    theta = np.linalg.norm(omega, axis=1)
    A, B = _left_jacobian_coeffs(theta)
    W = hat(omega)
    V = np.eye(3) + A[:, None, None] * W + B[:, None, None] * (W @ W)
    return Poses(so3_exp(omega), np.einsum("nij,nj->ni", V, rho), validate=False)


def se3_power(T: Poses, k) -> Poses:
    """Real power of relative motions: ``exp(k log T)``.

    Parameters
    ----------
    T : Poses, length N
        Relative motions (for example one inter-frame step).
    k : float or array_like, shape (N,)
        Exponent (a horizon in frames for constant-velocity extrapolation).
    """
    k = as_real_array(k, "k")
    return se3_exp(se3_log(T) * (k[:, None] if k.ndim else k))
