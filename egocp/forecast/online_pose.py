"""Pose-level online conformal prediction with delayed truths: :class:`OnlinePoseCP`.

:class:`egocp.PoseCP` calibrates once; a forecaster running along a video needs a region
per frame that keeps its long-run coverage while the motion changes, and it learns each
forecast's error only when the forecast's target frame arrives. :class:`OnlinePoseCP` wraps
the delayed-feedback ACI or conformal PID of :mod:`egocp.conformal.online_delayed` around the
geodesic score ``sqrt(w_rot theta^2 + w_trans ||c - c_hat||^2)`` of :func:`egocp.geometry.score`
(``theta`` in radians, centres in scene units), with the weights fixed at calibration as
:class:`~egocp.PoseCP` fixes them (``w_rot="balanced"`` fitted on the calibration pairs only).

numpy and scipy only.
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

import numpy as np

from egocp.conformal.metrics import region_size
from egocp.conformal.online_delayed import DelayedACI, DelayedConformalPID
from egocp.geometry import Poses, score

__all__ = ["OnlinePoseCP", "OnlineRegion", "OnlineRun", "ONLINE_METHODS"]

#: ``method`` choices of :class:`OnlinePoseCP`.
ONLINE_METHODS = ("aci", "pid")


class OnlineRegion(NamedTuple):
    """The region of one forecast: its radius and what it allows."""

    radius: float          #: score units (``inf``: everything; negative, ``-inf`` included: empty)
    rotation_deg: float    #: largest rotation error with an exact centre (degrees, <= 180)
    translation: float     #: largest centre error with an exact rotation (scene units)


class OnlineRun(NamedTuple):
    """Per-step output of :meth:`OnlinePoseCP.run` (each shape (T,))."""

    radius: np.ndarray
    rotation_deg: np.ndarray
    translation: np.ndarray
    covered: np.ndarray
    score: np.ndarray


def _poses(x, name: str) -> Poses:
    if not isinstance(x, Poses):
        raise ValueError(f"{name}: expected egocp.geometry.Poses, got {type(x).__name__}")
    return x


class OnlinePoseCP:
    """Online conformal regions for camera poses, each truth arriving ``delay`` steps late.

    Parameters
    ----------
    alpha : float
        Target long-run miscoverage in (0, 1).
    method : {"aci", "pid"}
        Delayed-feedback adaptive conformal inference (:class:`~egocp.conformal.online_delayed.DelayedACI`)
        or conformal PID control (:class:`~egocp.conformal.online_delayed.DelayedConformalPID`).
    delay : int
        Steps (>= 0) until a forecast's truth arrives: the truth of step ``t`` is handed in (by
        :meth:`update`) once step ``t + delay`` has its region. Forecasts at horizon ``k`` frames,
        one per frame, have ``delay = k - 1``.
    w_rot : float >= 0 or "balanced"
        Rotation weight (per rad^2), or fitted on the calibration pairs (as :class:`egocp.PoseCP`).
    w_trans : float >= 0
        Translation weight (per squared scene unit).
    gamma : float
        ACI's step size.
    window : int, optional
        ACI: the score buffer keeps the last ``window`` revealed scores (default: the calibration
        scores stay fixed). PID: the scores whose range sets the tracker's step (default 100).
    lr : float
        PID: the tracker's step relative to the recent range of the scores.
    n_steps : int, optional
        PID: the stream's expected length (its saturation constant) when stepping with
        :meth:`predict_region`; :meth:`run` uses the stream's own.

    Notes
    -----
    Long-run coverage on any sequence: miscoverage within
    :func:`~egocp.conformal.online_delayed.delayed_aci_error_bound` (ACI) or
    :func:`~egocp.conformal.online_delayed.delayed_pid_error_bound` (PID) of ``alpha``.

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> rng = np.random.default_rng(0)
    >>> true = Poses(Rotation.random(300, random_state=1).as_matrix(), rng.normal(size=(300, 3)))
    >>> noise = Rotation.from_rotvec(rng.normal(scale=0.05, size=(300, 3))).as_matrix()
    >>> pred = Poses(true.R @ noise, true.c + rng.normal(scale=0.1, size=(300, 3)))
    >>> cp = OnlinePoseCP(alpha=0.1, delay=2, gamma=0.01).calibrate(true[:100], pred[:100])
    >>> region = cp.predict_region(pred[100])         # before the truth of frame 100 is known
    >>> round(region.rotation_deg, 1) > 0
    True
    >>> cp.run(true[100:], pred[100:]).covered.shape  # doctest: +SKIP
    """

    def __init__(self, alpha: float = 0.1, method: str = "aci", delay: int = 0, w_rot=1.0, w_trans: float = 1.0,
                 gamma: float = 0.005, window: int | None = None, lr: float = 0.1, n_steps: int | None = None):
        from egocp.pose_cp import PoseCP

        if method not in ONLINE_METHODS:
            raise ValueError(f"method: expected one of {', '.join(ONLINE_METHODS)}, got {method!r}")
        self._weights = PoseCP(alpha, "geodesic", w_rot, w_trans)     # checks alpha and the weights
        self.alpha, self.method, self.w_rot, self.w_trans = alpha, method, w_rot, w_trans
        if method == "aci":
            self.online_ = DelayedACI(alpha, gamma, window, delay=delay)
        else:
            self.online_ = DelayedConformalPID(alpha, lr, 100 if window is None else window, delay=delay,
                                               n_steps=n_steps)
        self.delay = self.online_.delay

    def calibrate(self, true, pred) -> "OnlinePoseCP":
        """Fix the weights (a balanced one fitted here) and start from the calibration scores.

        Parameters
        ----------
        true, pred : Poses, length n (n >= 1)
            Calibration pairs (ground truth, forecast).
        """
        true, pred = _poses(true, "true"), _poses(pred, "pred")
        import warnings

        with warnings.catch_warnings():     # too few pairs for a finite split-CP threshold: online adapts
            warnings.simplefilter("ignore", UserWarning)
            self._weights.calibrate(true, pred)
        self.w_rot_, self.w_trans_ = self._weights.w_rot_, self._weights.w_trans_
        self.calibration_scores_ = self._weights.calibration_scores_
        self.online_.calibrate(self.calibration_scores_)
        self._queued: deque = deque()
        return self

    def _check(self, method: str) -> None:
        if not hasattr(self, "w_rot_"):
            raise RuntimeError(f"OnlinePoseCP.{method}: call calibrate(true, pred) first")

    def scores(self, true, pred) -> np.ndarray:
        """Geodesic scores (N,) with the fixed weights."""
        self._check("scores")
        return score(_poses(true, "true"), _poses(pred, "pred"), "geodesic", w_rot=self.w_rot_, w_trans=self.w_trans_)

    def _region(self, radius) -> tuple:
        """Extents of radii; a negative radius (an empty region: PID's tracker can go below 0,
        ACI's level above 1) allows nothing, extents 0."""
        size = region_size(np.maximum(np.asarray(radius, dtype=float), 0.0), "geodesic", self.w_rot_, self.w_trans_)
        return np.asarray(size.rotation_deg, dtype=float), np.asarray(size.translation, dtype=float)

    def predict_region(self, pred) -> OnlineRegion:
        """The region of the next forecast ``pred`` (one pose), from the truths revealed so far.

        Raises
        ------
        RuntimeError
            Where a truth is overdue (more than ``delay`` forecasts await theirs).
        """
        self._check("predict_region")
        pred = _poses(pred, "pred")
        if len(pred) != 1:
            raise ValueError(f"pred: one forecast at a time, got {len(pred)} poses")
        r = self.online_.predict()
        self._queued.append(pred)
        rot, trans = self._region(np.array([r]))
        return OnlineRegion(float(r), float(rot[0]), float(trans[0]))

    def update(self, true, pred=None) -> bool:
        """Hand in the truth of the oldest forecast still waiting; returns whether it was covered.

        ``pred``, where given, must be that forecast (a check that the stream is in step).
        """
        self._check("update")
        true = _poses(true, "true")
        if not self._queued:
            raise RuntimeError("OnlinePoseCP.update: no forecast awaits its truth (call predict_region first)")
        queued = self._queued[0]
        if pred is not None and not (np.array_equal(_poses(pred, "pred").R, queued.R)
                                     and np.array_equal(pred.c, queued.c)):
            raise ValueError("pred: not the forecast whose truth is awaited (the oldest given to predict_region)")
        s = float(self.scores(true, queued)[0])
        covered = self.online_.update(s)
        self._queued.popleft()
        return covered

    @property
    def pending(self) -> int:
        """Forecasts awaiting their truth."""
        return len(getattr(self, "_queued", ()))

    def run(self, true, pred) -> OnlineRun:
        """Run along a stream of (truth, forecast) pairs, each truth handed in ``delay`` steps late.

        Parameters
        ----------
        true, pred : Poses, length T
            In time order, one forecast per step.

        Returns
        -------
        OnlineRun
        """
        self._check("run")
        s = self.scores(true, pred)
        r = self.online_.run(s)
        rot, trans = self._region(r.threshold)
        return OnlineRun(r.threshold, rot, trans, r.covered, s)
