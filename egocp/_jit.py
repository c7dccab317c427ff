"""numba's ``njit`` with an on-disk cache where one can be written, and without it elsewhere.

``numba.njit(cache=True)`` raises at import time ("cannot cache function ...: no locator
available") where neither the package folder nor the user's cache folder is writable (a
read-only install run by a user without a writable home). egocp's kernels then compile in
memory on first use instead: slower to start, the same results.
"""

from __future__ import annotations

import numba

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
