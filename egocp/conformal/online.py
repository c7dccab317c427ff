"""Online coverage for streaming frames: adaptive conformal inference (ACI).

Egocentric video is not exchangeable: the wearer walks, stops, turns, and a threshold
calibrated on yesterday's motion under- or over-covers today. ACI (Gibbs & Candes, 2021)
keeps long-run coverage on *any* sequence by moving the working level after each frame,

    alpha_{t+1} = alpha_t + gamma * (alpha - err_t),   err_t = 1 if frame t was missed,

and using the ``1 - alpha_t`` conformal quantile of a score buffer as the threshold. With
``alpha_t <= 0`` the region is everything and with ``alpha_t >= 1`` it is empty, which
bounds ``|mean(err) - alpha| <= (max(alpha_1, 1 - alpha_1) + gamma) / (gamma T)``
deterministically after ``T`` frames.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from typing import NamedTuple

import numpy as np

from egocp.geometry.validation import as_scores, as_sigma, check_alpha, check_int, check_real, normalized_scores

__all__ = ["AdaptiveCI", "ACIResult", "rolling_coverage", "aci_error_bound"]


class ACIResult(NamedTuple):
    """Per-frame output of :meth:`AdaptiveCI.run` (all shape (T,))."""

    threshold: np.ndarray  #: radius used for the frame (score units), before seeing it
    covered: np.ndarray    #: whether the frame's score was inside
    alpha_t: np.ndarray    #: working level used for the frame


def aci_error_bound(alpha: float, gamma: float, T: int, alpha_1: float | None = None) -> float:
    """Gibbs & Candes bound on ``|mean miss rate - alpha|`` after ``T`` frames (``gamma > 0``,
    ``T >= 1``)."""
    from egocp.geometry.validation import check_int, check_real

    gamma, T = check_real(gamma, "gamma"), check_int(T, "T", minimum=1)
    if not gamma > 0:
        raise ValueError(f"gamma: must be > 0, got {gamma!r}")
    a1 = alpha if alpha_1 is None else alpha_1
    return (max(a1, 1 - a1) + gamma) / (gamma * T)


class AdaptiveCI:
    """Adaptive conformal inference over a stream of scores.

    Parameters
    ----------
    alpha : float
        Target long-run miscoverage in (0, 1).
    gamma : float
        Step size (> 0). Larger adapts faster but makes regions jumpier; 0.005-0.05 are
        typical at video frame rates.
    window : int, optional
        If given, the score buffer is the last ``window`` observed scores (calibration
        scores first, then the stream's); otherwise the calibration scores stay fixed and
        only ``alpha_t`` adapts.

    Raises
    ------
    ValueError
        Naming the argument: ``alpha`` or ``gamma`` not a real number (a string, a bool),
        ``alpha`` outside (0, 1), ``gamma`` not finite and > 0, ``window`` not a positive
        integer.

    Examples
    --------
    >>> aci = AdaptiveCI(alpha=0.1, gamma=0.01).calibrate(np.arange(100.0))
    >>> res = aci.run(np.arange(50.0) * 3)
    >>> res.covered.shape
    (50,)
    """

    def __init__(self, alpha: float = 0.1, gamma: float = 0.005, window: int | None = None):
        a = check_real(alpha, "alpha")
        check_alpha(a)
        g = check_real(gamma, "gamma")
        if not g > 0:
            raise ValueError(f"gamma: must be finite and > 0, got {gamma!r}")
        try:
            w = None if window is None else check_int(window, "window", minimum=1)
        except ValueError:
            raise ValueError(f"window: must be a positive integer (or None), got {window!r}") from None
        self.alpha = a
        self.gamma = g
        self.window = w
        self.alpha_t = a

    def calibrate(self, scores) -> "AdaptiveCI":
        """Start the buffer with calibration scores (shape (n,), finite, n >= 1)."""
        s = as_scores(scores, "scores")
        if self.window is not None:
            s = s[-self.window:]
        self._fifo = deque(s.tolist())
        self._sorted = sorted(self._fifo)
        self.alpha_t = self.alpha
        return self

    def _check(self):
        if not hasattr(self, "_sorted"):
            raise RuntimeError("AdaptiveCI: call calibrate() before threshold() or update()")

    def threshold(self) -> float:
        """Current threshold: the ``ceil((n+1)(1-alpha_t))``-th smallest buffered score.

        ``inf`` when that rank exceeds the buffer (``alpha_t`` small or negative) and
        ``-inf`` (the empty region) when ``alpha_t >= 1``.
        """
        self._check()
        n = len(self._sorted)
        if self.alpha_t >= 1.0:
            return -math.inf
        k = math.ceil((n + 1) * (1.0 - self.alpha_t) - 1e-12)
        if k > n:
            return math.inf
        return self._sorted[max(k, 1) - 1]

    def update(self, score: float, sigma: float = 1.0) -> bool:
        """Process one frame: test coverage with the current threshold, then adapt.

        Parameters
        ----------
        score : float
            The frame's realised score (known once its true pose arrives): a finite real
            number, as :meth:`run` accepts.
        sigma : float
            Difficulty scale for normalized ACI (finite, > 0; the buffer holds
            ``score / sigma``, which must be finite too).

        Returns
        -------
        bool
            Whether the frame was covered.

        Raises
        ------
        ValueError
            Naming ``score`` or ``sigma`` (not a real number, not finite, ``sigma <= 0``, or
            a ``sigma`` so small that ``score / sigma`` overflows). The state (``alpha_t``,
            the buffer) is left unchanged: a bad frame never corrupts later thresholds.
        """
        self._check()
        s = _scalar(score, "score")
        sig = _scalar(sigma, "sigma")
        if not sig > 0:
            raise ValueError(f"sigma: must be finite and > 0, got {sigma!r} (floor sigma instead of dropping "
                             "the frame)")
        return self._step(float(normalized_scores(np.array([s]), np.array([sig]), "sigma")[0]))

    def _step(self, s: float) -> bool:
        """One validated, normalized score: test coverage, adapt, update the buffer."""
        covered = s <= self.threshold()
        self.alpha_t += self.gamma * (self.alpha - (0.0 if covered else 1.0))
        if self.window is not None:
            self._fifo.append(s)
            bisect.insort(self._sorted, s)
            if len(self._fifo) > self.window:
                old = self._fifo.popleft()
                del self._sorted[bisect.bisect_left(self._sorted, old)]
        return covered

    def run(self, scores, sigma=None) -> ACIResult:
        """Run over a whole stream in order.

        Parameters
        ----------
        scores : array_like, shape (T,)
            Realised scores in time order.
        sigma : array_like, shape (T,), optional
            Per-frame difficulty scales (finite, > 0); radii are then ``q_t * sigma_t``.

        Returns
        -------
        ACIResult
        """
        s = as_scores(scores, "scores")
        sig = np.ones(len(s)) if sigma is None else as_sigma(sigma, len(s), "sigma")
        self._check()
        ratio = normalized_scores(s, sig, "sigma")   # the whole stream is checked before any update
        thr, cov, lev = np.empty(len(s)), np.empty(len(s), dtype=bool), np.empty(len(s))
        for t in range(len(s)):
            lev[t] = self.alpha_t
            thr[t] = self.threshold() * sig[t]
            cov[t] = self._step(float(ratio[t]))
        return ACIResult(thr, cov, lev)


def _scalar(x, name: str) -> float:
    """One finite real number (a float, an int, a numpy scalar or 0-d array), else a
    ``ValueError`` naming ``name``."""
    if isinstance(x, np.ndarray):
        if x.shape not in ((), (1,)):
            raise ValueError(f"{name}: expected one number, got an array of shape {x.shape}")
        x = x.reshape(()).item()
    return check_real(x, name)


def rolling_coverage(covered, window: int) -> np.ndarray:
    """Trailing coverage over the last ``window`` frames (causal; fewer at the start).

    Parameters
    ----------
    covered : array_like of bool, shape (T,)
    window : int

    Returns
    -------
    numpy.ndarray, shape (T,)
        ``out[t] = mean(covered[max(0, t - window + 1) : t + 1])``.
    """
    c = np.asarray(covered, dtype=np.float64)
    if c.ndim != 1:
        raise ValueError(f"covered: expected a 1-D array, got shape {c.shape}")
    window = check_int(window, "window", minimum=1)
    csum = np.concatenate([[0.0], np.cumsum(c)])
    t = np.arange(1, len(c) + 1)
    lo = np.maximum(0, t - window)
    return (csum[t] - csum[lo]) / (t - lo)
