"""numba's ``njit`` with an on-disk cache where one can be written, and without it elsewhere.

``numba.njit(cache=True)`` raises at import time ("cannot cache function ...: no locator
available") where neither the package folder nor the user's cache folder is writable (a
read-only install run by a user without a writable home). egocp's kernels then compile in
memory on first use instead: slower to start, the same results.

numba is an extra (``egocp[vision]``): where it is absent, importing a module that compiles
kernels (:mod:`egocp.predictors` and :mod:`egocp.difficulty.features` through
:mod:`egocp.geometry.kernels`) raises :class:`egocp._extras.MissingExtraError` in one line
naming the extra, not a bare ``ModuleNotFoundError``.
"""

from __future__ import annotations

from egocp._extras import require

numba = require("numba", "vision", "egocp's compiled pose kernels (egocp.predictors, egocp.difficulty)")

__all__ = ["njit"]


def njit(**options):
    """Decorator: ``numba.njit(cache=True, **options)``, or ``cache=False`` where no cache
    folder can be written."""
    def wrap(func):
        try:
            return numba.njit(cache=True, **options)(func)
        except RuntimeError as exc:
            if "cannot cache" not in str(exc):
                raise
            return numba.njit(cache=False, **options)(func)

    return wrap
