"""How long a bootstrap block must be: the dependence length of a series.

A block bootstrap keeps the dependence inside a block, so its blocks must be about as long as
the series' dependence: too short and the interval comes out as narrow as a binomial one, too
long and it has few blocks to draw from. :func:`automatic_block_length` estimates the length
from the series itself, by the rule of Politis and White (2004, with the correction of Patton,
Politis and White 2009) for the circular block bootstrap:

    b = (2 G^2 / D)^(1/3) n^(1/3),  G = sum_k lambda(k/M) |k| R(k),  D = (4/3) g^2,
    g = sum_k lambda(k/M) R(k),

over ``|k| <= M``, ``R`` the sample autocovariance, ``lambda`` the flat-top kernel (1 up to 1/2,
falling linearly to 0 at 1) and ``M = 2 m``, ``m`` the first lag after which ``K = max(5,
sqrt(log10 n))`` autocorrelations in a row lie within ``2 sqrt(log10(n) / n)`` of 0. Where
that holds from lag 1 on (``m = 0``: no autocorrelation stands out) the block is 1.

numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from egocp.geometry.validation import as_real_or_indicator

__all__ = ["automatic_block_length"]


def _autocovariance(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocovariances (max_lag + 1,) at lags 0..max_lag (divided by n)."""
    n = len(x)
    d = x - x.mean()
    f = np.fft.rfft(d, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[: max_lag + 1] / n
    return acov


def automatic_block_length(x, max_block: int | None = None) -> int:
    """Circular-block-bootstrap block length (rows) for the series ``x`` (Politis-White).

    Parameters
    ----------
    x : array_like, shape (n,)
        The series in time order (for a coverage: the 0/1 miss indicator of the test frames).
    max_block : int, optional
        Upper bound; default ``ceil(n / 3)`` (at least three blocks a resample).

    Returns
    -------
    int
        In ``[1, max_block]``; 1 for a series without dependence, a constant series or
        fewer than 8 rows.
    """
    v = as_real_or_indicator(x, "x").reshape(-1)
    n = len(v)
    cap = max(1, math.ceil(n / 3)) if max_block is None else max(1, int(max_block))
    if n < 8 or not np.all(np.isfinite(v)) or np.ptp(v) == 0:
        return 1
    k_n = max(5, int(math.sqrt(math.log10(n))))
    max_lag = min(n - 1, max(2 * k_n, int(2 * math.sqrt(n)) + k_n))
    acov = _autocovariance(v, max_lag)
    if acov[0] <= 0:
        return 1
    rho = acov[1:] / acov[0]
    bound = 2.0 * math.sqrt(math.log10(n) / n)
    small = np.abs(rho) < bound
    m = None
    for lag in range(len(rho) - k_n + 1):
        if small[lag:lag + k_n].all():
            m = lag                  # rho[lag] is at lag + 1: the last significant lag is `lag`
            break
    if m is None:
        m = len(rho) - k_n
    if m == 0:
        # no autocorrelation stands out at any lag: nothing to keep inside a block (the formula
        # would turn the noise of the sample autocorrelations into a block of 2 to 4)
        return 1
    big_m = min(2 * max(m, 1), max_lag)
    lags = np.arange(-big_m, big_m + 1)
    t = np.abs(lags) / big_m
    kernel = np.where(t <= 0.5, 1.0, np.where(t <= 1.0, 2.0 * (1.0 - t), 0.0))
    r = acov[np.abs(lags)]
    g_big = float(np.sum(kernel * np.abs(lags) * r))
    g_small = float(np.sum(kernel * r))
    d = (4.0 / 3.0) * g_small ** 2
    if d <= 0 or g_big == 0:
        return 1
    b = (2.0 * g_big ** 2 / d) ** (1.0 / 3.0) * n ** (1.0 / 3.0)
    return int(min(cap, max(1, math.ceil(b))))
