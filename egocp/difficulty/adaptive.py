"""Difficulty objects for adaptive conformal regions: a sigma or a bin per frame, fitted first.

A region that is the same size on every frame covers the easy frames too often and the hard
ones too rarely. The objects here make it adapt, in the manner of crepes'
``DifficultyEstimator`` and ``MondrianCategorizer``: :meth:`fit` on the *fitting part* of
the calibration pairs (their difficulty inputs and their scores), then :meth:`apply` to any
frame's inputs, which gives

* a scale ``sigma > 0`` per frame (``output == "sigma"``): normalized split CP on
  ``score / sigma``, the frame's radius ``q_hat * sigma`` (:class:`AffineSpeedSigma`,
  :class:`KinematicModelSigma`);
* a bin label per frame (``output == "bins"``): Mondrian split CP, one threshold per bin
  (:class:`MondrianBins`).

The fitting part never calibrates: :func:`fitting_split` takes the first ``fit_fraction`` of
the calibration pairs in time to fit, and only the rest (the *calibrating part*) sets the
threshold. The difficulty object is then a fixed function of the frame, chosen before any
calibrating or test outcome is seen, so the calibrating part stays exchangeable with the test
frames wherever the calibration pairs were (``1 - alpha`` marginal coverage; within every bin
for Mondrian CP).

The inputs are computed from the *estimate's* poses and timestamps up to the frame, never the
ground truth (:meth:`inputs`): the causal speed (:class:`~egocp.difficulty.causal.CausalSpeed`)
for :class:`AffineSpeedSigma` and :class:`MondrianBins`, a few causal kinematic features
(:func:`causal_kinematic_features`) for :class:`KinematicModelSigma`. A frame whose input is
undefined (NaN: before the estimate's second pose) takes the fitting part's median input.

numpy only, except :class:`KinematicModelSigma`'s fit (scikit-learn, ``egocp[learn]``).
"""

from __future__ import annotations

import math

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.difficulty.causal import CausalSpeed, causal_speed

__all__ = ["AffineSpeedSigma", "KinematicModelSigma", "MondrianBins", "ADAPTIVE_KINDS", "DEFAULT_FIT_FRACTION",
           "DEFAULT_FLOOR", "fitting_split", "causal_kinematic_features", "KINEMATIC_FEATURE_NAMES",
           "KINEMATIC_WINDOW_S", "make_difficulty"]

#: The ``--adaptive`` choices other than ``none``.
ADAPTIVE_KINDS = ("speed", "model", "mondrian")

#: Share of the calibration pairs (the first in time) that fits the difficulty object.
DEFAULT_FIT_FRACTION = 0.5

#: sigma's floor as a fraction of the fitting part's median score (fixed a priori): a frame
#: that the fit calls easy still gets a radius of at least ``q_hat * 0.1 * median score``.
DEFAULT_FLOOR = 0.1

#: The base window ``w`` (seconds) of :func:`causal_kinematic_features` and
#: :class:`KinematicModelSigma`. Their own, not the causal difficulty's
#: (:data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, which stratifies coverage): the
#: features' horizons were fixed a priori in seconds, a short and a long horizon of each
#: motion, and stay where they were when that default moved from 0.5 s to 0.1 s.
KINEMATIC_WINDOW_S = 0.5

#: Multiples of the base window of :func:`causal_kinematic_features` (with the default
#: :data:`KINEMATIC_WINDOW_S`: angular speed over 0.25, 0.5, 1 and 2 s, linear speed over 0.25
#: and 1 s, angular acceleration over 0.25 s).
_ANGULAR_MULTIPLES = (0.5, 1.0, 2.0, 4.0)
_LINEAR_MULTIPLES = (0.5, 2.0)
_ACCEL_MULTIPLE = 0.5

#: Names of the columns of :func:`causal_kinematic_features`, in order (``w`` the window).
KINEMATIC_FEATURE_NAMES = tuple(f"angular_speed_{m:g}w" for m in _ANGULAR_MULTIPLES) + tuple(
    f"linear_speed_{m:g}w" for m in _LINEAR_MULTIPLES) + (f"angular_acceleration_{_ACCEL_MULTIPLE:g}w",)


def _fraction(fit_fraction) -> float:
    if isinstance(fit_fraction, bool) or not isinstance(fit_fraction, (int, float, np.floating)):
        raise ValueError(f"fit_fraction: must be a number in the open interval (0, 1), got {fit_fraction!r}")
    f = float(fit_fraction)
    if not (math.isfinite(f) and 0.0 < f < 1.0):
        raise ValueError(f"fit_fraction: must be in the open interval (0, 1), got {fit_fraction!r}")
    return f


def fitting_split(n: int, fit_fraction=DEFAULT_FIT_FRACTION, times=None,
                  random_seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the fitting part and of the calibrating part of ``n`` calibration pairs.

    Parameters
    ----------
    n : int
        Calibration pairs.
    fit_fraction : float
        Share in (0, 1) of the pairs, the first in time, that fit the difficulty object:
        ``round(fit_fraction * n)`` of them (at least 1, at most ``n - 1``).
    times : array_like, shape (n,), optional
        The pairs' times; default: the pairs are in time order.
    random_seed : int, optional
        Draw the fitting part at random (seeded) instead of taking the first pairs in time:
        where calibration and test pairs were drawn at random from one trajectory, a random
        calibrating part stays exchangeable with the test pairs, while the later half in time
        would not (the test pairs span the whole trajectory). The first in time is right
        where the test pairs come after the calibration pairs (a time split), or from other
        stretches or files.

    Returns
    -------
    fit, cal : numpy.ndarray of int
        Disjoint indices into the pairs, each in time order; together every pair.

    Raises
    ------
    ValueError
        Naming ``fit_fraction`` (outside (0, 1), or fewer than 2 pairs to share).
    """
    f = _fraction(fit_fraction)
    n = int(n)
    if n < 2:
        raise ValueError(f"fit_fraction: {n} calibration pair(s) cannot be shared between a fitting and a "
                         "calibrating part")
    order = np.arange(n) if times is None else np.argsort(as_real_array(times, "times").reshape(-1),
                                                          kind="stable")
    if len(order) != n:
        raise ValueError(f"times: {len(order)} times for {n} calibration pairs")
    m = min(max(int(round(f * n)), 1), n - 1)
    if random_seed is not None:
        chosen = np.zeros(n, dtype=bool)
        chosen[order[np.random.default_rng(random_seed).permutation(n)[:m]]] = True
        return order[chosen[order]], order[~chosen[order]]
    return order[:m], order[m:]


def _speed_inputs(x, name: str = "difficulty_inputs") -> np.ndarray:
    v = np.asarray(x, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name}: expected one causal speed per pair, shape (N,), got shape {v.shape}")
    if np.isinf(v).any():
        raise ValueError(f"{name}: infinite speed at index {int(np.flatnonzero(np.isinf(v))[0])}")
    return v


def _fit_scores(scores, n: int) -> np.ndarray:
    s = as_real_array(scores, "scores").reshape(-1)
    if len(s) != n:
        raise ValueError(f"scores: {len(s)} scores for {n} fitting pairs")
    if not np.all(np.isfinite(s)) or (s < 0).any():
        raise ValueError("scores: the fitting pairs' scores must be finite and >= 0")
    return s


class _Difficulty:
    """What every difficulty object shares: the protocol ``fit(x, scores)``, ``apply(x)``."""

    #: ``"sigma"`` (normalized CP) or ``"bins"`` (Mondrian CP).
    output = "sigma"
    #: Fewest fitting pairs :meth:`fit` accepts.
    min_fit = 10

    def _check_fitted(self) -> None:
        if not hasattr(self, "n_fit_"):
            raise RuntimeError(f"{type(self).__name__}: call fit(inputs, scores) on the fitting pairs first")

    def _check_size(self, n: int) -> None:
        if n < self.min_fit:
            raise ValueError(f"fit_fraction: the fitting part has {n} pairs; {type(self).__name__} needs at "
                             f"least {self.min_fit}")

    def apply(self, x) -> np.ndarray:
        """The frames' sigma (``output == "sigma"``) or bin labels (``"bins"``), shape (N,)."""
        return self.sigma(x) if self.output == "sigma" else self.bins(x)

    def description(self) -> dict:
        """What was fitted, for a JSON summary (plain types)."""
        self._check_fitted()
        return {"name": self.name, "output": self.output, "n_fit": self.n_fit_, **self._fitted_json()}


class _SpeedDifficulty(_Difficulty):
    """A difficulty object whose input is one causal speed per pair (its :class:`CausalSpeed`)."""

    def __init__(self, speed: CausalSpeed | None = None):
        self.speed = CausalSpeed() if speed is None else speed
        if not isinstance(self.speed, CausalSpeed):
            raise ValueError(f"speed: expected a CausalSpeed, got {type(self.speed).__name__}")

    def inputs(self, times, poses, at=None) -> np.ndarray:
        """The causal speed (N,) of the estimate ``(times, poses)`` at the pairs' times ``at``."""
        return self.speed.values(times, poses, at=at)


class AffineSpeedSigma(_SpeedDifficulty):
    """``sigma = max(a + b * speed, floor * median fitting score)``, fitted by least squares.

    The score grows with the estimate's recent speed, but not in proportion: dividing by the
    raw speed over-corrects (a frame at rest would get a region of size 0, a fast one a huge
    one). An affine fit of the score on the causal speed over the fitting pairs keeps the
    intercept (the error of a still camera) and the slope that the data show. The floor keeps
    ``sigma > 0`` where the fitted line dips (a negative slope and a fast frame, or a
    negative intercept); it is ``floor`` times the fitting part's median score, fixed a priori
    at :data:`DEFAULT_FLOOR`.

    Parameters
    ----------
    speed : CausalSpeed, optional
        How :meth:`inputs` computes the speed (default: angular over
        :data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, 0.1 s).
    floor : float
        sigma's floor as a fraction of the fitting part's median score (> 0).

    Attributes
    ----------
    intercept_, slope_ : float
        ``a`` (score units) and ``b`` (score units per speed unit).
    floor_ : float
        The floor in score units.
    fill_ : float
        The speed given to frames without one (the fitting part's median).
    n_fit_ : int

    Examples
    --------
    >>> speed = np.linspace(0.0, 2.0, 50)
    >>> d = AffineSpeedSigma().fit(speed, 0.01 + 0.02 * speed)
    >>> round(d.intercept_, 6), round(d.slope_, 6)
    (0.01, 0.02)
    >>> d.sigma([0.0, 1.0]).round(6).tolist()
    [0.01, 0.03]
    """

    name = "speed"

    def __init__(self, speed: CausalSpeed | None = None, floor: float = DEFAULT_FLOOR):
        super().__init__(speed)
        if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not (math.isfinite(floor) and floor > 0):
            raise ValueError(f"floor: must be a fraction > 0 of the median fitting score, got {floor!r}")
        self.floor = float(floor)

    def __repr__(self) -> str:
        fitted = (f"; a={self.intercept_:.3g}, b={self.slope_:.3g}, n_fit={self.n_fit_}"
                  if hasattr(self, "n_fit_") else "")
        return f"AffineSpeedSigma(speed={self.speed!r}, floor={self.floor:g}{fitted})"

    def fit(self, x, scores) -> "AffineSpeedSigma":
        """Fit ``a`` and ``b`` on the fitting pairs' speeds (N,) and scores (N,)."""
        v = _speed_inputs(x)
        s = _fit_scores(scores, len(v))
        self._check_size(len(v))
        ok = np.isfinite(v)
        if ok.sum() < 2 or np.ptp(v[ok]) == 0:
            raise ValueError("difficulty_inputs: the fitting pairs need at least two different defined speeds")
        A = np.column_stack([np.ones(ok.sum()), v[ok]])
        (a, b), *_ = np.linalg.lstsq(A, s[ok], rcond=None)
        med = float(np.median(s))
        if med <= 0:
            raise ValueError("scores: the fitting pairs' median score is 0, so sigma has no positive floor")
        self.intercept_, self.slope_ = float(a), float(b)
        self.floor_ = self.floor * med
        self.fill_ = float(np.median(v[ok]))
        self.n_fit_ = len(v)
        return self

    def sigma(self, x) -> np.ndarray:
        """sigma (N,) > 0 of frames with causal speeds ``x`` (N,)."""
        self._check_fitted()
        v = _speed_inputs(x)
        v = np.where(np.isnan(v), self.fill_, v)
        return np.maximum(self.intercept_ + self.slope_ * v, self.floor_)

    def _fitted_json(self) -> dict:
        return {"difficulty": self.speed.definition(), "intercept": self.intercept_, "slope": self.slope_,
                "floor": self.floor_, "floor_fraction_of_median_score": self.floor,
                "description": "sigma = max(intercept + slope * speed, floor): least squares of the score on "
                               "the causal speed over the fitting pairs"}


class MondrianBins(_SpeedDifficulty):
    """Mondrian bins: quantile bins of the causal speed, edged on the fitting pairs.

    The edges are the ``n_bins``-quantiles of the fitting pairs' speeds
    (:func:`egocp.conformal.metrics.fit_bin_edges`); each calibrating pair then falls in a bin
    fixed before its score is seen, and Mondrian split CP (``SplitCP(bins=)``) gives each bin
    its own threshold, with ``1 - alpha`` coverage inside every bin. Only the speeds fit the
    edges (the fitting scores are not used), but they come from the fitting part too, so that
    the one protocol holds: fitting pairs fit, the rest calibrates.

    Parameters
    ----------
    speed : CausalSpeed, optional
        How :meth:`inputs` computes the speed (default: angular over
        :data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, 0.1 s).
    n_bins : int
        Number of bins (>= 2; 4: quartiles).

    Attributes
    ----------
    edges_ : numpy.ndarray, shape (n_bins - 1,)
    fill_ : float
        The speed given to frames without one (the fitting part's median).
    n_fit_ : int
    """

    name = "mondrian"
    output = "bins"

    def __init__(self, speed: CausalSpeed | None = None, n_bins: int = 4):
        super().__init__(speed)
        if isinstance(n_bins, bool) or not isinstance(n_bins, (int, np.integer)) or n_bins < 2:
            raise ValueError(f"n_bins: must be an integer >= 2, got {n_bins!r}")
        self.n_bins = int(n_bins)
        self.min_fit = 2 * self.n_bins

    def __repr__(self) -> str:
        fitted = f"; edges={np.round(self.edges_, 4).tolist()}" if hasattr(self, "n_fit_") else ""
        return f"MondrianBins(speed={self.speed!r}, n_bins={self.n_bins}{fitted})"

    def fit(self, x, scores=None) -> "MondrianBins":
        """Fit the edges on the fitting pairs' speeds (N,); ``scores`` only checked for length."""
        from egocp.conformal.metrics import fit_bin_edges

        v = _speed_inputs(x)
        if scores is not None:
            _fit_scores(scores, len(v))
        self._check_size(len(v))
        ok = np.isfinite(v)
        if ok.sum() < self.n_bins:
            raise ValueError(f"difficulty_inputs: the fitting pairs need at least {self.n_bins} defined speeds")
        self.edges_ = fit_bin_edges(v[ok], self.n_bins)
        self.fill_ = float(np.median(v[ok]))
        self.n_fit_ = len(v)
        return self

    def bins(self, x) -> np.ndarray:
        """Bin labels (N,) in ``1 .. n_bins`` (1: slowest) of frames with speeds ``x`` (N,)."""
        from egocp.conformal.metrics import assign_bins

        self._check_fitted()
        v = _speed_inputs(x)
        return assign_bins(np.where(np.isnan(v), self.fill_, v), self.edges_) + 1

    def _fitted_json(self) -> dict:
        return {"difficulty": self.speed.definition(), "n_bins": self.n_bins,
                "edges": [float(e) for e in self.edges_], "edges_from": "fitting pairs",
                "description": "Mondrian split CP: one threshold per quantile bin of the causal speed"}


def causal_kinematic_features(times, poses, at=None, window: float = KINEMATIC_WINDOW_S) -> np.ndarray:
    """A few causal kinematic features (N, 7) of an estimate, numpy only.

    Columns (:data:`KINEMATIC_FEATURE_NAMES`, ``w`` = ``window``): the angular speed over
    ``0.5w, w, 2w, 4w`` (rad/s), the linear speed over ``0.5w, 2w`` (length unit/s), and the
    angular acceleration: the angular speed over ``0.5w`` ending at the frame minus the one
    ending ``0.5w`` earlier, over ``0.5w`` (rad/s^2). Each from the estimate's poses at or before
    the frame (:func:`~egocp.difficulty.causal.causal_speed`), never the ground truth; NaN where
    undefined.

    Parameters
    ----------
    times : array_like, shape (M,)
        The estimate's timestamps (seconds, or frame indices with ``window`` in frames).
    poses : Poses, length M
        The estimate's camera-to-world poses.
    at : array_like, shape (N,), optional
        The frames' times (default ``times``).
    window : float
        The base window (> 0, the unit of ``times``; default :data:`KINEMATIC_WINDOW_S`,
        0.5 s: horizons of 0.25 to 2 s).
    """
    t = as_real_array(times, "times").reshape(-1)
    q = t if at is None else as_real_array(at, "at").reshape(-1)
    cols = [causal_speed(t, poses, "angular", window * k, at=q) for k in _ANGULAR_MULTIPLES]
    cols += [causal_speed(t, poses, "linear", window * k, at=q) for k in _LINEAR_MULTIPLES]
    h = window * _ACCEL_MULTIPLE
    now = causal_speed(t, poses, "angular", h, at=q)
    before = causal_speed(t, poses, "angular", h, at=q - h)
    cols.append((now - before) / h)
    return np.column_stack(cols)


class KinematicModelSigma(_Difficulty):
    """``sigma = exp(f(features))``: a ridge regression of the log score on causal kinematics.

    The features are :func:`causal_kinematic_features` (angular speed at four horizons, linear
    speed at two, an angular acceleration), standardized on the fitting pairs; the target is the
    log of the fitting pairs' scores (floored at ``floor`` times their median, so a near-exact
    pair does not become a huge negative outlier). Why this model, fixed before any test frame:

    * a log link keeps sigma positive and makes the features act multiplicatively, as errors
      of a tracker do (a fast turn doubles the error, it does not add a constant);
    * low capacity: a few hundred to a few thousand fitting pairs with noisy scores (the score
      of one frame varies about its conditional median by a factor of two) support a linear
      model; a flexible one fits the noise, and a noisy sigma widens the normalized region.
      On the Quest 2 pair's fitting part alone (the first two thirds of it fitted, the last third
      validated, in time order) a linear model had the lower mean absolute error of the log
      score (0.312) than monotone gradient boosting (0.341; a constant: 0.371);
    * ridge, its penalty chosen by leave-one-out on the fitting pairs (scikit-learn's
      ``RidgeCV``), because the speeds at neighbouring horizons are strongly correlated.

    sigma is floored at ``floor`` times the fitting part's median score.

    Parameters
    ----------
    window : float
        The base window of the features (seconds; frames for an untimed file; default
        :data:`KINEMATIC_WINDOW_S`, 0.5 s: horizons of 0.25 to 2 s). Not the causal
        difficulty's window, which only stratifies the coverage report.
    floor : float
        sigma's floor as a fraction of the fitting part's median score (> 0).

    Attributes
    ----------
    model_ : sklearn.linear_model.RidgeCV
    mean_, scale_ : numpy.ndarray, shape (7,)
        The standardization, and ``fill_`` the values given to undefined features (medians),
        all from the fitting pairs.
    floor_ : float
    n_fit_ : int
    """

    name = "model"
    min_fit = 30

    def __init__(self, window: float = KINEMATIC_WINDOW_S, floor: float = DEFAULT_FLOOR):
        CausalSpeed(window=window)                                     # checks the window
        self.window = float(window)
        if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not (math.isfinite(floor) and floor > 0):
            raise ValueError(f"floor: must be a fraction > 0 of the median fitting score, got {floor!r}")
        self.floor = float(floor)

    def __repr__(self) -> str:
        fitted = f"; n_fit={self.n_fit_}" if hasattr(self, "n_fit_") else ""
        return f"KinematicModelSigma(window={self.window:g}, floor={self.floor:g}{fitted})"

    def inputs(self, times, poses, at=None) -> np.ndarray:
        """The features (N, 7) of the estimate ``(times, poses)`` at the pairs' times ``at``."""
        return causal_kinematic_features(times, poses, at=at, window=self.window)

    def _features(self, x) -> np.ndarray:
        X = np.asarray(x, dtype=np.float64)
        k = len(KINEMATIC_FEATURE_NAMES)
        if X.ndim != 2 or X.shape[1] != k:
            raise ValueError(f"difficulty_inputs: expected causal_kinematic_features, shape (N, {k}), got "
                             f"shape {X.shape}")
        if np.isinf(X).any():
            raise ValueError("difficulty_inputs: an infinite feature")
        return X

    def fit(self, x, scores) -> "KinematicModelSigma":
        """Fit the regression on the fitting pairs' features (N, 7) and scores (N,)."""
        from egocp._extras import require

        require("sklearn", "learn", "--adaptive model")
        from sklearn.linear_model import RidgeCV

        X = self._features(x)
        s = _fit_scores(scores, len(X))
        self._check_size(len(X))
        med = float(np.median(s))
        if med <= 0:
            raise ValueError("scores: the fitting pairs' median score is 0, so sigma has no positive floor")
        self.floor_ = self.floor * med
        fill = np.nanmedian(np.where(np.isnan(X), np.nan, X), axis=0)
        self.fill_ = np.where(np.isnan(fill), 0.0, fill)
        Xf = np.where(np.isnan(X), self.fill_, X)
        self.mean_, sd = Xf.mean(axis=0), Xf.std(axis=0)
        self.scale_ = np.where(sd > 0, sd, 1.0)
        self.model_ = RidgeCV(alphas=np.logspace(-3, 3, 13)).fit((Xf - self.mean_) / self.scale_,
                                                                 np.log(np.maximum(s, self.floor_)))
        self.n_fit_ = len(X)
        return self

    def sigma(self, x) -> np.ndarray:
        """sigma (N,) > 0 of frames with features ``x`` (N, 7)."""
        self._check_fitted()
        X = self._features(x)
        Z = (np.where(np.isnan(X), self.fill_, X) - self.mean_) / self.scale_
        return np.maximum(np.exp(Z @ self.model_.coef_ + self.model_.intercept_), self.floor_)

    def _fitted_json(self) -> dict:
        return {"features": list(KINEMATIC_FEATURE_NAMES), "window": self.window,
                "coefficients_standardized": [float(c) for c in self.model_.coef_],
                "intercept": float(self.model_.intercept_), "ridge_alpha": float(self.model_.alpha_),
                "floor": self.floor_, "floor_fraction_of_median_score": self.floor,
                "description": "sigma = exp(ridge regression of the log score on causal kinematic features), "
                               "fitted on the fitting pairs, floored"}


def make_difficulty(kind: str, speed: CausalSpeed | None = None):
    """The difficulty object of an ``--adaptive`` choice (``speed``, ``model``, ``mondrian``).

    ``speed``: the causal speed of :class:`AffineSpeedSigma` and :class:`MondrianBins`
    (default angular over :data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, 0.1 s).
    :class:`KinematicModelSigma` keeps its own horizons (:data:`KINEMATIC_WINDOW_S`), whatever
    ``speed``'s window.
    """
    speed = CausalSpeed() if speed is None else speed
    if kind == "speed":
        return AffineSpeedSigma(speed)
    if kind == "model":
        return KinematicModelSigma()
    if kind == "mondrian":
        return MondrianBins(speed)
    raise ValueError(f"adaptive: expected one of none, {', '.join(ADAPTIVE_KINDS)}, got {kind!r}")
