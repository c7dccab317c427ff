"""Conditional calibration over a finite-dimensional class of functions (Gibbs, Cherian and
Candes 2023), in its unaugmented form: a quantile regression of the calibration scores.

Split CP guarantees coverage on average over test frames. Over a class of functions
``f(x) = Phi(x) @ theta`` of features known before the outcome (here: an intercept and a few
causal motion features), the quantile regression of the calibration scores at level
``1 - alpha``,

    theta_hat = argmin_theta  sum_i  rho_{1-alpha}(s_i - Phi(x_i) @ theta),

gives a threshold ``Phi(x) @ theta_hat`` whose coverage, *weighted by any non-negative
function of the class* (for example the indicator of a group the features encode), is within
``d / (n + 1)`` of ``1 - alpha`` for ``d`` features and ``n`` calibration rows (Gibbs et al.,
Theorem 2 for the unaugmented fit: the first-order conditions of the pinball loss put at most
``d`` residuals exactly at zero). The exact method refits with each test point's imputed
score, one linear programme per test point; this form fits once, which is what a video
stream of thousands of frames can afford, at the price of that ``d / (n + 1)``.

The linear programme is solved by scipy's HiGHS (:func:`scipy.optimize.linprog`).
"""

from __future__ import annotations

import numpy as np

from egocp.geometry.validation import as_real_array, as_scores, check_alpha

__all__ = ["ConditionalCP", "quantile_regression"]


def _features(Phi, rows: int | None = None, d: int | None = None) -> np.ndarray:
    """``Phi`` as a real (m, d) float array with finite entries, else a ``ValueError`` that
    names the first bad row and column (a NaN feature would give a NaN threshold)."""
    X = as_real_array(Phi, "Phi")
    want = f"({'m' if rows is None else rows}, {'d' if d is None else d})"
    if X.ndim != 2 or (rows is not None and X.shape[0] != rows) or (d is not None and X.shape[1] != d):
        raise ValueError(f"Phi: expected shape {want}, got {X.shape}")
    bad = ~np.isfinite(X)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"Phi: non-finite value {float(X[i, j])!r} at row {i}, column {j}")
    return X


def quantile_regression(Phi, scores, level: float) -> np.ndarray:
    """Coefficients ``theta`` (d,) of the ``level`` quantile regression of ``scores`` on ``Phi``.

    The pinball-loss programme ``min level * sum(u+) + (1 - level) * sum(u-)`` subject to
    ``scores - Phi @ theta = u+ - u-``, ``u+, u- >= 0``, solved through its dual with HiGHS
    (``theta`` are the dual's equality multipliers).

    Parameters
    ----------
    Phi : array_like, shape (n, d)
        Features of the calibration rows (include a column of ones for an intercept).
    scores : array_like, shape (n,)
    level : float in (0, 1)

    Raises
    ------
    ValueError
        On shapes that do not match, non-finite values, or a programme HiGHS cannot solve.
    """
    from scipy.optimize import linprog

    y = as_scores(scores, "scores")
    X = _features(Phi, rows=len(y))
    if not 0 < float(level) < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    tau = float(level)
    # the dual has n bounded variables and d equality constraints (the primal 2n + d variables):
    # max y @ b  s.t.  Phi.T @ b = 0,  tau - 1 <= b <= tau; theta are the constraints' multipliers
    res = linprog(-y, A_eq=X.T, b_eq=np.zeros(X.shape[1]), bounds=(tau - 1.0, tau), method="highs")
    if res.status != 0:
        raise ValueError(f"quantile regression: HiGHS could not solve the programme ({res.message})")
    return -np.asarray(res.eqlin.marginals)


class ConditionalCP:
    """Conditional calibration over the linear class spanned by the columns of ``Phi``.

    Parameters
    ----------
    alpha : float
        Target miscoverage in (0, 1).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(1, 3, 500)
    >>> cp = ConditionalCP(0.1).calibrate(np.c_[np.ones(500), x], x * rng.exponential(size=500))
    >>> cp.threshold(np.c_[np.ones(2), [1.0, 3.0]]).round(1)
    array([1.8, 6.8])
    """

    def __init__(self, alpha: float = 0.1):
        check_alpha(alpha)
        self.alpha = float(alpha)

    def calibrate(self, Phi, scores) -> "ConditionalCP":
        """Fit the ``1 - alpha`` quantile regression on the calibration rows; returns ``self``."""
        X = _features(Phi)
        self.theta = quantile_regression(X, scores, 1.0 - self.alpha)
        self.n, self.d = X.shape
        return self

    @property
    def slack(self) -> float:
        """The guarantee's distance from the target, ``d / (n + 1)``."""
        return self.d / (self.n + 1)

    def threshold(self, Phi) -> np.ndarray:
        """Per-row thresholds ``Phi @ theta`` (score units; a negative one is the empty region,
        reported as 0)."""
        if not hasattr(self, "theta"):
            raise RuntimeError("ConditionalCP: call calibrate() before threshold()")
        X = _features(Phi, d=self.d)
        return np.maximum(X @ self.theta, 0.0)
