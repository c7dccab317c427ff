"""Trajectory alignment: the transform that brings estimated poses into the ground truth's frame.

An estimator (SLAM, visual odometry) reports poses in its own world frame: ORB-SLAM starts
at the identity, monocular methods have an arbitrary scale. Before per-frame errors
(and conformal scores) mean anything, the estimate must be expressed in the ground truth's
frame. :func:`align` fits that transform on paired camera-to-world poses, as evo does
(``evo_ape --align``, ``--correct_scale``, ``--align_origin``, ``--n_to_align``):

=========  ======================================================================
method     transform ``x -> s R x + t`` fitted on the camera centres
=========  ======================================================================
``none``   identity (``s = 1``, ``R = I``, ``t = 0``); no pair is used
``origin`` the rigid transform mapping est's first pose onto gt's first pose:
           ``R = R_gt[0] R_est[0]^T``, ``t = c_gt[0] - R c_est[0]``, ``s = 1``
``se3``    Umeyama (1991) least squares on the centres, scale fixed to 1
``sim3``   Umeyama (1991) least squares on the centres, with scale ``s > 0``
=========  ======================================================================

The fit uses only camera centres (as evo does), never rotations: a rotation error of the
estimator therefore stays in the aligned poses and in their scores. Applying an alignment
maps a camera-to-world pose ``(R_i, c_i)`` of the estimate's frame to
``(R R_i, s R c_i + t)`` in the ground truth's frame (:meth:`Alignment.apply`).

Umeyama's closed form (S. Umeyama, "Least-squares estimation of transformation parameters
between two point patterns", IEEE TPAMI 13(4), 1991): with centred clouds ``x`` (est) and
``y`` (gt), ``Sigma = y^T x / n = U D V^T``, ``S = diag(1, 1, sign(det U det V))``;
then ``R = U S V^T``, ``s = tr(D S) / var(x)``, ``t = mean(y) - s R mean(x)``. The sign
correction ``S`` makes ``R`` a rotation (never a reflection). The rotation is determined
only where the centres span a plane: collinear or identical centres are refused.

Numerical notes
---------------
* Centres are subtracted by their mean before the covariance is formed, so trajectories
  far from the origin (UTM coordinates, ECEF) keep their digits.
* Degeneracy is judged on the singular values of each centred cloud: the second largest
  must exceed ``1e-9`` times the largest (a relative test, independent of units).
* The fit squares distances (covariance, variance): a cloud whose spread (largest singular
  value of the centred centres) lies outside ``[1e-150, 1e150]`` would underflow to zero
  (a ``ZeroDivisionError`` in the scale) or overflow to infinity, and is refused in one
  line naming ``est`` or ``gt`` and the spread; rescale such a trajectory (to metres, say).
  Centres that are not finite are refused by :class:`~egocp.geometry.Poses` already.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from egocp.geometry.se3 import Poses

__all__ = ["Alignment", "ALIGN_METHODS", "align", "alignment_hint"]

#: The alignment methods :func:`align` knows, in order of increasing freedom.
ALIGN_METHODS = ("none", "origin", "se3", "sim3")

#: Relative size of the second singular value of a centred cloud below which its points
#: count as collinear (the rotation about their line is then undetermined).
_DEGENERATE_RTOL = 1e-9

#: Spread (largest singular value of a centred cloud) allowed for an se3/sim3 fit: squares of
#: values outside it underflow or overflow float64.
_SPREAD_RANGE = (1e-150, 1e150)


@dataclass(frozen=True, eq=False)
class Alignment:
    """A similarity transform ``x -> s R x + t`` from the estimate's frame to the ground truth's.

    Parameters
    ----------
    method : str
        One of :data:`ALIGN_METHODS`: how the transform was fitted.
    R : numpy.ndarray, shape (3, 3)
        Rotation (``det = +1``).
    t : numpy.ndarray, shape (3,)
        Translation, in the ground truth's units.
    s : float
        Scale (1 except for ``sim3``); ground-truth units per estimate unit.
    n_pairs : int
        How many (est, gt) pairs the fit used (0 for ``none``, 1 for ``origin``).
    """

    method: str
    R: np.ndarray
    t: np.ndarray
    s: float
    n_pairs: int

    def __post_init__(self):
        R = np.array(self.R, dtype=np.float64)
        t = np.array(self.t, dtype=np.float64).reshape(-1)
        if R.shape != (3, 3) or t.shape != (3,):
            raise ValueError(f"Alignment: expected R (3, 3) and t (3,), got {R.shape} and {t.shape}")
        R.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "s", float(self.s))
        object.__setattr__(self, "n_pairs", int(self.n_pairs))

    def apply(self, poses: Poses) -> Poses:
        """Map camera-to-world poses from the estimate's frame into the ground truth's frame.

        Parameters
        ----------
        poses : Poses, length N
            Camera-to-world poses in the estimate's frame.

        Returns
        -------
        Poses, length N
            ``R' = R_a R_i`` and ``c' = s R_a c_i + t``.
        """
        if not isinstance(poses, Poses):
            raise ValueError(f"poses: expected egocp.geometry.Poses, got {type(poses).__name__}")
        R = np.einsum("ij,njk->nik", self.R, poses.R)
        c = self.s * (poses.c @ self.R.T) + self.t
        return Poses(R, c, validate=False)

    def as_dict(self) -> dict:
        """The alignment as plain JSON types.

        Returns
        -------
        dict
            ``method`` (str), ``scale`` (float), ``rotation`` (3x3 nested lists, row-major),
            ``translation`` (3 floats, ground-truth units), ``n_pairs`` (int).
        """
        return {
            "method": self.method,
            "scale": self.s,
            "rotation": self.R.tolist(),
            "translation": self.t.tolist(),
            "n_pairs": self.n_pairs,
        }


def _identity(method: str, n_pairs: int) -> Alignment:
    return Alignment(method, np.eye(3), np.zeros(3), 1.0, n_pairs)


def _check_n(n, n_total: int) -> int:
    if n is None:
        return n_total
    if isinstance(n, bool):
        raise ValueError(f"n: expected a positive integer or None, got {n!r}")
    try:
        k = operator.index(n)
    except TypeError:
        raise ValueError(f"n: expected a positive integer or None, got {n!r}") from None
    if k <= 0:
        raise ValueError(f"n: must be a positive number of pairs, got {k}")
    if k > n_total:
        raise ValueError(f"n: asks for the first {k} pairs but est and gt hold only {n_total}")
    return k


def _check_spread(c: np.ndarray, name: str) -> None:
    """Refuse centres that do not span a plane (collinear or identical), or whose spread
    squared would underflow or overflow float64 (module notes)."""
    centred = c - c.mean(axis=0)
    if not np.isfinite(centred).all():
        raise ValueError(f"{name}: the {len(c)} camera centres used for the fit are too far apart for float64 "
                         "(their differences overflow); rescale the trajectory before aligning")
    sv = np.linalg.svd(centred, compute_uv=False)
    low, high = _SPREAD_RANGE
    if sv[0] != 0.0 and not low <= sv[0] <= high:
        size = "small" if sv[0] < low else "large"
        raise ValueError(
            f"{name}: the {len(c)} camera centres used for the fit spread over {sv[0]:.3g} units, too {size} "
            f"for an se3/sim3 fit in float64 (it squares distances; the spread must lie in [{low:g}, {high:g}]); "
            "rescale the trajectory (to metres, say) before aligning"
        )
    if sv[0] == 0.0 or sv[1] <= _DEGENERATE_RTOL * sv[0]:
        what = "all identical" if sv[0] == 0.0 else "collinear"
        raise ValueError(
            f"{name}: the {len(c)} camera centres used for the fit are {what}; the rotation "
            "of an se3/sim3 alignment is undetermined (use more pairs, or method='origin')"
        )


def _umeyama(x: np.ndarray, y: np.ndarray, with_scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """``(R, t, s)`` minimising ``sum ||y_i - (s R x_i + t)||^2`` (Umeyama 1991)."""
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    n = len(x)
    cov = yc.T @ xc / n
    U, D, Vt = np.linalg.svd(cov)
    S = np.ones(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2] = -1.0
    R = (U * S) @ Vt
    if with_scale:
        var_x = float(np.einsum("ij,ij->", xc, xc)) / n
        if not (math.isfinite(var_x) and var_x > 0):   # refused by _check_spread before; never a ZeroDivisionError
            raise ValueError(f"est: the variance of the camera centres is {var_x!r}; the sim3 scale is undetermined")
        s = float(np.dot(D, S)) / var_x
    else:
        s = 1.0
    t = my - s * (R @ mx)
    return R, t, s


def align(est: Poses, gt: Poses, method: str = "se3", n: int | None = None) -> Alignment:
    """Fit the transform that maps the estimate's frame onto the ground truth's.

    Parameters
    ----------
    est, gt : Poses, length N
        Paired camera-to-world poses: row ``i`` of ``est`` estimates row ``i`` of ``gt``
        (associate by timestamp first, e.g. with :func:`egocp.data.associate`).
    method : {"none", "origin", "se3", "sim3"}
        ``none``: identity; ``origin``: est's first pose onto gt's first pose (evo's
        ``--align_origin``); ``se3``: Umeyama on the centres, scale 1 (evo's ``--align``);
        ``sim3``: Umeyama with scale (evo's ``--align --correct_scale``).
    n : int, optional
        Fit on the first ``n`` pairs only (evo's ``--n_to_align``); default all ``N``.
        Ignored by ``none``; ``origin`` uses the first pair whatever ``n`` is.

    Returns
    -------
    Alignment
        ``R`` (3, 3), ``t`` (3,) in gt units, ``s``, ``n_pairs``; ``.apply(est)`` gives the
        estimate in gt's frame.

    Raises
    ------
    ValueError
        Naming the argument: an unknown ``method``; ``est``/``gt`` not :class:`Poses` or of
        different lengths; ``n`` not a positive integer or more than ``N``; fewer than 3
        pairs for ``se3``/``sim3`` (1 for ``origin``); centres that are collinear or all
        identical for ``se3``/``sim3``, or spread over less than 1e-150 or more than 1e150
        units (their squares leave float64).

    Examples
    --------
    >>> import numpy as np
    >>> from egocp.geometry import Poses
    >>> gt = Poses(np.tile(np.eye(3), (4, 1, 1)), np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.]]))
    >>> est = Poses(gt.R, 0.5 * gt.c + 2.0)          # half the scale, shifted
    >>> a = align(est, gt, "sim3")
    >>> round(a.s, 12), bool(np.allclose(a.apply(est).c, gt.c))
    (2.0, True)
    """
    if method not in ALIGN_METHODS:
        raise ValueError(f"method: expected one of {', '.join(ALIGN_METHODS)}, got {method!r}")
    for name, p in (("est", est), ("gt", gt)):
        if not isinstance(p, Poses):
            raise ValueError(f"{name}: expected egocp.geometry.Poses, got {type(p).__name__}")
    if len(est) != len(gt):
        raise ValueError(f"est, gt: mismatched lengths ({len(est)} and {len(gt)} poses); "
                         "they must be paired row by row (associate them first)")
    k = _check_n(n, len(est))
    if method == "none":
        return _identity(method, 0)
    if method == "origin":
        if len(est) == 0:
            raise ValueError("est, gt: method='origin' needs at least 1 pair, got 0")
        R = gt.R[0] @ est.R[0].T
        return Alignment(method, R, gt.c[0] - R @ est.c[0], 1.0, 1)
    if k < 3:
        raise ValueError(f"n: method={method!r} needs at least 3 pairs, got {k}"
                         if n is not None and len(est) >= 3 else
                         f"est, gt: method={method!r} needs at least 3 pairs, got {k}")
    x, y = est.c[:k], gt.c[:k]
    _check_spread(x, "est")
    _check_spread(y, "gt")
    R, t, s = _umeyama(x, y, with_scale=(method == "sim3"))
    return Alignment(method, R, t, s, k)


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return math.sqrt(float(np.mean(np.einsum("ij,ij->i", a - b, a - b))))


def alignment_hint(est: Poses, gt: Poses, threshold: float = 10.0) -> str | None:
    """A warning where unaligned paired poses look like they live in different frames.

    Fits ``sim3`` on all pairs and compares the RMS camera-centre distance before and
    after; a fall by ``threshold`` times or more means the raw errors are mostly the frame
    difference, not the estimator's error.

    Parameters
    ----------
    est, gt : Poses, length N
        Paired camera-to-world poses, not aligned.
    threshold : float, default 10
        Smallest ratio ``rms_before / rms_after`` that triggers the warning (> 0).

    Returns
    -------
    str or None
        One line quoting both RMS values (gt units) and naming ``--align sim3`` (as
        docs/calibrate.md does; where the fitted scale is within 1% of 1 it adds that ``--align se3``
        gives nearly the same); None where the alignment
        would not help that much, or where no sim3 fit is possible (fewer than 3 pairs,
        collinear centres).
    """
    try:
        thr = float(threshold)
    except (TypeError, ValueError):
        raise ValueError(f"threshold: expected a number > 0, got {threshold!r}") from None
    if not (math.isfinite(thr) and thr > 0):
        raise ValueError(f"threshold: expected a finite number > 0, got {threshold!r}")
    try:
        fit = align(est, gt, "sim3")
    except ValueError:
        if isinstance(est, Poses) and isinstance(gt, Poses) and len(est) == len(gt):
            return None          # too few pairs or degenerate centres: no hint possible
        raise
    before = _rms(est.c, gt.c)
    after = _rms(fit.apply(est).c, gt.c)
    if before == 0.0 or before < thr * after:
        return None
    rigid = (f"; the fitted scale is within 1% of 1, so --align se3 (rigid) gives nearly the same"
             if abs(fit.s - 1.0) <= 0.01 else "")
    return (f"est and gt look like they are in different frames: the RMS camera-centre "
            f"distance is {before:.6g} unaligned but {after:.6g} after a Sim(3) fit "
            f"(scale {fit.s:.6g}); pass --align sim3 to align the estimate first{rigid}")
