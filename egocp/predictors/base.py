"""The predictor interface: estimate the pose of frame ``i + k`` from what is known at ``i``.

A predictor returns a :class:`Prediction` over every valid anchor of a video: frame ``i``
and frame ``i + k`` (video frame numbers) both registered, plus whatever history the
predictor needs. Frames the predictor cannot handle are flagged (``fallback``) with the
reason (``fallback_cause``, one of :data:`FALLBACK_CAUSES`), never dropped, and ``backend``
names what actually ran.

Fallback causes
---------------
Each names the first step of the pipeline that failed for the anchor (the anchor then
carries const-vel's prediction):

=================== =========================================================================
cause               where it is set
=================== =========================================================================
``few_matches``     fewer feature matches between the two frames than the predictor's
                    ``min_inliers`` (two-view: before any geometry is tried; depth: frame
                    ``i`` to frame ``i + k``)
``few_inliers``     a model was fitted but fewer than ``min_inliers`` matches agree with it
                    (the essential matrix's RANSAC inliers; PnP's USAC inliers)
``degenerate``      the two-view geometry has no solution: no (finite) essential matrix,
                    OpenCV raised, or the recovered translation has zero length
``pnp_failed``      ``solvePnPRansac`` found no pose (or raised)
``no_scale``        no causal metric scale at the anchor: no frame of the scale window has a
                    usable past motion (depth predictor with ``scale="causal"``)
``no_depth_points`` too few matches of frame ``i`` could be lifted to 3-D (invalid depth or
                    occlusion edges)
``unspecified``     the :class:`Prediction` was built without causes (a third-party
                    predictor); egocp's own predictors never set it
=================== =========================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egocp.data.model import Video
from egocp.geometry import Poses
from egocp.geometry.validation import check_int

__all__ = ["Prediction", "Predictor", "valid_anchors", "check_horizon", "check_anchor_stride", "thin_anchors",
           "estimate_or_fallback", "FALLBACK_CAUSES", "CAUSE_DTYPE", "fallback_counts"]

#: The vocabulary of :attr:`Prediction.fallback_cause` (see the module docstring).
FALLBACK_CAUSES = ("few_matches", "few_inliers", "degenerate", "pnp_failed", "no_scale", "no_depth_points",
                   "unspecified")
#: Numpy dtype of :attr:`Prediction.fallback_cause` (fits the longest cause).
CAUSE_DTYPE = "<U16"


def _check_causes(cause, fallback: np.ndarray, video_id: str, k) -> np.ndarray:
    """``cause`` as a (N,) :data:`CAUSE_DTYPE` array, non-empty exactly where ``fallback``."""
    n = len(fallback)
    if cause is None:
        return np.where(fallback, "unspecified", "").astype(CAUSE_DTYPE)
    raw = np.asarray(cause)
    if raw.shape != (n,):
        raise ValueError(f"video {video_id} k={k}: fallback_cause has shape {raw.shape}, expected ({n},)")
    if n and raw.dtype.kind not in "US":
        raise ValueError(f"video {video_id} k={k}: fallback_cause must hold strings, got dtype {raw.dtype}")
    raw = raw.astype(str)
    bad = ~np.isin(raw, ("",) + FALLBACK_CAUSES)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"video {video_id} k={k}: fallback_cause[{i}] = {str(raw[i])!r} is not one of "
                         f"{list(FALLBACK_CAUSES)}")
    wrong = (raw != "") != fallback
    if wrong.any():
        i = int(np.flatnonzero(wrong)[0])
        raise ValueError(f"video {video_id} k={k}: anchor {i} has fallback={bool(fallback[i])} but "
                         f"fallback_cause={str(raw[i])!r} (a cause is given exactly where fallback is True)")
    return raw.astype(CAUSE_DTYPE)


@dataclass(frozen=True)
class Prediction:
    """Predictions of one video at one horizon.

    Attributes
    ----------
    video_id : str
    k : int
        Horizon in video frames.
    anchors : numpy.ndarray of int, shape (N,)
        Frame numbers ``i`` of the anchors (the target is frame ``i + k``).
    pred, true : Poses, length N
        Predicted and ground-truth camera-to-world poses of frames ``i + k``.
    fallback : numpy.ndarray of bool, shape (N,)
        Where the predictor fell back to its simple default (for example const-vel when
        feature matching failed).
    backend : str
        What ran (``"const-vel"``, ``"lightglue-disk"``, ``"sift"``, ...).
    fallback_cause : numpy.ndarray of str (:data:`CAUSE_DTYPE`), shape (N,), optional
        Why each anchor fell back: ``""`` where it did not, else one of
        :data:`FALLBACK_CAUSES` (module docstring). Omitted, it is ``""`` everywhere for a
        prediction without fallbacks (const-vel) and ``"unspecified"`` at fallbacks.
        Validated: non-empty exactly where ``fallback`` is True.
    """

    video_id: str
    k: int
    anchors: np.ndarray
    pred: Poses
    true: Poses
    fallback: np.ndarray
    backend: str
    fallback_cause: np.ndarray | None = None

    def __post_init__(self):
        fb = np.asarray(self.fallback, dtype=bool).reshape(-1)
        if len(fb) != len(self.anchors):
            raise ValueError(f"video {self.video_id} k={self.k}: {len(fb)} fallback flags for "
                             f"{len(self.anchors)} anchors")
        object.__setattr__(self, "fallback_cause", _check_causes(self.fallback_cause, fb, self.video_id, self.k))

    def __len__(self) -> int:
        return len(self.anchors)

    @property
    def n_fallback(self) -> int:
        return int(self.fallback.sum())

    def subset(self, keep) -> "Prediction":
        """The anchors selected by ``keep`` (a boolean mask (N,), indices or a slice).

        Returns a plain :class:`Prediction` (subclass diagnostics are dropped) whose anchors,
        poses, fallback flags and causes are the selected ones.
        """
        return Prediction(self.video_id, self.k, self.anchors[keep], self.pred[keep], self.true[keep],
                          np.asarray(self.fallback)[keep], self.backend, self.fallback_cause[keep])


def fallback_counts(pred) -> dict:
    """Fallbacks per cause of one :class:`Prediction` or an iterable of them.

    Returns
    -------
    dict of str to int
        Every cause of :data:`FALLBACK_CAUSES` (zeros included), in that order; the counts
        add up to the number of fallbacks.
    """
    preds = [pred] if isinstance(pred, Prediction) else list(pred)
    causes = np.concatenate([p.fallback_cause for p in preds] or [np.zeros(0, CAUSE_DTYPE)])
    return {c: int((causes == c).sum()) for c in FALLBACK_CAUSES}


class Predictor:
    """Base class: subclasses implement :meth:`predict` and set :attr:`name`."""

    name = "predictor"

    def predict(self, video: Video, k: int) -> Prediction:  # pragma: no cover - interface
        raise NotImplementedError

    def predict_many(self, video: Video, ks) -> dict:
        """Predictions for several horizons, ``{k: Prediction}``.

        Feature-based predictors override this to compute each frame's features once and
        reuse them across horizons; the default simply loops.
        """
        ks = [check_horizon(k) for k in ks]
        return {k: self.predict(video, k) for k in ks}

    def config(self) -> dict:
        """Parameters that change the predictions (used as the cache key)."""
        return {"name": self.name}


def check_horizon(k, name: str = "k") -> int:
    """A horizon in frames as a positive ``int``; ``2.5``, ``"3"`` or ``True`` is refused
    (never truncated) with a ``ValueError`` naming ``name``."""
    try:
        return check_int(k, name, minimum=1)
    except ValueError:
        raise ValueError(f"{name}: the horizon must be a positive integer number of frames, got {k!r}") from None


def valid_anchors(video: Video, k: int, history: int = 1) -> np.ndarray:
    """Indices (into ``video.frames``) of anchors with ``history`` past frames and ``i + k``.

    An anchor at frame number ``f`` is valid when frames ``f - history, ..., f`` and
    ``f + k`` are all registered (gaps are never bridged).

    Parameters
    ----------
    video : Video
    k : int
        Horizon in frames (>= 1).
    history : int
        Consecutive registered frames needed before the anchor (0 for none).

    Returns
    -------
    numpy.ndarray of int, shape (N,)
    """
    k = check_horizon(k)
    history = check_int(history, "history", minimum=0)
    f = video.frames
    ok = np.isin(f + k, f)
    for h in range(1, history + 1):
        ok &= np.isin(f - h, f)
    return np.flatnonzero(ok)


def check_anchor_stride(anchor_stride, name: str = "anchor_stride") -> int:
    """A stride in frames as a positive int, or a ``ValueError`` naming the argument ``name``."""
    try:
        return check_int(anchor_stride, name, minimum=1)
    except ValueError:
        raise ValueError(f"{name}: must be a positive integer number of frames, got {anchor_stride!r}") from None


def thin_anchors(pred: Prediction, anchor_stride: int) -> Prediction:
    """The anchors of ``pred`` whose frame number is a multiple of ``anchor_stride``.

    The expensive predictors evaluate a subset of anchors this way when time is short
    (``egocp reproduce`` profiles). Selecting by frame number, not by position, keeps the
    subset the same for every horizon; with a stride that divides the horizons (10 for
    k = 10, 20, 30) the targets ``i + k`` are anchors too, so each frame's features serve
    several pairs.

    Parameters
    ----------
    pred : Prediction
    anchor_stride : int
        1 keeps every anchor.

    Returns
    -------
    Prediction
        A plain :class:`Prediction` (subclass diagnostics are dropped) with the kept
        anchors' poses, fallback flags and fallback causes.
    """
    s = check_anchor_stride(anchor_stride)
    if s == 1:
        return pred
    return pred.subset(pred.anchors % s == 0)


def estimate_or_fallback(base: Prediction, ok, R, c, cause, backend: str, cls=Prediction,
                         **diagnostics) -> Prediction:
    """The outline every visual predictor fills in: its own estimate where it has one, else
    const-vel's guess, flagged with the reason.

    Parameters
    ----------
    base : Prediction
        Const-vel over exactly the predictor's anchors (its poses are the fallback guesses).
    ok : array_like of bool, shape (N,)
        Where the predictor estimated the pose.
    R : numpy.ndarray, shape (N, 3, 3)
    c : numpy.ndarray, shape (N, 3)
        The predictor's camera-to-world estimates of frame ``i + k`` (read where ``ok`` only).
    cause : array_like of str, shape (N,)
        Why each anchor fell back (:data:`FALLBACK_CAUSES`; read where not ``ok``; an empty
        cause becomes ``"unspecified"``).
    backend : str
    cls : type
        :class:`Prediction` or a subclass; ``diagnostics`` are its extra fields.

    Returns
    -------
    Prediction
        No anchor is dropped: the anchors and true poses are ``base``'s.
    """
    ok = np.asarray(ok, dtype=bool).reshape(len(base))
    R_out, c_out = base.pred.R.copy(), base.pred.c.copy()
    if ok.any():
        R_out[ok], c_out[ok] = np.asarray(R)[ok], np.asarray(c)[ok]
    why = np.asarray(cause, dtype=CAUSE_DTYPE).reshape(len(base))
    why = np.where(ok, "", np.where(why == "", "unspecified", why)).astype(CAUSE_DTYPE)
    return cls(base.video_id, int(base.k), base.anchors, Poses(R_out, c_out, validate=False), base.true, ~ok, backend,
               fallback_cause=why, **diagnostics)
