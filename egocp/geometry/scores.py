"""Non-conformity scores between true and predicted camera poses.

* :func:`geodesic_score` (the method's score): ``sqrt(w_rot * theta^2 + w_trans * |c - c_hat|^2)``
  with ``theta = ||log(R^T R_hat)||`` in radians and camera centres ``c`` in scene units.
  Centres, not world-to-camera translations, are compared: ``t = -R^T c`` mixes the
  rotation error into the translation error.
* :func:`euclidean_score` (the flat baselines): ``chordal`` uses the Frobenius distance of
  the rotation matrices, ``||R - R_hat||_F = 2 sqrt(2) sin(theta / 2)``, a monotone
  function of ``theta`` for rotation alone (so on rotation alone it ranks frames exactly as
  the geodesic angle does; the two differ once rotation and translation are mixed, and
  in how large rotations are weighed). ``vector`` is the L2 distance of the stored
  world-to-camera 7-vectors ``[qw, qx, qy, qz, tx, ty, tz]`` as a careless user would
  compute it (quaternion signs canonicalised to ``w >= 0``).

Weights are fixed before calibration (defaults 1, 1, the paper's) or, with
:func:`balanced_rotation_weight`, fitted on the calibration pairs alone (never on test
pairs). With the paper's weights and centres in millimetres a rotation error of 1 degree
weighs as much as 0.017 mm, so the geodesic score is, in effect, the centre distance and
its region's rotation bound is 180 degrees; the balanced weight makes one median rotation
error weigh as much as one median centre error.
"""

from __future__ import annotations

import numpy as np

from egocp.geometry.se3 import Poses
from egocp.geometry.validation import as_real_array, check_int, check_weight, check_weights

__all__ = ["geodesic_score", "euclidean_score", "radius_to_extent", "balanced_rotation_weight", "SCORE_KINDS"]

#: Score names understood by :func:`score` and the command line.
SCORE_KINDS = ("geodesic", "chordal", "vector")

#: Pairs per chunk of the structure-of-arrays kernel (keeps the working set in L2 cache).
_CHUNK = 4096


def _stable_norm(d: np.ndarray) -> np.ndarray:
    """Row norms (M,) of ``d`` (M, 3) without overflow in the squares (``1e200`` apart is fine)."""
    m = np.abs(d).max(axis=1)
    safe = np.where(m > 0, m, 1.0)
    return m * np.sqrt(np.einsum("ij,ij->i", d / safe[:, None], d / safe[:, None]))


def _rescore_overflow(out: np.ndarray, rot: np.ndarray, d: np.ndarray, w_rot: float, w_trans: float,
                      start: int = 0) -> None:
    """Recompute in place the entries of ``out`` that overflowed: ``hypot`` of the two parts.

    ``rot`` (M,) is the unweighted rotation part (an angle or a chordal norm, never large),
    ``d`` (M, 3) the translation difference. An entry still infinite (a difference beyond the
    largest float) is refused, naming the pair.
    """
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size == 0:
        return
    with np.errstate(over="ignore", invalid="ignore"):
        out[bad] = np.hypot(np.sqrt(w_rot) * rot[bad], np.sqrt(w_trans) * _stable_norm(d[bad]))
    still = bad[~np.isfinite(out[bad])]
    if still.size:
        i = int(still[0])
        raise ValueError(f"true, pred: the centres of pair {start + i} are farther apart than a float can hold "
                         f"({d[i].tolist()})")


def _check_pair(true: Poses, pred: Poses) -> int:
    for name, p in (("true", true), ("pred", pred)):
        if not isinstance(p, Poses):
            raise ValueError(f"{name}: expected egocp.geometry.Poses, got {type(p).__name__}")
    if len(true) != len(pred):
        raise ValueError(f"mismatched lengths: true={len(true)}, pred={len(pred)}")
    return len(true)


def _squared_angle_chunk(a: np.ndarray, b: np.ndarray, buf: dict) -> np.ndarray:
    """``theta^2`` of ``Ra^T Rb`` for one chunk in structure-of-arrays layout.

    ``a, b`` are (9, m) with row ``3 i + j`` holding entry ``(i, j)``. Uses
    ``2 cos t = tr(Ra^T Rb) - 1 = sum(a * b) - 1`` and ``2 sin t = |sum_i b_i x a_i|``
    over matrix rows, then ``atan2``: accurate over the whole range [0, pi].
    """
    t, u, tr, v = buf["t"], buf["u"], buf["tr"], buf["v"]
    np.multiply(a[0], b[0], out=tr)
    for j in range(1, 9):
        np.multiply(a[j], b[j], out=t)
        tr += t
    v[...] = 0.0
    for i in range(3):
        a0, a1, a2 = a[3 * i], a[3 * i + 1], a[3 * i + 2]
        b0, b1, b2 = b[3 * i], b[3 * i + 1], b[3 * i + 2]
        for comp, (p, q, r, s) in enumerate(((b1, a2, b2, a1), (b2, a0, b0, a2), (b0, a1, b1, a0))):
            np.multiply(p, q, out=t)
            np.multiply(r, s, out=u)
            t -= u
            v[comp] += t
    np.multiply(v, v, out=v)
    np.add(v[0], v[1], out=t)
    t += v[2]
    np.sqrt(t, out=t)
    tr -= 1.0
    np.arctan2(t, tr, out=t)
    t *= t
    return t


def _buffers(m: int) -> dict:
    return {"a": np.empty((9, m)), "b": np.empty((9, m)), "v": np.empty((3, m)),
            "t": np.empty(m), "u": np.empty(m), "tr": np.empty(m)}


def geodesic_score(true: Poses, pred: Poses, w_rot: float = 1.0, w_trans: float = 1.0,
                   chunk: int = _CHUNK) -> np.ndarray:
    """Geodesic SE(3) score ``sqrt(w_rot theta^2 + w_trans ||c - c_hat||^2)``.

    Parameters
    ----------
    true, pred : Poses, length N
        Ground-truth and predicted camera-to-world poses.
    w_rot : float
        Weight of the squared rotation angle (rad^-2 times score units squared).
    w_trans : float
        Weight of the squared centre distance (scene units^-2 times score units squared).
    chunk : int
        Pairs per kernel chunk (a positive integer; memory stays at the output plus
        O(chunk)).

    Returns
    -------
    numpy.ndarray, shape (N,)
        Scores, ``theta`` in radians in [0, pi].
    """
    n = _check_pair(true, pred)
    w_rot, w_trans = check_weights(w_rot, w_trans)
    chunk = check_int(chunk, "chunk", minimum=1)
    out = np.empty(n)
    if n == 0:
        return out
    A9, B9 = true.R.reshape(n, 9), pred.R.reshape(n, 9)
    buf = _buffers(min(chunk, n))
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        if e - s != buf["t"].shape[0]:
            buf = _buffers(e - s)
        a, b = buf["a"], buf["b"]
        a[...] = A9[s:e].T
        b[...] = B9[s:e].T
        theta2 = _squared_angle_chunk(a, b, buf)
        if w_rot != 1.0:
            theta2 *= w_rot
        with np.errstate(over="ignore"):   # centres ~1e154 apart: rescored below without squares
            d = true.c[s:e] - pred.c[s:e]
            dd = np.einsum("ij,ij->i", d, d)
            if w_trans != 1.0:
                dd *= w_trans
            theta2 += dd
        np.sqrt(theta2, out=out[s:e])
        if not np.isfinite(out[s:e]).all():
            _rescore_overflow(out[s:e], np.sqrt(_squared_angle_chunk(a, b, buf)), d, w_rot, w_trans, s)
    return out


def euclidean_score(true: Poses, pred: Poses, kind: str = "chordal", w_rot: float = 1.0,
                    w_trans: float = 1.0) -> np.ndarray:
    """Flat (Euclidean) baseline scores.

    Parameters
    ----------
    true, pred : Poses, length N
    kind : {"chordal", "vector"}
        ``chordal``: ``sqrt(w_rot ||R - R_hat||_F^2 + w_trans ||c - c_hat||^2)``.
        ``vector``: ``sqrt(w_rot ||q - q_hat||^2 + w_trans ||t - t_hat||^2)`` on the
        world-to-camera 7-vectors as stored by EPIC-Fields/COLMAP.
    w_rot, w_trans : float
        Fixed weights of the rotation and translation parts.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    n = _check_pair(true, pred)
    w_rot, w_trans = check_weights(w_rot, w_trans)
    with np.errstate(over="ignore"):
        rot2, d = _flat_parts(true, pred, kind, n)
        out = np.sqrt(w_rot * rot2 + w_trans * np.einsum("ij,ij->i", d, d))
    _rescore_overflow(out, np.sqrt(rot2), d, w_rot, w_trans)
    return out


def _flat_parts(true: Poses, pred: Poses, kind: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Squared rotation part (N,) and translation difference (N, 3) of a flat score."""
    if kind == "chordal":
        dR = (true.R - pred.R).reshape(n, 9)
        rot2 = np.einsum("ij,ij->i", dR, dR)
        d = true.c - pred.c
    elif kind == "vector":
        qa, ta = true.to_w2c()
        qb, tb = pred.to_w2c()
        dq = qa - qb
        rot2 = np.einsum("ij,ij->i", dq, dq)
        d = ta - tb
    else:
        raise ValueError(f"kind: expected 'chordal' or 'vector', got {kind!r}")
    return rot2, d


def score(true: Poses, pred: Poses, kind: str = "geodesic", w_rot: float = 1.0,
          w_trans: float = 1.0) -> np.ndarray:
    """Dispatch by name to :func:`geodesic_score` or :func:`euclidean_score`."""
    if kind == "geodesic":
        return geodesic_score(true, pred, w_rot, w_trans)
    if kind in ("chordal", "vector"):
        return euclidean_score(true, pred, kind, w_rot, w_trans)
    raise ValueError(f"score kind: expected one of {SCORE_KINDS}, got {kind!r}")


def radius_to_extent(radius, kind: str = "geodesic", w_rot: float = 1.0,
                     w_trans: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The largest pure rotation and pure translation error a score radius admits.

    Parameters
    ----------
    radius : float or array_like, shape (N,)
        Region radii in score units (``inf`` allowed: the whole space).
    kind : {"geodesic", "chordal"}
        The score the radius refers to. ``vector`` has no separable answer (its
        translation part changes with rotation) and is refused.
    w_rot, w_trans : float
        The weights the score was computed with.

    Returns
    -------
    rotation_deg : numpy.ndarray
        Largest rotation error (degrees, at most 180) with zero centre error.
    translation : numpy.ndarray
        Largest centre error (scene units) with zero rotation error; ``inf`` for
        ``w_trans = 0``.
    """
    r = as_real_array(radius, "radius")
    if np.any(np.isnan(r)) or np.any(r < 0):
        raise ValueError("radius: must be >= 0 (inf allowed)")
    w_rot, w_trans = check_weight(w_rot, "w_rot"), check_weight(w_trans, "w_trans")
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "geodesic":
            rot = np.minimum(np.pi, r / np.sqrt(w_rot)) if w_rot > 0 else np.full_like(r, np.pi)
        elif kind == "chordal":
            if w_rot > 0:
                rot = 2.0 * np.arcsin(np.minimum(1.0, r / (2.0 * np.sqrt(2.0 * w_rot))))
            else:
                rot = np.full_like(r, np.pi)
        else:
            raise ValueError(f"kind: region extents exist for 'geodesic' and 'chordal', got {kind!r}")
        trans = r / np.sqrt(w_trans) if w_trans > 0 else np.full_like(r, np.inf)
    rot = np.where(np.isnan(rot), np.pi, rot)
    return np.degrees(rot), trans


def balanced_rotation_weight(rotation_rad, centre_err) -> float:
    """The rotation weight ``w_rot = l^2`` that balances the geodesic score's two parts.

    ``l = median(centre error) / median(rotation angle)`` (scene units per radian), so that
    with ``w_trans = 1`` a median rotation error adds as much to the score as a median centre
    error. Fit it on the calibration pairs only: the test pairs must not choose the score.

    Parameters
    ----------
    rotation_rad : array_like, shape (N,)
        Rotation errors ``theta`` of the calibration pairs (radians, >= 0).
    centre_err : array_like, shape (N,)
        Camera-centre errors ``||c - c_hat||`` of the same pairs (scene units, >= 0).

    Returns
    -------
    float
        ``l^2`` in scene units squared per radian squared.

    Raises
    ------
    ValueError
        For empty, mismatched, negative or non-finite inputs, or where either median is 0
        (no scale to balance: half the pairs are exact in rotation or in centre).
    """
    theta = as_real_array(rotation_rad, "rotation_rad").ravel()
    dist = as_real_array(centre_err, "centre_err").ravel()
    if theta.size == 0 or theta.shape != dist.shape:
        raise ValueError(f"rotation_rad, centre_err: expected two equal non-empty arrays, got "
                         f"{theta.shape} and {dist.shape}")
    for name, v in (("rotation_rad", theta), ("centre_err", dist)):
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"{name}: errors must be finite and >= 0")
    m_theta, m_dist = float(np.median(theta)), float(np.median(dist))
    if m_theta <= 0 or m_dist <= 0:
        raise ValueError(f"balanced weight: the median rotation error ({m_theta:g} rad) and the median centre "
                         f"error ({m_dist:g}) must both be > 0")
    return (m_dist / m_theta) ** 2
