"""Three-outcome verdicts over a family of cells, with Holm's multiplicity control.

A sentence "the gap holds in N of M cells" counts tests; counted one by one at level 0.05, a
family of 36 cells finds about two by chance, and a cell whose interval merely contains the
target is no evidence that there is no difference. Each cell here has an estimate and its
bootstrap standard error (for example :class:`egocp.conformal.resampled.RecalibratedCoverage`'s
``estimate`` and ``se``), and gets one of three outcomes:

- ``"holds"``: the claim's one-sided test rejects its null after Holm's correction over the
  family. The test is the normal approximation ``z = (estimate - null) / se``, ``p = Phi(z)``
  for a claim that the quantity lies below ``null`` (``alternative="less"``), ``1 - Phi(z)``
  for above (``"greater"``);
- ``"equivalent"``: the quantity is shown to lie within ``reference +- margin`` by two one-sided
  tests (TOST, Schuirmann 1987): ``p = max(1 - Phi((estimate - reference + margin) / se),
  Phi((estimate - reference - margin) / se))``, Holm-corrected over the family as well;
- ``"cannot tell"``: neither (where both reject, which needs ``null`` inside the equivalence
  band, the cell counts as ``"holds"``).

Holm's step-down procedure (Holm 1979) controls the family-wise error rate at ``level`` under
any dependence between the cells: with the p-values sorted, ``p_(1) <= .. <= p_(m)``, the
adjusted ``p~_(i) = max_(j <= i) min(1, (m - j + 1) p_(j))``, and a cell is rejected where its
adjusted p-value is at most ``level``. A cell without a finite estimate or standard error gets
``p = 1`` and stays in the family (it can never hold, and it still costs its share).

scipy's normal distribution only; statsmodels is not needed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from egocp.geometry.validation import as_real_array
from scipy.stats import norm

__all__ = ["HOLDS", "EQUIVALENT", "CANNOT_TELL", "OUTCOMES", "one_sided_p", "tost_p", "holm", "Verdicts",
           "VerdictCounts", "family_verdicts", "count_verdicts", "verdict_sentence"]

HOLDS, EQUIVALENT, CANNOT_TELL = "holds", "equivalent", "cannot tell"
OUTCOMES = (HOLDS, EQUIVALENT, CANNOT_TELL)


def _arrays(estimate, se):
    est = as_real_array(estimate, "estimate")
    s = as_real_array(se, "se")
    try:
        est, s = np.broadcast_arrays(est, s)
    except ValueError:
        raise ValueError(f"se: shape {s.shape} does not match estimate's {est.shape}") from None
    if np.any(s < 0):
        raise ValueError("se: standard errors must be >= 0")
    return est, s


def _z_sf(diff: np.ndarray, se: np.ndarray) -> np.ndarray:
    """``1 - Phi(diff / se)``, with se = 0 read as a point mass (0 above, 1 at or below) and a
    non-finite input as p = 1."""
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(se > 0, norm.sf(diff / np.where(se > 0, se, 1.0)), np.where(diff > 0, 0.0, 1.0))
    return np.where(np.isfinite(diff) & np.isfinite(se), p, 1.0)


def one_sided_p(estimate, se, null: float, alternative: str = "less") -> np.ndarray:
    """One-sided p-value of the claim that the quantity lies below (``"less"``) or above
    (``"greater"``) ``null``, by the normal approximation.

    Parameters
    ----------
    estimate, se : array_like of float, shape (m,) or broadcastable
        Estimates and their bootstrap standard errors (>= 0).
    null : float
        The boundary of the claim: for "the top quartile's coverage lies below 0.85", 0.85.
    alternative : {"less", "greater"}

    Returns
    -------
    numpy.ndarray of float, shape (m,)
        ``Phi((estimate - null) / se)`` for ``"less"``, ``1 - Phi(..)`` for ``"greater"``; 1
        where the estimate or se is not finite; with ``se = 0``, 0 where the estimate lies
        strictly on the claim's side and 1 otherwise.
    """
    est, s = _arrays(estimate, se)
    if alternative == "less":
        return _z_sf(null - est, s)
    if alternative == "greater":
        return _z_sf(est - null, s)
    raise ValueError(f"alternative: expected 'less' or 'greater', got {alternative!r}")


def tost_p(estimate, se, reference: float, margin: float) -> np.ndarray:
    """Two one-sided tests of equivalence: the p-value of the claim that the quantity lies
    within ``(reference - margin, reference + margin)``.

    Parameters
    ----------
    estimate, se : array_like of float, shape (m,)
    reference : float
    margin : float
        Half-width of the equivalence band (> 0), in the estimate's units.

    Returns
    -------
    numpy.ndarray of float
        The larger of the two one-sided p-values (the intersection-union test: no correction
        inside a cell).
    """
    if not margin > 0:
        raise ValueError(f"margin: expected a number > 0, got {margin!r}")
    est, s = _arrays(estimate, se)
    above_low = _z_sf(est - (reference - margin), s)
    below_high = _z_sf((reference + margin) - est, s)
    return np.maximum(above_low, below_high)


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the order given.

    Parameters
    ----------
    pvalues : array_like of float, shape (m,)
        In [0, 1]; NaN is read as 1.

    Returns
    -------
    numpy.ndarray of float, shape (m,)
        ``p~_(i) = max_(j <= i) min(1, (m - j + 1) p_(j))`` over the sorted p-values; a cell is
        rejected at family-wise level ``a`` where its adjusted p-value is ``<= a``.

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03, 0.005]).round(3).tolist()
    [0.03, 0.06, 0.06, 0.02]
    """
    p = as_real_array(pvalues, "pvalues").reshape(-1)
    p = np.where(np.isnan(p), 1.0, p)
    if np.any((p < 0) | (p > 1)):
        raise ValueError("pvalues: must lie in [0, 1]")
    m = len(p)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out = np.empty(m)
    out[order] = np.maximum.accumulate(scaled) if m else scaled
    return out


class Verdicts(NamedTuple):
    """The outcome of every cell of a family (:func:`family_verdicts`).

    Attributes
    ----------
    outcomes : tuple of str
        ``"holds"``, ``"equivalent"`` or ``"cannot tell"`` per cell, in the order given.
    p, p_holm : numpy.ndarray of float, shape (m,)
        The claim's one-sided p-values, raw and Holm-adjusted.
    p_tost, p_tost_holm : numpy.ndarray of float, shape (m,)
        The equivalence tests' p-values, raw and Holm-adjusted.
    level, margin : float
    """

    outcomes: tuple
    p: np.ndarray
    p_holm: np.ndarray
    p_tost: np.ndarray
    p_tost_holm: np.ndarray
    level: float
    margin: float

    def counts(self) -> "VerdictCounts":
        return count_verdicts(self.outcomes)

    def sentence(self, unit: str = "cells") -> str:
        """:func:`verdict_sentence` of the counts at this family's level and margin."""
        return verdict_sentence(self.counts(), level=self.level, margin=self.margin, unit=unit)


def family_verdicts(estimate, se, null: float, alternative: str = "less", *, reference: float | None = None,
             margin: float = 0.05, level: float = 0.05) -> Verdicts:
    """Three-outcome verdicts over a family of cells, each family Holm-corrected.

    Parameters
    ----------
    estimate, se : array_like of float, shape (m,)
        One estimate and its bootstrap standard error per cell.
    null : float
        The claim's boundary (:func:`one_sided_p`).
    alternative : {"less", "greater"}
        The claim's side.
    reference : float, optional
        Centre of the equivalence band; default ``null``.
    margin : float
        Half-width of the band (0.05).
    level : float
        Family-wise error rate of each of the two families of tests (0.05).

    Returns
    -------
    Verdicts

    Examples
    --------
    Table 1's claim, "the top quartile's coverage lies below 0.85", with equivalence to the
    target 0.9 within +-0.05:

    >>> v = family_verdicts([0.70, 0.84, 0.90, 0.905], [0.02, 0.02, 0.01, 0.04], null=0.85, reference=0.9)
    >>> v.outcomes
    ('holds', 'cannot tell', 'equivalent', 'cannot tell')
    """
    if not 0 < float(level) < 1:
        raise ValueError(f"level: expected a number in (0, 1), got {level!r}")
    est, s = _arrays(estimate, se)
    est, s = est.reshape(-1), s.reshape(-1)
    p = one_sided_p(est, s, null, alternative)
    pt = tost_p(est, s, null if reference is None else reference, margin)
    ph, pth = holm(p), holm(pt)
    outcomes = tuple(HOLDS if a <= level else EQUIVALENT if b <= level else CANNOT_TELL for a, b in zip(ph, pth))
    return Verdicts(outcomes, p, ph, pt, pth, float(level), float(margin))


class VerdictCounts(NamedTuple):
    """Cells of a family per outcome."""

    holds: int
    equivalent: int
    cannot_tell: int

    @property
    def total(self) -> int:
        return self.holds + self.equivalent + self.cannot_tell


def count_verdicts(outcomes) -> VerdictCounts:
    """How many cells hold, are equivalent, and cannot be told.

    Parameters
    ----------
    outcomes : iterable of str
        Each one of :data:`OUTCOMES`.
    """
    outcomes = list(outcomes)
    unknown = sorted({o for o in outcomes if o not in OUTCOMES})
    if unknown:
        raise ValueError(f"outcomes: unknown outcome(s) {unknown}; expected one of {list(OUTCOMES)}")
    return VerdictCounts(outcomes.count(HOLDS), outcomes.count(EQUIVALENT), outcomes.count(CANNOT_TELL))


def verdict_sentence(counts: VerdictCounts, *, level: float = 0.05, margin: float = 0.05, unit: str = "cells") -> str:
    """``"holds in 18 of 36 cells (Holm, level 0.05); equivalent within ±0.05 in 3; cannot tell
    in the rest (15)"``.

    Parameters
    ----------
    counts : VerdictCounts
    level, margin : float
        As given to :func:`family_verdicts`.
    unit : str
        The plural noun of the family (``"cells"``).
    """
    rest = f"cannot tell in the rest ({counts.cannot_tell})" if counts.cannot_tell else "cannot tell in none"
    return (f"holds in {counts.holds} of {counts.total} {unit} (Holm, level {level:g}); "
            f"equivalent within ±{margin:g} in {counts.equivalent}; {rest}")
