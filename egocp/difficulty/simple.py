"""Difficulty models without a network: a monotone log-linear model and nearest neighbours.

The networks of :mod:`egocp.difficulty.models` learn ``log score`` from 20 causal kinematic
features of a few hundred source rows; on participants whose motion the source never showed
they extrapolate freely and can rank the held-out scores worse than one raw feature. These two
models are the baselines a learned sigma has to beat, and a model class that extrapolates
sanely:

- :class:`LogLinearDifficulty`: ``log sigma = b + sum_j w_j log(x_j + e_j)``, a power law in
  each feature, fitted by bounded least squares with ``w_j >= 0`` on the speed features (a
  faster head never makes a frame easier), so that faster motion than the source ever showed
  gives a larger sigma, never a smaller one;
- :class:`NeighbourDifficulty`: the mean log score of the ``k`` nearest training rows in the
  standardised log features (as crepes' ``DifficultyEstimator`` does with its targets), which
  extrapolates flat: a frame beyond the training range gets its nearest rows' difficulty.

Both take ``X`` of shape (N, D) (the kinematic features, :data:`egocp.difficulty.FEATURE_NAMES`)
and scores of shape (N,) > 0 in score units, and return ``sigma`` of shape (N,) in score units,
floored at a small quantile of the training scores.
"""

from __future__ import annotations

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.difficulty.features import FEATURE_NAMES

__all__ = ["LogLinearDifficulty", "NeighbourDifficulty", "SPEED_FEATURES", "MIN_ROWS", "log_offsets"]

#: Fewest training rows either model accepts.
MIN_ROWS = 10

#: Features whose weight must not be negative (indices into
#: :data:`egocp.difficulty.FEATURE_NAMES`): the speeds of the last step, their window means and
#: maxima, and the constant-velocity residuals of the last step (faster, or less predictable,
#: never makes a frame easier); accelerations, jerks, spreads and direction changes are free.
SPEED_FEATURES = tuple(FEATURE_NAMES.index(n) for n in (
    "rot_vel", "trans_vel", "rot_speed_mean5", "rot_speed_mean15", "rot_speed_max15", "trans_speed_mean5",
    "trans_speed_mean15", "trans_speed_max15", "cv_resid_rot", "cv_resid_trans"))


def _check(X, scores=None) -> tuple[np.ndarray, np.ndarray | None]:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or not np.isfinite(X).all():
        raise ValueError(f"X: expected a finite 2-D array (rows, features), got shape {X.shape}")
    if scores is None:
        return X, None
    s = as_real_array(scores, "scores")
    if s.shape != (len(X),) or not np.isfinite(s).all() or (s < 0).any():
        raise ValueError(f"scores: expected {len(X)} finite non-negative values, got shape {s.shape}")
    return X, s


def _log_features(X: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return np.log(np.maximum(X, 0.0) + offsets)


def log_offsets(X) -> np.ndarray:
    """A per-feature offset (D,) that keeps ``log(x + e)`` finite at 0 for rows ``X`` (N, D): a
    tenth of the feature's median positive value (1 where it has none)."""
    X = np.asarray(X, dtype=float)
    out = np.ones(X.shape[1])
    for j in range(X.shape[1]):
        pos = X[:, j][X[:, j] > 0]
        if pos.size:
            out[j] = 0.1 * float(np.median(pos))
    return out


class LogLinearDifficulty:
    """``log sigma`` linear in the log features, non-negative on :data:`SPEED_FEATURES`.

    Parameters
    ----------
    monotone : sequence of int
        Columns whose weight is bounded below by 0.
    ridge : float
        L2 penalty on the weights of the standardised log features, per training row (against
        collinear windows; 0.01 shrinks a unit-variance feature's weight by about 1%).
    floor_quantile : float
        ``sigma`` is at least this quantile of the training scores.
    """

    def __init__(self, monotone=SPEED_FEATURES, ridge: float = 0.01, floor_quantile: float = 0.02):
        self.monotone, self.ridge, self.floor_quantile = tuple(monotone), float(ridge), float(floor_quantile)

    def fit(self, X, scores) -> "LogLinearDifficulty":
        """Fit on training rows ``X`` (N, D) and their scores (N,); returns ``self``."""
        from scipy.optimize import lsq_linear

        X, s = _check(X, scores)
        if len(X) < MIN_ROWS:   # the ridge keeps fewer rows than features well posed, not fewer than this
            raise ValueError(f"X: {len(X)} training rows, at least {MIN_ROWS} are needed")
        self.floor = max(float(np.quantile(s[s > 0], self.floor_quantile)) if (s > 0).any() else 1e-9, 1e-12)
        y = np.log(np.maximum(s, self.floor))
        self.offsets = log_offsets(X)
        L = _log_features(X, self.offsets)
        self.mean, self.std = L.mean(axis=0), L.std(axis=0)
        self.std[self.std == 0] = 1.0
        Z = (L - self.mean) / self.std
        d = Z.shape[1]
        A = np.vstack([np.c_[np.ones(len(Z)), Z], np.c_[np.zeros((d, 1)), np.sqrt(self.ridge * len(Z)) * np.eye(d)]])
        b = np.r_[y, np.zeros(d)]
        lower = np.full(d + 1, -np.inf)
        lower[[1 + j for j in self.monotone if j < d]] = 0.0
        sol = lsq_linear(A, b, bounds=(lower, np.full(d + 1, np.inf)), method="bvls")
        self.intercept, self.weights = float(sol.x[0]), sol.x[1:]
        self.n_train = len(X)
        return self

    def sigma(self, X) -> np.ndarray:
        """Difficulty (N,) in score units, at least the training floor."""
        X, _ = _check(X)
        Z = (_log_features(X, self.offsets) - self.mean) / self.std
        return np.maximum(np.exp(self.intercept + Z @ self.weights), self.floor)


class NeighbourDifficulty:
    """The mean log score of the ``k`` nearest training rows (standardised log features).

    Parameters
    ----------
    k : int
        Neighbours.
    floor_quantile : float
        As in :class:`LogLinearDifficulty`.
    """

    def __init__(self, k: int = 25, floor_quantile: float = 0.02):
        self.k, self.floor_quantile = int(k), float(floor_quantile)

    def fit(self, X, scores) -> "NeighbourDifficulty":
        """Fit on training rows ``X`` (N, D) and their scores (N,); returns ``self``."""
        from sklearn.neighbors import KNeighborsRegressor

        X, s = _check(X, scores)
        if len(X) < MIN_ROWS:
            raise ValueError(f"X: {len(X)} training rows, at least {MIN_ROWS} are needed")
        self.floor = max(float(np.quantile(s[s > 0], self.floor_quantile)) if (s > 0).any() else 1e-9, 1e-12)
        self.offsets = log_offsets(X)
        L = _log_features(X, self.offsets)
        self.mean, self.std = L.mean(axis=0), L.std(axis=0)
        self.std[self.std == 0] = 1.0
        self.model = KNeighborsRegressor(n_neighbors=min(self.k, len(X))).fit(
            (L - self.mean) / self.std, np.log(np.maximum(s, self.floor)))
        self.n_train = len(X)
        return self

    def sigma(self, X) -> np.ndarray:
        """Difficulty (N,) in score units, at least the training floor."""
        X, _ = _check(X)
        Z = (_log_features(X, self.offsets) - self.mean) / self.std
        return np.maximum(np.exp(self.model.predict(Z)), self.floor)
