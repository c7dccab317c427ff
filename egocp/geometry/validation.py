"""Input checks shared by the geometry and conformal code.

Every check raises :class:`ValueError` that names the argument and the first bad index,
so that a user can find the offending frame in their own data. Nothing is ever dropped.
"""

from __future__ import annotations

import math
import numbers
import operator

import numpy as np

#: Largest allowed entry of ``|R^T R - I|`` for a matrix to count as a rotation.
ORTHONORMAL_TOL = 1e-6

#: Largest allowed ``|1 - ||q|| |`` before a quaternion is refused (otherwise normalised).
QUAT_NORM_TOL = 1e-3


def first_index(mask: np.ndarray) -> tuple[int, ...]:
    """Index (as a tuple) of the first ``True`` entry of ``mask`` in C order."""
    flat = int(np.flatnonzero(mask.ravel())[0])
    return tuple(int(i) for i in np.unravel_index(flat, mask.shape))


def _format_index(idx: tuple[int, ...]) -> str:
    return str(idx[0]) if len(idx) == 1 else str(idx)


def as_finite_array(x, name: str, tail: tuple[int, ...] | None = None,
                    dtype=np.float64) -> np.ndarray:
    """Convert ``x`` to a float array, check its trailing shape and finiteness.

    Parameters
    ----------
    x : array_like
        The input.
    name : str
        Argument name used in error messages.
    tail : tuple of int, optional
        Required trailing shape, for example ``(3, 3)``; a single item of that shape is
        promoted to a batch of one.

    Returns
    -------
    numpy.ndarray
        ``(N, *tail)`` float64 array (or the input's shape when ``tail`` is None).
    """
    arr = as_real_array(x, name)
    try:
        arr = arr.astype(dtype, copy=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: cannot be read as a {np.dtype(dtype).name} array ({exc})") from None
    if tail is not None:
        if arr.shape == tail:
            arr = arr[None]
        if arr.ndim != len(tail) + 1 or arr.shape[1:] != tail:
            want = "(N, " + ", ".join(map(str, tail)) + ")"
            raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = first_index(bad)
        raise ValueError(
            f"{name}: non-finite value {float(arr[idx])!r} at index {_format_index(idx[:1] if tail else idx)}"
        )
    return arr


def _not_real(value) -> str | None:
    """What kind of non-real value ``value`` is (booleans, strings, complex numbers), else None."""
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, (str, bytes, np.str_, np.bytes_)):
        return "a string"
    if isinstance(value, (complex, np.complexfloating)):
        return "a complex number"
    return None


def as_real_array(x, name: str) -> np.ndarray:
    """``x`` as a float64 array, refusing what only looks numeric.

    ``numpy.asarray(x, dtype=float)`` turns ``True`` into 1.0 and ``"3"`` into 3.0, and drops
    the imaginary part of a complex number with a warning at most: a boolean mask or a
    column read as text then calibrates silently. Refused here, naming ``name``, the kind
    and the first index: boolean, string, complex and other non-numeric arrays, and lists
    holding such items (``[1.0, True]``).

    Parameters
    ----------
    x : array_like
        The input (any shape).
    name : str
        Argument name used in error messages.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``x`` (not yet checked for finiteness).

    Examples
    --------
    >>> as_real_array([0.5, True], "scores")
    Traceback (most recent call last):
    ...
    ValueError: scores: must be real numbers, got a boolean (True) at index 1
    """
    kind = {"b": "booleans", "U": "strings", "S": "strings", "c": "complex numbers", "M": "dates",
            "m": "time differences"}
    if isinstance(x, np.ndarray) or hasattr(x, "dtype"):
        arr = np.asarray(x)
        if arr.dtype.kind in kind:
            raise ValueError(f"{name}: must be real numbers, got {kind[arr.dtype.kind]} (dtype {arr.dtype})")
        if arr.dtype.kind != "O":
            return arr.astype(np.float64, copy=False)
    what = _not_real(x)
    if what is not None:
        raise ValueError(f"{name}: must be real numbers, got {what} ({x!r})")
    if isinstance(x, (list, tuple)) or (isinstance(x, np.ndarray) and x.dtype.kind == "O"):
        for i, v in enumerate(np.asarray(x, dtype=object).ravel()):
            what = _not_real(v)
            if what is not None:
                raise ValueError(f"{name}: must be real numbers, got {what} ({v!r}) at index {i}")
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: must be real numbers ({exc})") from None


def as_real_or_indicator(x, name: str) -> np.ndarray:
    """``x`` as float64 where it is real (:func:`as_real_array`) or a boolean array (0/1 indicators,
    such as coverage or miss series, which a statistic of a series may take as they are)."""
    arr = x if isinstance(x, np.ndarray) else None
    if arr is None and isinstance(x, (list, tuple)) and x and all(isinstance(v, (bool, np.bool_)) for v in x):
        arr = np.asarray(x)
    if arr is not None and arr.dtype == bool:
        return arr.astype(np.float64)
    return as_real_array(x, name)


def as_scores(x, name: str = "scores", allow_empty: bool = False) -> np.ndarray:
    """Validate a 1-D array of finite scores.

    Parameters
    ----------
    x : array_like, shape (N,)
        Non-conformity scores: real numbers (booleans, strings and complex numbers are
        refused by name, see :func:`as_real_array`).
    name : str
        Argument name used in error messages.
    allow_empty : bool
        Whether ``N = 0`` is acceptable.
    """
    arr = as_real_array(x, name)
    if arr.ndim == 0:
        arr = arr[None]
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"{name}: is empty (a calibration set needs at least one score)")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: non-finite value {float(arr[i])!r} at index {i}")
    return arr


def as_covered(x, name: str = "covered", allow_empty: bool = False) -> np.ndarray:
    """Validate per-frame coverage indicators: booleans, or numbers that are all 0 or 1.

    Strings, dates, NaN and any other number are refused by name with the first bad index,
    so that a column of scores or of text passed by mistake is not read as "covered".

    Parameters
    ----------
    x : array_like, shape (N,)
    name : str
        Argument name used in error messages.
    allow_empty : bool
        Whether ``N = 0`` is acceptable.

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
    """
    arr = np.asarray(x)
    if arr.ndim != 1 or (arr.size == 0 and not allow_empty):
        what = "a 1-D" if allow_empty else "a non-empty 1-D"
        raise ValueError(f"{name}: expected {what} array of booleans, got shape {arr.shape}")
    if arr.dtype == bool:
        return arr
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name}: expected booleans (or 0/1), got dtype {arr.dtype}")
    bad = ~np.isin(arr, (0, 1))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: expected booleans (or 0/1), got {arr[i].item()!r} at index {i}")
    return arr.astype(bool)


def as_sigma(x, n: int, name: str = "sigma") -> np.ndarray:
    """Validate per-frame difficulty scales: real (:func:`as_real_array`), finite and
    strictly positive, length ``n``."""
    arr = as_real_array(x, name)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},) to match the scores, got {arr.shape}")
    bad = ~np.isfinite(arr) | (arr <= 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: must be finite and > 0, got {float(arr[i])!r} at index {i} "
            "(floor sigma instead of dropping the frame)"
        )
    return arr


def check_same_length(**arrays) -> int:
    """Check that all given arrays share their first dimension and return it."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}={v}" for k, v in lengths.items())
        raise ValueError(f"mismatched lengths: {desc}")
    return next(iter(lengths.values()))


def check_rotations(R: np.ndarray, name: str = "R", tol: float = ORTHONORMAL_TOL) -> None:
    """Refuse matrices that are not rotations.

    Parameters
    ----------
    R : numpy.ndarray, shape (N, 3, 3)
        Candidate rotation matrices (already finite-checked).
    tol : float
        Largest allowed entry of ``|R^T R - I|``; ``det(R)`` must be positive.
    """
    if len(R) == 0:
        return
    gram = np.einsum("nki,nkj->nij", R, R)
    gram[:, [0, 1, 2], [0, 1, 2]] -= 1.0
    err = np.abs(gram).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > tol) | (det <= 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: matrix at index {i} is not a rotation "
            f"(max |R^T R - I| = {err[i]:.3g} > {tol:g} or det = {det[i]:.6g} <= 0)"
        )


def check_alpha(alpha) -> None:
    """Refuse a miscoverage level outside the open interval (0, 1)."""
    if isinstance(alpha, (bool, np.bool_, bytes)):    # a decimal string ("0.1") is exact, and allowed
        raise ValueError(f"alpha: must be a number in (0, 1), got {alpha!r}")
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha: must be a number in (0, 1), got {alpha!r}") from None
    if not (0.0 < a < 1.0):
        raise ValueError(f"alpha: must lie in the open interval (0, 1), got {alpha!r}")


def check_weight(w, name: str) -> float:
    """Score weights must be real numbers, finite and non-negative (``bool`` and strings refused)."""
    if isinstance(w, (bool, str, bytes)) or not isinstance(w, numbers.Real):
        raise ValueError(f"{name}: must be a number >= 0, got {w!r}")
    w = float(w)
    if not np.isfinite(w) or w < 0:
        raise ValueError(f"{name}: must be finite and >= 0, got {w!r}")
    return w


def check_weights(w_rot, w_trans) -> tuple[float, float]:
    """Both score weights (:func:`check_weight`); at least one must be > 0, else every score
    is 0 and so is every threshold."""
    w_rot, w_trans = check_weight(w_rot, "w_rot"), check_weight(w_trans, "w_trans")
    if w_rot == 0 and w_trans == 0:
        raise ValueError("w_rot, w_trans: both are 0, so every score would be 0; give at least one > 0")
    return w_rot, w_trans


def check_int(value, name: str, minimum: int | None = None) -> int:
    """An integer argument (a count, a horizon, a size) as a Python ``int``.

    Accepted: any integer (``int``, numpy integers, ``numbers.Integral``) and a float
    whose value is a whole number (``10.0``). Refused with a :class:`ValueError` that
    names ``name``: ``bool`` (``True`` is not a count), strings (``"3"``), fractional or
    non-finite numbers (``2.5`` is never silently truncated to 2) and anything else.

    Parameters
    ----------
    value : object
        The argument as the caller passed it.
    name : str
        Argument name used in the message.
    minimum : int, optional
        Smallest allowed value (for example 1 for a horizon ``k``).

    Returns
    -------
    int

    Examples
    --------
    >>> check_int(10.0, "k", minimum=1)
    10
    >>> check_int(2.5, "k")
    Traceback (most recent call last):
    ...
    ValueError: k: must be an integer, got 2.5
    """
    out = None
    if not isinstance(value, (bool, np.bool_, str, bytes)):
        if isinstance(value, numbers.Integral):
            out = int(value)
        elif isinstance(value, (float, np.floating)):
            f = float(value)
            if math.isfinite(f) and f.is_integer():
                out = int(f)
        else:
            try:
                out = operator.index(value)   # a 0-d integer array, other __index__ types
            except TypeError:
                out = None
    if out is None:
        raise ValueError(f"{name}: must be an integer, got {value!r}")
    if minimum is not None and out < minimum:
        raise ValueError(f"{name}: must be an integer >= {minimum}, got {value!r}")
    return out


def check_real(value, name: str) -> float:
    """A real-number argument as a finite ``float``, or a :class:`ValueError` naming ``name``.

    ``bool`` and strings are refused (``True`` or ``"abc"`` is never a step size); so are
    NaN and infinities, and anything ``float()`` cannot read.
    """
    ok = not isinstance(value, (bool, np.bool_, str, bytes))
    f = math.nan
    if ok:
        try:
            f = float(value)
        except (TypeError, ValueError):
            ok = False
    if not ok:
        raise ValueError(f"{name}: must be a real number, got {value!r}")
    if not math.isfinite(f):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return f


def normalized_scores(scores: np.ndarray, sigma: np.ndarray, name: str = "sigma") -> np.ndarray:
    """``scores / sigma`` for already validated arrays, refusing a ratio that overflows.

    A ``sigma`` so small that ``score / sigma`` is no longer a finite float (for example
    ``1e3 / 1e-307``) is a bad sigma, not a bad score: the message names ``name`` and the
    first such frame.
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        out = np.asarray(scores, dtype=np.float64) / sigma
    bad = ~np.isfinite(out)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: too small at index {i}: score {float(np.asarray(scores)[i])!r} / {name} "
            f"{float(sigma[i])!r} overflows (floor sigma instead of dropping the frame)"
        )
    return out
