"""Simultaneous rotation and centre bounds for camera poses: :class:`BoxCP`.

The geodesic ball of :class:`egocp.PoseCP` bounds one mixed score; a reader of ``evo_ape``
reads two errors, the rotation angle and the camera-centre distance. :class:`BoxCP` gives
one region in that form, "rotation <= X deg and centre <= Y units", with the split-CP
guarantee for the two bounds jointly.

Each calibration pair ``i`` gets the max-normalised score

    ``s_i = max(theta_i / m_rot, ||c_i - c_hat_i|| / m_trans)``,

``theta_i`` its rotation angle (radians), ``m_rot`` and ``m_trans`` the medians of the
rotation angles and of the centre errors over the calibration pairs. Split CP on ``s``
gives one threshold ``q`` (the ``ceil((n + 1)(1 - alpha))``-th smallest score, exactly as
:func:`egocp.conformal.conformal_quantile`), and

    ``s <= q``  if and only if  ``theta <= q * m_rot`` and ``||c - c_hat|| <= q * m_trans``,

so for exchangeable calibration and test pairs at least ``1 - alpha`` of test pairs satisfy
both bounds at once. The medians are functions of the calibration pairs alone (never of the
test pair), as the balanced weight of :class:`~egocp.PoseCP`; they make the score unitless,
so the region does not depend on the length unit (metres or millimetres give the same
angle bound), unlike a geodesic ball with a fixed ``w_rot``.

numpy only (with :mod:`egocp.geometry` and :mod:`egocp.conformal.split`).
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

from egocp.conformal.split import conformal_quantile, min_calibration_size
from egocp.geometry import Poses, rotation_angle
from egocp.geometry.validation import check_alpha

__all__ = ["BoxCP", "BoxRegion", "box_errors"]


class BoxRegion(NamedTuple):
    """A box region's two bounds, holding jointly.

    Attributes
    ----------
    rotation_deg : float
        Largest rotation angle (degrees, at most 180) inside the region.
    translation : float
        Largest camera-centre error (scene units) inside the region.
    """

    rotation_deg: float
    translation: float

    def __repr__(self) -> str:
        return (f"BoxRegion(rotation_deg={self.rotation_deg:.4g}, translation={self.translation:.4g}; "
                "both bounds jointly)")


def _as_pairs(true, pred) -> tuple[Poses, Poses]:
    for name, x in (("true", true), ("pred", pred)):
        if not isinstance(x, Poses):
            if hasattr(x, "poses") and hasattr(x, "timestamps"):
                raise ValueError(f"{name}: got a {type(x).__name__} (timestamped poses); BoxCP takes "
                                 "egocp.geometry.Poses pairs: pair the two trajectories by timestamp first "
                                 "(egocp.data.associate) and pass gt.poses[ib], est.poses[ia]")
            raise ValueError(f"{name}: expected egocp.geometry.Poses (camera-to-world R (N, 3, 3), c (N, 3)), "
                             f"got {type(x).__name__}")
    if len(true) != len(pred):
        raise ValueError(f"true, pred: mismatched lengths: true={len(true)}, pred={len(pred)}")
    return true, pred


def box_errors(true: Poses, pred: Poses) -> tuple[np.ndarray, np.ndarray]:
    """Rotation angle and camera-centre error of each pose pair.

    Parameters
    ----------
    true, pred : Poses, length N
        Ground-truth and estimated camera-to-world poses, paired by index.

    Returns
    -------
    theta, centre : numpy.ndarray, shape (N,), shape (N,)
        ``theta`` in radians, in [0, pi]; ``centre = ||c - c_hat||`` in scene units.
    """
    true, pred = _as_pairs(true, pred)
    theta = np.atleast_1d(rotation_angle(true.R, pred.R, check=False))
    return theta, np.linalg.norm(true.c - pred.c, axis=1)


class BoxCP:
    """Split conformal rotation and centre bounds that hold jointly (the box region).

    Parameters
    ----------
    alpha : float, default 0.1
        Target miscoverage in the open interval (0, 1): at least ``1 - alpha`` of
        exchangeable test pairs lie within both bounds.

    Attributes
    ----------
    m_rot_ : float
        Median rotation angle of the calibration pairs (radians, > 0).
    m_trans_ : float
        Median camera-centre error of the calibration pairs (scene units, > 0).
    threshold_ : float
        ``q``: the split-CP threshold of the max-normalised scores (unitless); ``inf``
        where the calibration set is too small for ``alpha``.
    n_cal_ : int
        Number of calibration pairs.
    calibration_scores_ : numpy.ndarray, shape (n_cal,)
        The max-normalised calibration scores.

    Notes
    -----
    The medians come from the calibration pairs, which makes the calibration scores very
    slightly non-exchangeable with a test score (as a balanced weight does); one pair moves
    a median little and the coverage stays at ``1 - alpha`` up to that small effect (the
    tests check it). For an exact guarantee fix the medians on a separate split.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> rng = np.random.default_rng(0)
    >>> true = Poses(Rotation.random(1000, random_state=1).as_matrix(), rng.normal(size=(1000, 3)))
    >>> noise = Rotation.from_rotvec(rng.normal(scale=0.05, size=(1000, 3))).as_matrix()
    >>> pred = Poses(true.R @ noise, true.c + rng.normal(scale=0.1, size=(1000, 3)))
    >>> box = BoxCP(alpha=0.1).calibrate(true[:500], pred[:500])
    >>> box.region_size()                        # degrees and scene units, jointly
    BoxRegion(rotation_deg=8.176, translation=0.2767; both bounds jointly)
    >>> float(box.covers(true[500:], pred[500:]).mean())
    0.912
    """

    def __init__(self, alpha=0.1):
        check_alpha(alpha)
        self.alpha = alpha

    def __repr__(self) -> str:
        if not hasattr(self, "threshold_"):
            return f"BoxCP(alpha={self.alpha!r}; not calibrated)"
        return (f"BoxCP(alpha={self.alpha!r}; n_cal={self.n_cal_}, m_rot_={math.degrees(self.m_rot_):.3g} deg, "
                f"m_trans_={self.m_trans_:.3g}, threshold_={self.threshold_:.3g})")

    def _check_fitted(self, method: str) -> None:
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"BoxCP.{method}: this BoxCP is not calibrated yet; call calibrate(true, pred) first")

    def calibrate(self, true, pred) -> "BoxCP":
        """Fit the two medians and the threshold on calibration pose pairs.

        Parameters
        ----------
        true, pred : Poses, length N
            Ground-truth and estimated camera-to-world poses of the calibration pairs.

        Returns
        -------
        BoxCP
            ``self``, calibrated.

        Raises
        ------
        ValueError
            Inputs that are not :class:`~egocp.geometry.Poses` or differ in length, an empty
            set, and a median that is 0 (at least half the pairs have an exact rotation, or
            an exact centre: that part cannot be normalised, and its bound would be 0).

        Warns
        -----
        UserWarning
            Where ``N < ceil(1 / alpha) - 1``: the threshold is infinite (180 degrees, an
            infinite centre bound); the warning says how many pairs are needed.
        """
        check_alpha(self.alpha)
        theta, centre = box_errors(true, pred)
        if len(theta) == 0:
            raise ValueError("true, pred: empty: calibration needs at least one pose pair")
        m_rot, m_trans = float(np.median(theta)), float(np.median(centre))
        for part, m, what in (("rotation angle", m_rot, "an exact rotation"),
                              ("camera-centre error", m_trans, "an exact centre")):
            if not m > 0:
                raise ValueError(f"BoxCP.calibrate: the median {part} of the {len(theta)} calibration pairs is 0 "
                                 f"(at least half of them have {what}), so that part cannot be normalised; the box "
                                 "region needs errors in both parts (use PoseCP's geodesic ball instead)")
        s = np.maximum(theta / m_rot, centre / m_trans)
        with warnings.catch_warnings():     # too few pairs: said below, in BoxCP's words
            warnings.simplefilter("ignore", UserWarning)
            q = conformal_quantile(s, self.alpha)
        self.m_rot_, self.m_trans_, self.threshold_ = m_rot, m_trans, float(q)
        self.n_cal_, self.calibration_scores_ = len(s), s
        if math.isinf(q):
            warnings.warn(
                f"BoxCP.calibrate: n_cal={len(s)} calibration pairs are too few for alpha={self.alpha}; the "
                "threshold is infinite (180 degrees, an infinite centre bound). Need at least "
                f"{min_calibration_size(self.alpha)} pairs (ceil(1/alpha) - 1).", UserWarning, stacklevel=2)
        return self

    def scores(self, true, pred) -> np.ndarray:
        """Max-normalised scores of pose pairs with the fitted medians.

        Parameters
        ----------
        true, pred : Poses, length N

        Returns
        -------
        numpy.ndarray, shape (N,)
            ``max(theta / m_rot_, ||c - c_hat|| / m_trans_)`` (unitless).
        """
        self._check_fitted("scores")
        theta, centre = box_errors(true, pred)
        return np.maximum(theta / self.m_rot_, centre / self.m_trans_)

    def covers(self, true, pred) -> np.ndarray:
        """Whether each true pose lies within both bounds around its predicted pose.

        Parameters
        ----------
        true, pred : Poses, length N
            Test ground-truth and predicted camera-to-world poses, paired by index.

        Returns
        -------
        numpy.ndarray of bool, shape (N,)
            ``theta <= threshold_ * m_rot_`` and ``||c - c_hat|| <= threshold_ * m_trans_``.
        """
        return self.scores(true, pred) <= self.threshold_

    def region_size(self) -> BoxRegion:
        """The two bounds, in degrees and scene units; they hold jointly.

        Returns
        -------
        BoxRegion
            ``rotation_deg = min(180, degrees(threshold_ * m_rot_))``, ``translation =
            threshold_ * m_trans_``; an infinite threshold gives 180 degrees and ``inf``.
        """
        self._check_fitted("region_size")
        q = self.threshold_
        rot = 180.0 if math.isinf(q) else min(180.0, math.degrees(q * self.m_rot_))
        return BoxRegion(float(rot), float(q * self.m_trans_))
