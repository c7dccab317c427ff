"""Rotations: unit quaternions (w-first), rotation matrices, exp/log maps and angles.

All functions are batched over a leading axis ``N`` and work in float64. A single item
(``(3, 3)``, ``(4,)`` or ``(3,)``) is accepted and returned with the same single shape.

Numerical notes
---------------
* The rotation angle is never computed as ``arccos((tr R - 1) / 2)``: that form returns 0
  for angles below about 1e-8 rad and loses half of its digits near pi. We use
  ``atan2(|vee(R - R^T)|, tr R - 1)``, whose absolute error is a few ulp over [0, pi].
* The logarithm goes through the quaternion (Shepperd's method picks the best-conditioned
  diagonal), with the sign fixed to ``w >= 0`` so that the angle lies in [0, pi]; kornia's
  ``So3.log`` does not fix the sign and can return angles above pi.
"""

from __future__ import annotations

import numpy as np

from egocp.geometry.validation import as_real_array, QUAT_NORM_TOL, as_finite_array, check_rotations

__all__ = [
    "hat",
    "vee",
    "quat_wxyz_to_matrix",
    "matrix_to_quat_wxyz",
    "canonical_quat_wxyz",
    "so3_exp",
    "so3_log",
    "rotation_angle",
    "relative_rotation_angle_parts",
]


def _batch(x: np.ndarray, single_ndim: int) -> tuple[np.ndarray, bool]:
    single = x.ndim == single_ndim
    return (x[None] if single else x), single


def hat(omega) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector.

    Parameters
    ----------
    omega : array_like, shape (N, 3) or (3,)

    Returns
    -------
    numpy.ndarray, shape (N, 3, 3) or (3, 3)
        ``hat(w) @ x == cross(w, x)``.
    """
    w, single = _batch(as_real_array(omega, "omega"), 1)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out[0] if single else out


def vee(M) -> np.ndarray:
    """Inverse of :func:`hat` applied to the antisymmetric part ``(M - M^T) / 2``.

    Parameters
    ----------
    M : array_like, shape (N, 3, 3) or (3, 3)

    Returns
    -------
    numpy.ndarray, shape (N, 3) or (3,)
    """
    A, single = _batch(np.asarray(M, dtype=np.float64), 2)
    out = 0.5 * np.stack(
        [A[:, 2, 1] - A[:, 1, 2], A[:, 0, 2] - A[:, 2, 0], A[:, 1, 0] - A[:, 0, 1]], axis=-1
    )
    return out[0] if single else out


def canonical_quat_wxyz(q) -> np.ndarray:
    """Flip the sign of quaternions so that ``w >= 0``.

    For ``w == 0`` (a half turn) the first non-zero of ``x, y, z`` is made positive, so
    that equal rotations always map to equal quaternions.

    Parameters
    ----------
    q : array_like, shape (N, 4) or (4,)
        Quaternions ``[w, x, y, z]``.
    """
    q, single = _batch(np.array(q, dtype=np.float64), 1)
    key = q[:, 0].copy()
    for j in (1, 2, 3):
        zero = key == 0
        key[zero] = q[zero, j]
    q[key < 0] *= -1.0
    return q[0] if single else q


def quat_wxyz_to_matrix(q, name: str = "q", tol: float = QUAT_NORM_TOL) -> np.ndarray:
    """Rotation matrices from unit quaternions ``[w, x, y, z]``.

    Quaternions are normalised when ``|1 - ||q||| <= tol`` and refused beyond it.

    Parameters
    ----------
    q : array_like, shape (N, 4) or (4,)
        Quaternions, w first.
    name : str
        Argument name used in error messages.
    tol : float
        Allowed deviation of the norm from 1.

    Returns
    -------
    numpy.ndarray, shape (N, 3, 3) or (3, 3)

    Raises
    ------
    ValueError
        For non-finite entries or a norm outside ``1 +- tol`` (the first bad index is named).
    """
    single = np.ndim(q) == 1
    q = as_finite_array(q, name, tail=(4,))
    norm = np.linalg.norm(q, axis=1)
    bad = np.abs(1.0 - norm) > tol
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: quaternion at index {i} has norm {norm[i]:.6g}, "
            f"outside 1 +- {tol:g} (refusing to normalise)"
        )
    R = _unit_quat_to_matrix(q / norm[:, None])
    return R[0] if single else R


def _unit_quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat_wxyz(R, name: str = "R", check: bool = True) -> np.ndarray:
    """Unit quaternions ``[w, x, y, z]`` with ``w >= 0`` from rotation matrices.

    Uses Shepperd's method: of the four algebraically equivalent formulas the one with the
    largest pivot is used, so the result is accurate over the whole rotation range.

    Parameters
    ----------
    R : array_like, shape (N, 3, 3) or (3, 3)
        Rotation matrices.
    check : bool
        Refuse matrices that are not orthonormal within 1e-6 or have ``det <= 0``.

    Returns
    -------
    numpy.ndarray, shape (N, 4) or (4,)
        Canonical sign (see :func:`canonical_quat_wxyz`).
    """
    single = np.ndim(R) == 2
    R = as_finite_array(R, name, tail=(3, 3))
    if check:
        check_rotations(R, name)
    q = _matrix_to_quat_unchecked(R)
    q = canonical_quat_wxyz(q)
    return q[0] if single else q


def _matrix_to_quat_unchecked(R: np.ndarray) -> np.ndarray:
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    pivots = np.stack(
        [1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22],
        axis=1,
    )
    choice = pivots.argmax(axis=1)
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    cand = np.stack(
        [
            np.stack([pivots[:, 0], d21, d02, d10], axis=1),
            np.stack([d21, pivots[:, 1], s01, s02], axis=1),
            np.stack([d02, s01, pivots[:, 2], s12], axis=1),
            np.stack([d10, s02, s12, pivots[:, 3]], axis=1),
        ],
        axis=1,
    )
    q = cand[np.arange(len(R)), choice]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def so3_exp(omega, name: str = "omega") -> np.ndarray:
    """Exponential map: rotation vector (axis times angle, radians) to rotation matrix.

    Computed through the quaternion ``[cos(t/2), sin(t/2)/t * omega]`` with a sinc that is
    exact at ``t = 0``, so tiny rotations keep all their digits.

    Parameters
    ----------
    omega : array_like, shape (N, 3) or (3,)
        Rotation vectors in radians.

    Returns
    -------
    numpy.ndarray, shape (N, 3, 3) or (3, 3)
    """
    single = np.ndim(omega) == 1
    w = as_finite_array(omega, name, tail=(3,))
    theta = np.linalg.norm(w, axis=1)
    q = np.empty((len(w), 4))
    q[:, 0] = np.cos(0.5 * theta)
    q[:, 1:] = (0.5 * np.sinc(theta / (2 * np.pi)))[:, None] * w
    R = _unit_quat_to_matrix(q)
    return R[0] if single else R


def so3_log(R, name: str = "R", check: bool = True) -> np.ndarray:
    """Logarithm map: rotation matrix to rotation vector with angle in [0, pi].

    Parameters
    ----------
    R : array_like, shape (N, 3, 3) or (3, 3)
        Rotation matrices.
    check : bool
        Validate orthonormality (see :func:`egocp.geometry.validation.check_rotations`).

    Returns
    -------
    numpy.ndarray, shape (N, 3) or (3,)
        Rotation vectors in radians. At exactly pi the axis sign is the canonical one of
        :func:`canonical_quat_wxyz`.
    """
    single = np.ndim(R) == 2
    R = as_finite_array(R, name, tail=(3, 3))
    if check:
        check_rotations(R, name)
    q = canonical_quat_wxyz(_matrix_to_quat_unchecked(R))
    out = _quat_log(q)
    return out[0] if single else out


def _quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of canonical (w >= 0) unit quaternions."""
    w, v = q[:, 0], q[:, 1:]
    n = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(n, w)
    # angle / n -> 2 / w as n -> 0 (w is then close to 1, never 0).
    small = n < 1e-8
    scale = np.where(small, 2.0 / np.where(small, w, 1.0), angle / np.where(small, 1.0, n))
    return scale[:, None] * v


def relative_rotation_angle_parts(Ra: np.ndarray, Rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(2 sin t, 2 cos t)`` of the angle ``t`` of ``Ra^T Rb`` without forming the product.

    ``tr(Ra^T Rb) = sum_ij Ra_ij Rb_ij`` and ``vee(M - M^T)`` of ``M = Ra^T Rb`` equals
    ``sum_i b_i x a_i`` over the rows ``a_i, b_i`` of ``Ra, Rb``.

    Parameters
    ----------
    Ra, Rb : numpy.ndarray, shape (N, 3, 3)

    Returns
    -------
    two_sin, two_cos : numpy.ndarray, shape (N,)
    """
    two_cos = np.einsum("nij,nij->n", Ra, Rb) - 1.0
    v = np.cross(Rb, Ra, axis=2).sum(axis=1)
    return np.linalg.norm(v, axis=1), two_cos


def rotation_angle(Ra, Rb=None, check: bool = True) -> np.ndarray:
    """Geodesic angle between rotations: ``|| log(Ra^T Rb) ||`` in radians, in [0, pi].

    Parameters
    ----------
    Ra : array_like, shape (N, 3, 3) or (3, 3)
        First rotations.
    Rb : array_like, shape (N, 3, 3) or (3, 3), optional
        Second rotations; when omitted the angle of ``Ra`` itself is returned.
    check : bool
        Validate that the inputs are rotations.

    Returns
    -------
    numpy.ndarray, shape (N,) or ()
        Angles in radians, accurate to a few 1e-16 rad absolute over [0, pi] (including
        1e-9 rad and pi - 1e-9, where ``arccos`` of the trace fails).
    """
    single = np.ndim(Ra) == 2 and (Rb is None or np.ndim(Rb) == 2)
    A = as_finite_array(Ra, "Ra", tail=(3, 3))
    B = np.broadcast_to(np.eye(3), A.shape) if Rb is None else as_finite_array(Rb, "Rb", tail=(3, 3))
    if len(A) != len(B):
        if len(A) == 1:
            A = np.broadcast_to(A, B.shape)
        elif len(B) == 1:
            B = np.broadcast_to(B, A.shape)
        else:
            raise ValueError(f"mismatched lengths: Ra={len(A)}, Rb={len(B)}")
    if check:
        check_rotations(np.ascontiguousarray(A), "Ra")
        if Rb is not None:
            check_rotations(np.ascontiguousarray(B), "Rb")
    two_sin, two_cos = relative_rotation_angle_parts(A, B)
    theta = np.arctan2(two_sin, two_cos)
    return theta[0] if single else theta
