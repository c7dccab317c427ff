"""Online conformal prediction when each score arrives late: delayed-feedback ACI and PID.

A forecast at horizon ``k`` learns whether it covered only when its target frame arrives,
``k`` frames later. :class:`~egocp.conformal.online.AdaptiveCI` and
:class:`~egocp.conformal.online.ConformalPID` adapt after every frame with that frame's own
outcome; here the outcome of step ``t`` is revealed ``delay`` steps late:

- step ``t`` sets its threshold from the state so far (the scores revealed before it);
- after it, the score of step ``t - delay`` arrives and its update is applied (the working
  level, or the quantile tracker and the error integral, and the score buffer).

``delay = 0`` is the existing classes' schedule exactly (the tests check that the results are
equal to the last bit). A stream of const-vel forecasts at horizon ``k`` has ``delay = k - 1``:
the truth of the forecast made at frame ``i`` is the pose of frame ``i + k``, known at frame
``i + k`` and so first used by the region of the forecast made there.

Long-run coverage with delay ``K``
----------------------------------
The same form of delayed update is how Angelopoulos, Candes and Tibshirani (2023, "Conformal
PID control for time series prediction") and Wang and Hyndman (2024, "Online conformal
inference for multi-step time series forecasting") treat ``h``-step-ahead forecasts: the
level (or quantile) for ``t + h`` is moved by the error of the forecast whose truth has just
arrived. Both bounds below follow Gibbs and Candes' (2021) argument, with the delay in it:

**ACI** (:class:`DelayedACI`). With ``alpha_t >= 1`` the region is empty (a miss) and with
``alpha_t <= 0`` it is everything (covered). While ``alpha_t > 1`` every step misses, and those
misses start pulling ``alpha_t`` down after at most ``K + 1`` further updates of at most
``gamma * alpha`` each, so ``alpha_t <= 1 + gamma alpha (K + 1)``; likewise
``alpha_t >= -gamma (1 - alpha)(K + 1)``. Once the first ``T`` outcomes are all applied,
``alpha_{T+K+1} = alpha_1 + gamma sum_{t<=T} (alpha - err_t)``, hence, deterministically for any
sequence of scores and every ``T``,

    -(alpha_1 + gamma (1 - alpha)(K + 1))  <=  gamma sum_{t<=T} (alpha - err_t)  <=  1 - alpha_1 + gamma alpha (K + 1),

    | mean_{t<=T} err_t - alpha |  <=  (max(alpha_1, 1 - alpha_1) + gamma (K + 1)) / (gamma T),

which is Gibbs and Candes' bound for ``K = 0`` (:func:`~egocp.conformal.online.aci_error_bound`)
and grows by ``K / T``: the delay costs at most about ``K`` frames' worth of misses in the long
run (:func:`delayed_aci_error_bound`; the two one-sided sums, :func:`delayed_aci_sum_bounds`,
are what an adversary can reach, and the tests reach them).

**PID** (:class:`DelayedConformalPID`, with its integrator). The integrator reads the sum of
revealed errors ``E`` through ``r_t(x) = K_I tan(x log t / (t C_sat))``, infinite once
``|x| >= h(t) = (pi / 2) C_sat t / log t``. An infinite ``+r`` covers the frame and an infinite
``-r`` misses it, so the true running sum ``sum_{i<=t} (err_i - alpha)`` exceeds the revealed one
by at most the ``K + 1`` outcomes not yet seen, and

    | mean_{t<=T} err_t - alpha |  <=  (max_{2<=t<=T} h(t) + K + 1) / T

(:func:`delayed_pid_error_bound`; with ``K = 0`` the saturation guarantee of Angelopoulos et
al.). The tracker alone (``integrate=False``) moves by a step that follows the recent range of
the scores and carries no such bound.

numpy only.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np

from egocp.conformal.online import ACIResult, AdaptiveCI, ConformalPID, PIDResult, _scalar
from egocp.geometry.validation import as_scores, as_sigma, check_int, check_real, normalized_scores

__all__ = ["DelayedACI", "DelayedConformalPID", "delayed_aci_error_bound", "delayed_aci_sum_bounds",
           "delayed_pid_error_bound",
           "PendingStep"]


def _delay(delay) -> int:
    try:
        return check_int(delay, "delay", minimum=0)
    except ValueError:
        raise ValueError(f"delay: must be an integer >= 0 (steps until a score is revealed), got {delay!r}") from None


def delayed_aci_error_bound(alpha: float, gamma: float, T: int, delay: int = 0, alpha_1: float | None = None) -> float:
    """Bound on ``|mean miss rate - alpha|`` of :class:`DelayedACI` after ``T`` steps (see the module).

    ``(max(alpha_1, 1 - alpha_1) + gamma (delay + 1)) / (gamma T)``; ``delay = 0`` gives
    :func:`~egocp.conformal.online.aci_error_bound`.

    >>> round(delayed_aci_error_bound(0.1, 0.01, 1000, delay=9), 4)
    0.1
    """
    gamma, T, K = check_real(gamma, "gamma"), check_int(T, "T", minimum=1), _delay(delay)
    if not gamma > 0:
        raise ValueError(f"gamma: must be > 0, got {gamma!r}")
    a1 = alpha if alpha_1 is None else alpha_1
    return (max(a1, 1 - a1) + gamma * (K + 1)) / (gamma * T)


def delayed_pid_error_bound(T: int, c_sat: float, delay: int = 0) -> float:
    """Bound on ``|mean miss rate - alpha|`` of :class:`DelayedConformalPID` with its integrator
    after ``T`` steps: ``(max_{2<=t<=T} h(t) + delay + 1) / T`` with ``h(t) = (pi/2) c_sat t / log t``."""
    T, K = check_int(T, "T", minimum=1), _delay(delay)
    c_sat = check_real(c_sat, "c_sat")
    if not c_sat > 0:
        raise ValueError(f"c_sat: must be > 0, got {c_sat!r}")
    h = max(((math.pi / 2) * c_sat * t / math.log(t) for t in {2, max(T, 2)}), default=0.0)
    return (h + K + 1) / T


def delayed_aci_sum_bounds(alpha: float, gamma: float, delay: int = 0,
                           alpha_1: float | None = None) -> tuple[float, float]:
    """``(most misses, fewest misses)``: bounds on ``-sum (alpha - err_t)`` and ``+sum (alpha - err_t)``
    over any prefix of a :class:`DelayedACI` stream (module docstring), in frames:
    ``((alpha_1 + gamma (1 - alpha)(K + 1)) / gamma, (1 - alpha_1 + gamma alpha (K + 1)) / gamma)``."""
    gamma, K = check_real(gamma, "gamma"), _delay(delay)
    if not gamma > 0:
        raise ValueError(f"gamma: must be > 0, got {gamma!r}")
    a1 = alpha if alpha_1 is None else alpha_1
    return (a1 + gamma * (1 - alpha) * (K + 1)) / gamma, (1 - a1 + gamma * alpha * (K + 1)) / gamma


class PendingStep(NamedTuple):
    """A step whose score has not been revealed yet."""

    index: int        #: step number (0 first)
    threshold: float  #: its threshold, in units of ``score / sigma``
    sigma: float      #: its difficulty scale


class _Delayed:
    """The schedule shared by the delayed classes: a queue of steps awaiting their scores."""

    def _start_queue(self):
        self._pending: deque[PendingStep] = deque()
        self._steps = 0

    @property
    def pending(self) -> tuple:
        """The steps whose scores are still awaited (oldest first)."""
        return tuple(getattr(self, "_pending", ()))

    def _push(self, q: float, sigma) -> float:
        if not hasattr(self, "_pending"):
            raise RuntimeError(f"{type(self).__name__}: call calibrate() before predict()")
        if len(self._pending) > self.delay:
            old = self._pending[0].index
            raise RuntimeError(f"{type(self).__name__}: delay {self.delay}: the score of step {old} is due (it is "
                               f"more than {self.delay} steps old); call update() with it before predict()")
        sig = _scalar(sigma, "sigma")
        if not sig > 0:
            raise ValueError(f"sigma: must be finite and > 0, got {sigma!r}")
        self._pending.append(PendingStep(self._steps, float(q), sig))
        self._steps += 1
        return float(q) * sig if math.isfinite(q) else float(q)

    def _pop(self, score) -> tuple[float, float, bool]:
        """The oldest pending step's normalized score, threshold and whether it covered."""
        if not getattr(self, "_pending", None):
            raise RuntimeError(f"{type(self).__name__}.update: no step awaits a score (call predict() first)")
        s = _scalar(score, "score")
        step = self._pending[0]
        ratio = float(normalized_scores(np.array([s]), np.array([step.sigma]), "sigma")[0])
        self._pending.popleft()
        return ratio, step.threshold, bool(ratio <= step.threshold)


class DelayedACI(_Delayed, AdaptiveCI):
    """Adaptive conformal inference whose scores arrive ``delay`` steps late.

    Parameters
    ----------
    alpha, gamma, window
        As :class:`~egocp.conformal.online.AdaptiveCI`.
    delay : int
        Steps (>= 0) after which a step's score is revealed: the score of step ``t`` arrives
        once step ``t + delay`` has its threshold. 0 is :class:`AdaptiveCI`.

    Notes
    -----
    Long-run miscoverage within :func:`delayed_aci_error_bound` of ``alpha`` on any sequence
    (derived in the module docstring).

    Examples
    --------
    One step at a time: ``predict()`` gives the step's radius, ``update(score)`` hands in the
    score of the oldest step still waiting (``delay`` steps back).

    >>> aci = DelayedACI(alpha=0.1, gamma=0.01, delay=2).calibrate(np.arange(100.0))
    >>> r0, r1, r2 = aci.predict(), aci.predict(), aci.predict()
    >>> aci.update(50.0)                  # step 0's score arrives after step 2's threshold
    True
    >>> aci.calibrate(np.arange(100.0)).run(np.arange(50.0) * 3).covered.shape    # a whole stream
    (50,)
    """

    def __init__(self, alpha: float = 0.1, gamma: float = 0.005, window: int | None = None, delay: int = 0):
        super().__init__(alpha, gamma, window)
        self.delay = _delay(delay)

    def calibrate(self, scores) -> "DelayedACI":
        """Start the buffer with calibration scores (shape (n,), finite, n >= 1); no step pending."""
        super().calibrate(scores)
        self._start_queue()
        return self

    def predict(self, sigma: float = 1.0) -> float:
        """The next step's radius, ``threshold() * sigma`` (from the scores revealed so far);
        the step then awaits its score."""
        self._check()
        return self._push(self.threshold(), sigma)

    def update(self, score: float) -> bool:
        """Reveal the score of the oldest pending step: whether it was covered (by the threshold
        it was given), then adapt ``alpha_t`` and the buffer with it.

        Raises
        ------
        RuntimeError
            Where no step awaits a score.
        ValueError
            Naming ``score`` (not a finite real number); the state is left unchanged.
        """
        ratio, _, covered = self._pop(score)
        self._learn(ratio, covered)
        return covered

    def run(self, scores, sigma=None) -> ACIResult:
        """Run over a whole stream in order, each score revealed ``delay`` steps after its step
        (the last ``delay`` at the end, so that the state has seen them all).

        Parameters
        ----------
        scores : array_like, shape (T,)
        sigma : array_like, shape (T,), optional
            Per-step difficulty scales (finite, > 0); radii are then ``q_t * sigma_t``.

        Returns
        -------
        ACIResult
            ``alpha_t`` is the level each step's threshold used.
        """
        s = as_scores(scores, "scores")
        sig = np.ones(len(s)) if sigma is None else as_sigma(sigma, len(s), "sigma")
        self._check()
        normalized_scores(s, sig, "sigma")       # the whole stream is checked before any update
        if self._pending:
            raise RuntimeError("DelayedACI.run: steps await their scores; run() starts from a fresh calibrate()")
        n = len(s)
        thr, cov, lev = np.empty(n), np.empty(n, dtype=bool), np.empty(n)
        for t in range(n):
            lev[t] = self.alpha_t
            thr[t] = self.predict(float(sig[t]))
            if t >= self.delay:
                cov[t - self.delay] = self.update(float(s[t - self.delay]))
        for t in range(max(n - self.delay, 0), n):
            cov[t] = self.update(float(s[t]))
        return ACIResult(thr, cov, lev)


class DelayedConformalPID(_Delayed, ConformalPID):
    """Conformal PID control (tracker and saturated integrator) whose scores arrive late.

    Parameters
    ----------
    alpha, lr, window, integrate, k_i, c_sat, delta
        As :class:`~egocp.conformal.online.ConformalPID`.
    delay : int
        Steps (>= 0) after which a step's score is revealed; 0 is :class:`ConformalPID`.
    n_steps : int, optional
        Expected length of the stream, for the default ``c_sat`` when stepping with
        :meth:`predict` / :meth:`update` (``run`` uses the stream's own length, as
        :class:`ConformalPID`). Without it or ``c_sat``, :meth:`predict` refuses.

    Notes
    -----
    With the integrator, long-run miscoverage within :func:`delayed_pid_error_bound` of
    ``alpha`` on any sequence (module docstring).

    Examples
    --------
    >>> pid = DelayedConformalPID(alpha=0.1, delay=3).calibrate(np.arange(1.0, 101.0))
    >>> pid.run(np.arange(1.0, 51.0) * 3).covered.shape
    (50,)
    """

    def __init__(self, alpha: float = 0.1, lr: float = 0.1, window: int = 100, integrate: bool = True,
                 k_i: float | None = None, c_sat: float | None = None, delta: float = 0.01, delay: int = 0,
                 n_steps: int | None = None):
        super().__init__(alpha, lr, window, integrate, k_i, c_sat, delta)
        self.delay = _delay(delay)
        self.n_steps = None if n_steps is None else check_int(n_steps, "n_steps", minimum=1)

    def default_c_sat(self, n: int) -> float:
        """``c_sat`` for a stream of ``n`` steps: the given one, else ConformalPID's default."""
        if self.c_sat is not None:
            return float(self.c_sat)
        big = max(int(n), 3)
        return 2 / math.pi * (math.ceil(math.log(big) * self.delta) - 1 / math.log(big))

    def calibrate(self, scores) -> "DelayedConformalPID":
        """As :meth:`ConformalPID.calibrate`; the tracker starts there, no step pending."""
        super().calibrate(scores)
        self._p, self._errors = self._start, 0.0
        self._live_recent = deque(self._recent, maxlen=self.window)
        self._c = None if self.c_sat is None and self.n_steps is None else self.default_c_sat(self.n_steps or 3)
        self._start_queue()
        self._parts: deque = deque()
        return self

    def predict(self, sigma: float = 1.0) -> float:
        """The next step's radius ``(p_t + r_t(E)) * sigma``, ``E`` the sum of revealed errors."""
        if not hasattr(self, "_p"):
            raise RuntimeError("DelayedConformalPID: call calibrate() before predict()")
        if self._c is None:
            raise RuntimeError("DelayedConformalPID.predict: give c_sat or n_steps (the stream's expected length) "
                               "for the saturation constant, or use run()")
        integral = self._saturation(self._errors, self._steps + 1, self._c) if self.integrate else 0.0
        radius = self._push(self._p + integral, sigma)
        self._parts.append((self._p, integral))
        return radius

    def update(self, score: float) -> bool:
        """Reveal the score of the oldest pending step; move the tracker and the integral by it."""
        ratio, _, covered = self._pop(score)
        self._parts.popleft()
        err = 0.0 if covered else 1.0
        recent = self._live_recent
        recent.append(ratio)
        step = self.lr * ((max(recent) - min(recent)) if len(recent) > 1 else abs(ratio))
        self._p += step * (err - self.alpha)
        self._errors += err - self.alpha
        return covered

    def run(self, scores, sigma=None) -> PIDResult:
        """Run over a whole stream, each score revealed ``delay`` steps after its step.

        Returns
        -------
        PIDResult
            ``tracked`` and ``integral`` are the parts of each step's radius when it was set.
        """
        if not hasattr(self, "_p"):
            raise RuntimeError("DelayedConformalPID: call calibrate() before run()")
        s = as_scores(scores, "scores")
        sig = np.ones(len(s)) if sigma is None else as_sigma(sigma, len(s), "sigma")
        normalized_scores(s, sig, "sigma")
        if self._pending:
            raise RuntimeError("DelayedConformalPID.run: steps await their scores; run() starts from a fresh "
                               "calibrate()")
        n = len(s)
        saved = self._c
        self._c = self.default_c_sat(n)
        thr, cov = np.empty(n), np.empty(n, dtype=bool)
        tracked, integral = np.empty(n), np.empty(n)
        try:
            for t in range(n):
                thr[t] = self.predict(float(sig[t]))
                tracked[t], integral[t] = self._parts[-1]
                if t >= self.delay:
                    cov[t - self.delay] = self.update(float(s[t - self.delay]))
            for t in range(max(n - self.delay, 0), n):
                cov[t] = self.update(float(s[t]))
        finally:
            self._c = saved
        return PIDResult(thr, cov, tracked, integral)
