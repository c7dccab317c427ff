"""Split conformal prediction for pose scores: standard, normalized and Mondrian.

Given ``n`` calibration scores that are exchangeable with a test score, the threshold
``q_hat`` = the ``k``-th smallest calibration score with ``k = ceil((n + 1)(1 - alpha))``
covers the test score with probability at least ``1 - alpha`` (and below
``1 - alpha + 1 / (n + 1)`` for continuous scores). Three variants share that rule:

* standard: one threshold for all frames;
* normalized (Romano et al. 2019 style, with a difficulty scale ``sigma``): calibrate on
  ``s / sigma`` and give each frame the radius ``q_hat * sigma``;
* Mondrian: one threshold per bin (for example quartiles of predicted difficulty), which
  guarantees ``1 - alpha`` within every bin.

Coverage metrics and region sizes are in :mod:`egocp.conformal.metrics`.
"""

from __future__ import annotations

import math
import warnings
from decimal import Decimal
from fractions import Fraction

import numpy as np

from egocp.conformal.metrics import RegionSize, region_size
from egocp.geometry.validation import as_scores, as_sigma, check_alpha, check_int, normalized_scores

__all__ = ["alpha_fraction", "conformal_rank", "min_calibration_size", "conformal_quantile", "expected_coverage",
           "SplitCP"]


def alpha_fraction(alpha) -> Fraction:
    """The miscoverage level as an exact fraction of what the user wrote.

    A float is read through its shortest round-trip decimal (``0.1`` is ``1/10``, not the
    binary double just above it), so that ``(n + 1)(1 - alpha)`` is computed exactly.

    Parameters
    ----------
    alpha : float, int, str, Decimal or Fraction
        In the open interval (0, 1).
    """
    check_alpha(alpha)
    if isinstance(alpha, Fraction):
        return alpha
    if isinstance(alpha, (str, Decimal)):
        return Fraction(alpha)
    if isinstance(alpha, (int, np.integer)):
        return Fraction(int(alpha))
    return Fraction(repr(float(alpha)))


def conformal_rank(n: int, alpha) -> int:
    """Rank ``k = ceil((n + 1)(1 - alpha))`` of the split-conformal quantile, exactly.

    Parameters
    ----------
    n : int
        Number of calibration scores (>= 1).
    alpha : float or Fraction
        Miscoverage level in (0, 1).

    Returns
    -------
    int
        ``k`` in ``1 .. n + 1``; ``k = n + 1`` means the threshold is infinite.

    Examples
    --------
    >>> conformal_rank(9, 0.1), conformal_rank(29, 0.1), conformal_rank(8, 0.1)
    (9, 27, 9)
    """
    try:
        n = check_int(n, "n", minimum=1)
    except ValueError:
        raise ValueError(f"n: need a whole number >= 1 of calibration scores, got {n!r}") from None
    a = alpha_fraction(alpha)
    num = (n + 1) * (a.denominator - a.numerator)
    return -(-num // a.denominator)


def min_calibration_size(alpha) -> int:
    """Fewest calibration scores for which split CP at level ``alpha`` has a finite threshold.

    The rank ``k = ceil((n + 1)(1 - alpha))`` (:func:`conformal_rank`) is at most ``n``
    exactly when ``n >= 1 / alpha - 1``, so the answer is ``ceil(1 / alpha) - 1``, computed
    from the decimal the user wrote (:func:`alpha_fraction`), never in floats.

    Parameters
    ----------
    alpha : float
        Miscoverage level in (0, 1).

    Returns
    -------
    int
        For example 9 for ``alpha = 0.1``, 19 for 0.05, 3 for 0.3 (>= 1 for every ``alpha``).

    Examples
    --------
    >>> min_calibration_size(0.1), min_calibration_size(0.05), min_calibration_size(0.3)
    (9, 19, 3)
    """
    a = alpha_fraction(alpha)
    return math.ceil(Fraction(1) / a) - 1


def expected_coverage(n: int, alpha) -> float:
    """Marginal coverage ``k / (n + 1)`` of split CP with continuous scores.

    It lies in ``[1 - alpha, 1 - alpha + 1 / (n + 1))``; 1.0 when the threshold is infinite.
    """
    k = conformal_rank(n, alpha)
    return min(1.0, k / (n + 1))


def conformal_quantile(scores, alpha) -> float:
    """Split-conformal threshold: the ``k``-th smallest score, ``k = ceil((n+1)(1-alpha))``.

    Parameters
    ----------
    scores : array_like, shape (n,)
        Finite calibration scores.
    alpha : float
        Miscoverage level in (0, 1), read exactly (see :func:`alpha_fraction`).

    Returns
    -------
    float
        The threshold, or ``inf`` (with a :class:`UserWarning`) when ``k > n``: too few
        calibration scores for the requested level.

    Notes
    -----
    O(n) selection (``numpy.partition``); memory: one copy of the scores.
    """
    s = as_scores(scores, "scores")
    n = len(s)
    k = conformal_rank(n, alpha)
    if k > n:
        warnings.warn(
            f"conformal_quantile: n={n} calibration scores are too few for alpha={alpha} "
            f"(rank k={k} > n); the threshold is infinite. Need n >= {math.ceil(1 / float(alpha_fraction(alpha))) - 1}.",
            UserWarning,
            stacklevel=2,
        )
        return math.inf
    return float(np.partition(s, k - 1)[k - 1])


def _as_labels(bins, n: int, name: str = "bins") -> np.ndarray:
    """Mondrian bin labels (n,): integers, finite numbers or strings, one kind throughout.

    An object array (labels from a pandas column, ``None`` for a missing one) is read as
    integers, numbers or strings where every entry is one; anything else (``None``, NaN,
    mixed kinds, arbitrary objects) is refused naming the first such entry.
    """
    b = np.asarray(bins)
    if b.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) to match the scores, got {b.shape}")
    if b.dtype.kind == "O":
        b = _object_labels(b, name)
    if b.dtype.kind not in "biufUS":
        raise ValueError(f"{name}: bin labels must be integers, numbers or strings, got dtype {b.dtype}")
    if b.dtype.kind == "f":
        bad = ~np.isfinite(b)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{name}: non-finite bin label {float(b[i])!r} at index {i}")
    return b


def _object_labels(b: np.ndarray, name: str) -> np.ndarray:
    """An object array of labels as an integer, float or string array (see :func:`_as_labels`)."""
    def kind(v):
        if isinstance(v, (bool, np.bool_, int, np.integer)):
            return "integer"
        if isinstance(v, (float, np.floating)):
            return "number" if np.isfinite(v) else None
        return "string" if isinstance(v, (str, np.str_)) else None

    kinds = [kind(v) for v in b]
    for i, k in enumerate(kinds):
        if k is None:
            raise ValueError(f"{name}: bin label {b[i]!r} at index {i} is not an integer, a finite number or "
                             "a string")
    found = set(kinds)
    if found == {"string"}:
        return b.astype(str)
    if "string" in found:
        i = kinds.index("string" if kinds[0] != "string" else next(k for k in kinds if k != "string"))
        raise ValueError(f"{name}: bin labels mix strings and numbers (index 0: {b[0]!r}, index {i}: {b[i]!r})")
    return b.astype(np.int64 if found == {"integer"} else np.float64)


class SplitCP:
    """Split conformal prediction with optional normalization and Mondrian bins.

    Parameters
    ----------
    alpha : float
        Target miscoverage in (0, 1); coverage is at least ``1 - alpha``.

    Attributes
    ----------
    q_hat_ : float
        Threshold of standard/normalized CP (in units of ``score / sigma``).
    q_by_bin_ : dict
        Mondrian thresholds per bin label.
    n_cal_ : int
        Calibration set size; ``n_by_bin_`` per bin for Mondrian CP.

    Examples
    --------
    >>> cp = SplitCP(alpha=0.1).calibrate(np.arange(1.0, 20.0))
    >>> float(cp.threshold())
    18.0
    >>> cp.covers(np.array([17.5, 18.5])).tolist()
    [True, False]
    """

    def __init__(self, alpha: float = 0.1):
        check_alpha(alpha)
        self.alpha = alpha
        self.q_hat_: float | None = None
        self.q_by_bin_: dict | None = None

    def __repr__(self) -> str:
        state = "uncalibrated" if not hasattr(self, "mode_") else f"{self.mode_}, n_cal={self.n_cal_}"
        return f"SplitCP(alpha={self.alpha}, {state})"

    def calibrate(self, scores, sigma=None, bins=None) -> "SplitCP":
        """Compute the threshold(s) from calibration scores.

        Parameters
        ----------
        scores : array_like, shape (n,)
            Calibration non-conformity scores (finite).
        sigma : array_like, shape (n,), optional
            Per-frame difficulty scale (finite, > 0): normalized CP on ``scores / sigma``.
            A sigma so small that ``score / sigma`` overflows is refused as a bad sigma
            (the message names ``sigma`` and the frame), not as a bad score.
        bins : array_like, shape (n,), optional
            Per-frame bin labels: Mondrian CP, one threshold per label.

        Returns
        -------
        SplitCP
            ``self``, calibrated.
        """
        s = as_scores(scores, "scores")
        n = len(s)
        normalized = sigma is not None
        if normalized:
            s = normalized_scores(s, as_sigma(sigma, n, "sigma"), "sigma")
        self.normalized_ = normalized
        self.n_cal_ = n
        if bins is None:
            self.q_hat_ = conformal_quantile(s, self.alpha)
            self.q_by_bin_ = None
            self.mode_ = "normalized" if self.normalized_ else "standard"
        else:
            labels = _as_labels(bins, n)
            self.q_by_bin_, self.n_by_bin_ = {}, {}
            for label in np.unique(labels):
                members = s[labels == label]
                key = label.item() if hasattr(label, "item") else label
                self.n_by_bin_[key] = len(members)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    q = conformal_quantile(members, self.alpha)
                if math.isinf(q):
                    warnings.warn(f"SplitCP: bin {key!r} has only {len(members)} calibration "
                                  f"scores; its threshold is infinite", UserWarning, stacklevel=2)
                self.q_by_bin_[key] = q
            self.q_hat_ = None
            self.mode_ = "mondrian-normalized" if self.normalized_ else "mondrian"
        return self

    def _check_calibrated(self):
        if not hasattr(self, "mode_"):
            raise RuntimeError("SplitCP: call calibrate() before threshold() or covers()")

    def threshold(self, sigma=None, bins=None, n: int | None = None) -> np.ndarray:
        """Per-frame region radius ``q_hat * sigma`` (or the bin's threshold).

        Parameters
        ----------
        sigma : array_like, shape (N,), optional
            Required exactly when calibrated with ``sigma``.
        bins : array_like, shape (N,), optional
            Required exactly when calibrated with ``bins``; every label must have been
            seen in calibration.
        n : int, optional
            For standard CP, the number of frames to broadcast the single threshold to.

        Returns
        -------
        numpy.ndarray, shape (N,) or () for standard CP without ``n``
            Radii in score units (``inf`` where the calibration set was too small).
        """
        self._check_calibrated()
        if (sigma is not None) != self.normalized_:
            raise ValueError("sigma: " + ("required: this SplitCP was calibrated with sigma"
                                          if self.normalized_ else
                                          "given, but this SplitCP was calibrated without sigma"))
        if (bins is not None) != (self.q_by_bin_ is not None):
            raise ValueError("bins: " + ("required: this SplitCP was calibrated with bins"
                                         if self.q_by_bin_ is not None else
                                         "given, but this SplitCP was calibrated without bins"))
        size = None
        if sigma is not None:
            size = len(np.atleast_1d(np.asarray(sigma)))
        elif bins is not None:
            size = len(np.asarray(bins))
        elif n is not None:
            size = check_int(n, "n", minimum=0)
        if self.q_by_bin_ is None:
            base = np.asarray(self.q_hat_) if size is None else np.full(size, self.q_hat_)
        else:
            labels = _as_labels(bins, size)
            base = np.empty(size)
            seen = np.zeros(size, dtype=bool)
            for key, q in self.q_by_bin_.items():
                m = labels == key
                base[m] = q
                seen |= m
            if not seen.all():
                i = int(np.flatnonzero(~seen)[0])
                bad = labels[i].item() if hasattr(labels[i], "item") else labels[i]
                raise ValueError(f"bins: label {bad!r} at index {i} was not in the "
                                 f"calibration bins {sorted(self.q_by_bin_)}")
        if sigma is not None:
            sig = as_sigma(sigma, size, "sigma")
            with np.errstate(over="ignore"):
                radius = base * sig
            bad = np.isfinite(base) & ~np.isfinite(radius)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"sigma: too large at index {i}: the radius q_hat * sigma = "
                                 f"{float(base[i])!r} * {float(sig[i])!r} overflows")
            base = radius
        return base

    def covers(self, scores, sigma=None, bins=None) -> np.ndarray:
        """Whether each test score lies inside its region (``score <= radius``).

        Parameters
        ----------
        scores : array_like, shape (N,)
            Test scores (finite).
        sigma, bins : array_like, shape (N,), optional
            As in :meth:`threshold`.

        Returns
        -------
        numpy.ndarray of bool, shape (N,)
        """
        s = as_scores(scores, "scores", allow_empty=True)
        if sigma is not None:
            as_sigma(sigma, len(s), "sigma")
        if bins is not None:
            _as_labels(bins, len(s))
        return s <= self.threshold(sigma=sigma, bins=bins, n=len(s))

    def region_size(self, kind: str = "geodesic", sigma=None, bins=None, w_rot: float = 1.0,
                    w_trans: float = 1.0) -> "RegionSize":
        """Regions in degrees and scene units (see :func:`region_size`)."""
        return region_size(self.threshold(sigma=sigma, bins=bins), kind, w_rot, w_trans)
