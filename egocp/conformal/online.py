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

from egocp.geometry.validation import (as_covered, as_scores, as_sigma, check_alpha, check_int, check_real,
                                      normalized_scores)

__all__ = ["AdaptiveCI", "ACIResult", "ConformalPID", "PIDResult", "rolling_coverage", "aci_error_bound"]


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
        self._learn(s, covered)
        return covered

    def _learn(self, s: float, covered: bool) -> None:
        """Adapt ``alpha_t`` by one outcome and add its normalized score ``s`` to the buffer (the
        window's oldest out); :class:`~egocp.conformal.online_delayed.DelayedACI` calls it when a
        delayed score arrives."""
        self.alpha_t += self.gamma * (self.alpha - (0.0 if covered else 1.0))
        if self.window is not None:
            self._fifo.append(s)
            bisect.insort(self._sorted, s)
            if len(self._fifo) > self.window:
                old = self._fifo.popleft()
                del self._sorted[bisect.bisect_left(self._sorted, old)]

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


class PIDResult(NamedTuple):
    """Per-frame output of :meth:`ConformalPID.run` (all shape (T,))."""

    threshold: np.ndarray   #: radius used for the frame (score units), set before seeing it
    covered: np.ndarray     #: whether the frame's score was inside
    tracked: np.ndarray     #: the quantile tracker's part of the radius (P)
    integral: np.ndarray    #: the saturated error integral's part (I)


class ConformalPID:
    """Conformal PID control (Angelopoulos, Candes and Tibshirani 2023) without a scorecaster:
    a quantile tracker plus a saturated integrator of the coverage errors.

    The radius of frame ``t`` is ``q_t = p_t + r_t(E_{t-1})``: the tracker ``p`` moves by
    ``eta_t (err_t - alpha)`` after each frame (``err_t = 1`` where the frame was missed) with
    ``eta_t = lr`` times the range of the last ``window`` scores, and ``E_t`` is the running
    sum of ``err_i - alpha``, read through the saturation function
    ``r_t(x) = K_I tan(x log t / (t C_sat))`` (infinite once its argument reaches pi / 2), which
    bounds the long-run miss rate's distance from ``alpha`` whatever the scores do.

    Parameters
    ----------
    alpha : float
        Target long-run miscoverage in (0, 1).
    lr : float
        Step size of the tracker, relative to the recent range of the scores (> 0).
    window : int
        Scores in that range (>= 2).
    integrate : bool
        Add the integrator (``False``: the quantile tracker alone, the P controller).
    k_i : float, optional
        Integrator gain (score units); default the largest calibration score.
    c_sat : float, optional
        Saturation constant; default ``2 / pi * (ceil(log(T) * delta) - 1 / log(T))`` with
        ``T`` the stream's length, as the paper's code.
    delta : float
        See ``c_sat``.

    Examples
    --------
    >>> pid = ConformalPID(alpha=0.1).calibrate(np.arange(1.0, 101.0))
    >>> pid.run(np.arange(1.0, 51.0) * 3).covered.shape
    (50,)
    """

    def __init__(self, alpha: float = 0.1, lr: float = 0.1, window: int = 100, integrate: bool = True,
                 k_i: float | None = None, c_sat: float | None = None, delta: float = 0.01):
        a = check_real(alpha, "alpha")
        check_alpha(a)
        lr = check_real(lr, "lr")
        if not lr > 0:
            raise ValueError(f"lr: must be finite and > 0, got {lr!r}")
        self.alpha, self.lr = a, lr
        self.window = check_int(window, "window", minimum=2)
        self.integrate = bool(integrate)
        if k_i is not None and not check_real(k_i, "k_i") > 0:
            raise ValueError(f"k_i: must be finite and > 0, got {k_i!r}")
        if c_sat is not None and not check_real(c_sat, "c_sat") > 0:
            raise ValueError(f"c_sat: must be finite and > 0, got {c_sat!r}")
        delta = check_real(delta, "delta")
        if not delta > 0:
            raise ValueError(f"delta: must be finite and > 0, got {delta!r} (it sets the integrator's "
                             "saturation; 0 or less turns the integrator off and over-covers)")
        self.k_i, self.c_sat, self.delta = k_i, c_sat, delta

    def calibrate(self, scores) -> "ConformalPID":
        """Start from calibration scores (shape (n,), finite, n >= 1): the tracker at their
        split-CP quantile (their maximum where they are too few for a finite one: the tracker
        must start somewhere it can move from), the integrator's gain at their maximum and the
        score range from their last ``window``."""
        from egocp.conformal.split import conformal_quantile

        import warnings

        s = as_scores(scores, "scores")
        with warnings.catch_warnings():   # too few scores for a finite quantile: start at the largest
            warnings.simplefilter("ignore", UserWarning)
            q = float(conformal_quantile(s, self.alpha))
        self._start = q if math.isfinite(q) else float(np.max(s))
        self._recent = deque(s[-self.window:].tolist(), maxlen=self.window)
        self._gain = float(np.max(np.abs(s))) if self.k_i is None else float(self.k_i)
        return self

    def _saturation(self, x: float, t: int, c_sat: float) -> float:
        if t < 2 or x == 0:
            return 0.0
        arg = x * math.log(t) / (t * c_sat)
        if abs(arg) >= math.pi / 2:
            return math.copysign(math.inf, arg)
        return self._gain * math.tan(arg)

    def run(self, scores, sigma=None) -> PIDResult:
        """Run over a whole stream in order.

        Parameters
        ----------
        scores : array_like, shape (T,)
            Realised scores in time order.
        sigma : array_like, shape (T,), optional
            Per-frame difficulty scales (finite, > 0): the controller then runs on
            ``score / sigma`` and the radii are ``q_t * sigma_t``.

        Returns
        -------
        PIDResult
        """
        if not hasattr(self, "_start"):
            raise RuntimeError("ConformalPID: call calibrate() before run()")
        s = as_scores(scores, "scores")
        sig = np.ones(len(s)) if sigma is None else as_sigma(sigma, len(s), "sigma")
        ratio = normalized_scores(s, sig, "sigma")
        n = len(s)
        c_sat = self.c_sat
        if c_sat is None:
            big = max(n, 3)
            c_sat = 2 / math.pi * (math.ceil(math.log(big) * self.delta) - 1 / math.log(big))
        p, errors = self._start, 0.0
        recent = deque(self._recent, maxlen=self.window)
        thr, cov = np.empty(n), np.empty(n, dtype=bool)
        tracked, integral = np.empty(n), np.empty(n)
        for t in range(n):
            tracked[t] = p
            integral[t] = self._saturation(errors, t + 1, c_sat) if self.integrate else 0.0
            q = p + integral[t]
            thr[t] = q * sig[t] if np.isfinite(q) else q
            cov[t] = ratio[t] <= q
            err = 0.0 if cov[t] else 1.0
            recent.append(float(ratio[t]))
            step = self.lr * ((max(recent) - min(recent)) if len(recent) > 1 else abs(float(ratio[t])))
            p += step * (err - self.alpha)
            errors += err - self.alpha
        return PIDResult(thr, cov, tracked, integral)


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
    c = as_covered(covered, allow_empty=True).astype(np.float64)
    window = check_int(window, "window", minimum=1)
    csum = np.concatenate([[0.0], np.cumsum(c)])
    t = np.arange(1, len(c) + 1)
    lo = np.maximum(0, t - window)
    return (csum[t] - csum[lo]) / (t - lo)
