"""The online methods of the study's streaming section as objects, one class each, registered
by name: what :mod:`egocp.study.methods` is for the split methods of Table 3.

Every method has the same two steps:

1. ``calibrate(scores, sigma)``: the calibration participant's scores and their sigma (a
   method without a sigma ignores it);
2. ``run(scores, sigma)``: the stream in time order, one frame at a time; each frame's radius
   is fixed before its score is seen. Returns a :class:`StreamRun`.

``label`` is the name a table or legend shows (with the step size where there is one).
:data:`STREAM_METHODS` maps names to classes; :func:`get_stream_method` builds one; a new
online method is one class with :func:`register_stream`.

=====================  =========================================================
name                   radius of frame t
=====================  =========================================================
``fixed``              split CP's threshold, the same for every frame
``fixed-normalized``   normalized split CP: ``q * sigma_t``
``aci``                adaptive conformal inference (Gibbs and Candes 2021) on the scores
``aci-normalized``     ACI on ``score / sigma``: ``q_t * sigma_t``
``pid``                conformal PID control (Angelopoulos, Candes and Tibshirani 2023):
                       a quantile tracker plus a saturated error integrator
=====================  =========================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from egocp.conformal import SplitCP
from egocp.conformal.online import AdaptiveCI, ConformalPID

__all__ = ["StreamRun", "StreamMethod", "STREAM_METHODS", "register_stream", "get_stream_method"]


@dataclass(frozen=True)
class StreamRun:
    """One online method's pass over a stream.

    Attributes
    ----------
    threshold : numpy.ndarray, shape (T,)
        Each frame's radius (score units; ``inf`` where the region is the whole space), set
        before the frame's score was seen.
    covered : numpy.ndarray of bool, shape (T,)
        Whether each frame's score was inside.
    """

    threshold: np.ndarray
    covered: np.ndarray


#: ``{name: class}`` of every registered online method.
STREAM_METHODS: dict[str, type] = {}


def register_stream(cls):
    """Class decorator: add ``cls`` to :data:`STREAM_METHODS` under ``cls.name``."""
    STREAM_METHODS[cls.name] = cls
    return cls


def get_stream_method(name: str, alpha: float = 0.1, gamma: float = 0.01) -> "StreamMethod":
    """A new online method by name (``ValueError`` naming the known ones otherwise)."""
    if name not in STREAM_METHODS:
        raise ValueError(f"stream methods: unknown method {name!r} (known: {', '.join(STREAM_METHODS)})")
    return STREAM_METHODS[name](alpha, gamma)


class StreamMethod:
    """The interface every online method implements (see the module docstring).

    Parameters
    ----------
    alpha : float
        Target miscoverage in (0, 1).
    gamma : float
        Step size of the adaptive methods (> 0); the fixed ones ignore it.
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: Whether the radius scales with the frame's sigma.
    normalized: ClassVar[bool] = False

    def __init__(self, alpha: float = 0.1, gamma: float = 0.01):
        self.alpha, self.gamma = alpha, gamma

    @property
    def label(self) -> str:
        """The method as a table or a legend names it."""
        raise NotImplementedError

    def calibrate(self, scores, sigma=None) -> "StreamMethod":
        """Calibrate on the calibration frames' scores (and sigma); returns ``self``."""
        raise NotImplementedError

    def run(self, scores, sigma=None) -> StreamRun:
        """Regions for the stream's frames in time order."""
        raise NotImplementedError


@register_stream
class FixedSplit(StreamMethod):
    """Split CP: one threshold from the calibration frames, never updated."""

    name = "fixed"

    @property
    def label(self):
        return "fixed split CP"

    def calibrate(self, scores, sigma=None):
        self.cp = SplitCP(self.alpha).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        s = np.asarray(scores, float)
        threshold = np.broadcast_to(np.asarray(self.cp.threshold(n=len(s)), float), s.shape).copy()
        return StreamRun(threshold, s <= threshold)


@register_stream
class FixedNormalized(StreamMethod):
    """Normalized split CP: ``q * sigma_t`` with ``q`` from the calibration frames."""

    name, normalized = "fixed-normalized", True

    @property
    def label(self):
        return "fixed normalized CP (Bridge)"

    def calibrate(self, scores, sigma=None):
        self.cp = SplitCP(self.alpha).calibrate(np.asarray(scores, float), sigma=np.asarray(sigma, float))
        return self

    def run(self, scores, sigma=None):
        s, sig = np.asarray(scores, float), np.asarray(sigma, float)
        threshold = np.asarray(self.cp.threshold(sigma=sig), float)
        return StreamRun(threshold, self.cp.covers(s, sigma=sig))


@register_stream
class ACI(StreamMethod):
    """Adaptive conformal inference on the raw scores (:class:`egocp.conformal.online.AdaptiveCI`)."""

    name = "aci"

    @property
    def label(self):
        return f"ACI (gamma={self.gamma:g})"

    def calibrate(self, scores, sigma=None):
        self.aci = AdaptiveCI(self.alpha, gamma=self.gamma).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        out = self.aci.run(np.asarray(scores, float))
        return StreamRun(out.threshold, out.covered)


@register_stream
class NormalizedACI(StreamMethod):
    """ACI on ``score / sigma``: the working quantile scales each frame's sigma."""

    name, normalized = "aci-normalized", True

    @property
    def label(self):
        return f"ACI normalized (Bridge, gamma={self.gamma:g})"

    def calibrate(self, scores, sigma=None):
        ratio = np.asarray(scores, float) / np.asarray(sigma, float)
        self.aci = AdaptiveCI(self.alpha, gamma=self.gamma).calibrate(ratio)
        return self

    def run(self, scores, sigma=None):
        out = self.aci.run(np.asarray(scores, float), sigma=np.asarray(sigma, float))
        return StreamRun(out.threshold, out.covered)


@register_stream
class PID(StreamMethod):
    """Conformal PID control on the raw scores (:class:`egocp.conformal.online.ConformalPID`:
    the quantile tracker with step 0.1 of the last 100 scores' range, plus the integrator)."""

    name = "pid"

    @property
    def label(self):
        return "conformal PID (lr=0.1)"

    def calibrate(self, scores, sigma=None):
        self.pid = ConformalPID(self.alpha).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        out = self.pid.run(np.asarray(scores, float))
        return StreamRun(out.threshold, out.covered)
