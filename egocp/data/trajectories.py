"""TUM and KITTI trajectory files, and timestamp association.

Formats exactly as the ecosystem writes them (evo's conventions):

* TUM: one pose a line, ``timestamp tx ty tz qx qy qz qw``, camera-to-world, space
  separated, ``#`` comment lines; the quaternion is x, y, z, w (egocp is w-first inside).
* KITTI: one pose a line, the 12 entries of the row-major 3x4 camera-to-world ``[R | t]``,
  no timestamps (frame index instead).

Readers refuse malformed lines with the file and line number, normalise quaternions within
1e-3 (refused beyond), project near-rotations (KITTI prints 7 digits) onto SO(3) within
1e-6 and keep duplicate timestamps as they are. Text is UTF-8 (a byte-order mark at the
start is accepted; undecodable bytes are refused with the file and line); numbers must be
plain decimal or scientific (``1.5``, ``-2e-3``): Python's ``float`` also takes ``1_0`` and
non-ASCII digits, which no trajectory tool writes, so those are refused with file and line;
``nan``/``inf`` are refused as non-finite, and so is a centre coordinate beyond
:data:`MAX_COORDINATE` (``1e300`` parses, but every score and alignment squares it to
``inf``), both with file and line. A file without a single pose (empty, or only
comments) is refused, naming the file; so is a path that is not a regular file (a FIFO, a
device, a folder), before anything is read (:func:`egocp._read.open_regular`). The other
formats (EuRoC, Aria MPS, generic CSV) are in :mod:`egocp.data.formats`, built on the same
helpers. Writers write to a temporary file and
rename, so an interrupted write never leaves half a file.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egocp._io import atomic_write_text
from egocp._read import open_regular
from egocp.geometry import Poses
from egocp.geometry.so3 import _unit_quat_to_matrix
from egocp.geometry.validation import as_real_array, ORTHONORMAL_TOL, QUAT_NORM_TOL

__all__ = ["Trajectory", "read_tum", "write_tum", "read_kitti", "write_kitti", "associate",
           "atomic_write_text"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Timestamped camera-to-world poses.

    Parameters
    ----------
    timestamps : numpy.ndarray, shape (N,)
        Seconds (TUM) or frame indices (KITTI); duplicates are kept.
    poses : Poses, length N
    """

    timestamps: np.ndarray
    poses: Poses

    def __post_init__(self):
        ts = np.asarray(self.timestamps, dtype=np.float64)
        if ts.shape != (len(self.poses),):
            raise ValueError(f"timestamps: expected shape ({len(self.poses)},), got {ts.shape}")
        object.__setattr__(self, "timestamps", ts)

    def __len__(self) -> int:
        return len(self.poses)

    def __getitem__(self, index) -> "Trajectory":
        idx = np.atleast_1d(np.arange(len(self))[index])
        return Trajectory(self.timestamps[idx], self.poses[idx])


#: A plain decimal or scientific number (ASCII digits only, no ``_``), or nan/inf (which
#: parse, to be refused as non-finite with their line).
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
                     re.IGNORECASE)


def _decode_error(path: Path, exc: UnicodeDecodeError) -> ValueError:
    """The ValueError for a file that is not UTF-8, naming the file and the line of the bad byte."""
    where = ""
    try:
        data = path.read_bytes()
        data.decode("utf-8-sig")
    except UnicodeDecodeError as first:     # the exact byte: count the newlines before it
        where = ":" + str(data.count(b"\n", 0, first.start) + 1)
        exc = first
    except OSError:
        pass
    return ValueError(f"{path}{where}: not UTF-8 text ({exc.reason} at byte {exc.start}); "
                      "save the file as UTF-8")


def _text_lines(path: Path):
    """Yield ``(line number, line)`` of a UTF-8 text file (a leading BOM is dropped).

    Raises
    ------
    ValueError
        Naming the file and line where the bytes are not UTF-8.
    egocp._read.NotRegularFileError
        Where ``path`` is a FIFO, socket, device or folder (never opened for a blocking read).
    """
    try:
        with open_regular(path, "r", encoding="utf-8-sig") as fh:
            yield from enumerate(fh, start=1)
    except UnicodeDecodeError as exc:
        raise _decode_error(path, exc) from None


def _no_poses(path: Path) -> ValueError:
    return ValueError(f"{path}: no poses (the file is empty or holds only comments and blank lines)")


def _parse_number(token: str, path: Path, no: int, what: str = "") -> float:
    """``float(token)`` for a plain decimal/scientific number; anything else refused with file:line."""
    if _NUMBER.fullmatch(token) is None:
        col = f" in column {what}" if what else ""
        raise ValueError(f"{path}:{no}: not a plain decimal number{col}: {token[:40]!r}")
    return float(token)


def _numeric_lines(path: Path, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``width`` floats and their 1-based line numbers; comments/blank skipped.

    Raises
    ------
    ValueError
        ``path:line:`` for a row of another width, a token that is not a plain number or a
        non-finite value; ``path:`` for undecodable text or a file without a single row.
    """
    rows, line_no = [], []
    for no, line in _text_lines(path):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.replace(",", " ").split()
        if len(parts) != width:
            raise ValueError(f"{path}:{no}: expected {width} values, got {len(parts)}: {text[:80]!r}")
        for p in parts:
            if _NUMBER.fullmatch(p) is None:
                raise ValueError(f"{path}:{no}: not a plain decimal number {p[:40]!r} in {text[:80]!r}")
        rows.append([float(p) for p in parts])
        line_no.append(no)
    if not rows:
        raise _no_poses(path)
    arr = np.array(rows, dtype=np.float64).reshape(-1, width)
    lines = np.array(line_no, dtype=np.int64)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}:{lines[i]}: non-finite value in pose")
    return arr, lines


#: Largest camera-centre coordinate (magnitude, in the file's units) a reader accepts: the
#: square of a larger one overflows float64 (about 1.8e308) in the scores and alignments.
MAX_COORDINATE = 1e150


def _check_centres(c: np.ndarray, path: Path, lines) -> None:
    """Refuse a camera centre with a coordinate beyond :data:`MAX_COORDINATE`, naming the
    file and line (``lines``: 1-based line numbers, or names such as a frame's, per row)."""
    big = np.abs(c) > MAX_COORDINATE
    if big.any():
        i, j = (int(v) for v in np.argwhere(big)[0])
        row = lines[i]
        where = f"{path}:{row}" if isinstance(row, (int, np.integer)) else f"{path}: {row}"
        raise ValueError(f"{where}: camera centre coordinate {'xyz'[j]} = {c[i, j]:.6g} is beyond "
                         f"+-{MAX_COORDINATE:g}: its square overflows float64 and every score would be inf "
                         "(check the file's units)")


def _unit_quat_rotations(q_wxyz: np.ndarray, path: Path, lines: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) from w-first quaternions read from ``path``.

    Normalised where ``|1 - ||q||| <= 1e-3``; refused beyond with ``path:line`` and the norm.
    """
    norm = np.linalg.norm(q_wxyz, axis=1)
    bad = ~(np.abs(1.0 - norm) <= QUAT_NORM_TOL)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}:{lines[i]}: quaternion norm {norm[i]:.6g} is outside 1 +- {QUAT_NORM_TOL:g}")
    return _unit_quat_to_matrix(q_wxyz / norm[:, None])


def read_tum(path) -> Trajectory:
    """Read a TUM trajectory (``timestamp tx ty tz qx qy qz qw``, camera-to-world).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Trajectory
        Timestamps in seconds, poses with centres in the file's units (metres for TUM).

    Raises
    ------
    ValueError
        Naming the file and line of a malformed row (wrong width, not a plain number,
        non-finite, a centre coordinate beyond :data:`MAX_COORDINATE`) or a quaternion whose
        norm is outside ``1 +- 1e-3``; naming the file of text that is not UTF-8 or holds no
        pose.
    egocp._read.NotRegularFileError
        Where ``path`` is a FIFO, socket, device or folder.
    """
    path = Path(path)
    arr, lines = _numeric_lines(path, 8)
    _check_centres(arr[:, 1:4], path, lines)
    q_wxyz = np.roll(arr[:, 4:8], 1, axis=1)
    return Trajectory(arr[:, 0], Poses(_unit_quat_rotations(q_wxyz, path, lines), arr[:, 1:4], validate=False))


def _project_to_so3(R: np.ndarray, path: Path, lines: np.ndarray) -> np.ndarray:
    gram = np.einsum("nki,nkj->nij", R, R) - np.eye(3)
    err = np.abs(gram).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > ORTHONORMAL_TOL) | (det <= 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}:{lines[i]}: not a rotation (max |R^T R - I| = {err[i]:.3g}, det = {det[i]:.6g})")
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def read_kitti(path, timestamps=None) -> Trajectory:
    """Read a KITTI pose file (12 values a line: row-major 3x4 camera-to-world ``[R | t]``).

    Parameters
    ----------
    path : str or Path
    timestamps : array_like, shape (N,), optional
        Times for the poses (KITTI files carry none); default: frame index 0..N-1.

    Returns
    -------
    Trajectory
        Rotations projected onto SO(3) (the files print 7 digits; refused beyond 1e-6).

    Raises
    ------
    ValueError
        Naming the file and line of a malformed row (wrong width, not a plain number,
        non-finite, a centre coordinate beyond :data:`MAX_COORDINATE`) or a matrix that is
        not a rotation; naming the file of text that is not UTF-8 or holds no pose.
    egocp._read.NotRegularFileError
        Where ``path`` is a FIFO, socket, device or folder.
    """
    path = Path(path)
    arr, lines = _numeric_lines(path, 12)
    T = arr.reshape(-1, 3, 4)
    _check_centres(T[:, :, 3], path, lines)
    R = _project_to_so3(T[:, :, :3], path, lines)
    ts = np.arange(len(arr), dtype=np.float64) if timestamps is None else as_real_array(timestamps, "timestamps")
    return Trajectory(ts, Poses(R, T[:, :, 3], validate=False))


def _rows_text(mat: np.ndarray) -> str:
    # np.savetxt's default "%.18e" with spaces is what evo writes; it round-trips exactly.
    return "".join(" ".join(f"{v:.18e}" for v in row) + "\n" for row in mat)


def write_tum(path, traj: Trajectory) -> None:
    """Write a TUM file (``timestamp tx ty tz qx qy qz qw``) atomically, as evo does."""
    q_wxyz = traj.poses.quat_wxyz()
    mat = np.column_stack([traj.timestamps, traj.poses.c, np.roll(q_wxyz, -1, axis=1)])
    atomic_write_text(path, _rows_text(mat))


def write_kitti(path, traj: Trajectory) -> None:
    """Write a KITTI file (row-major 3x4 camera-to-world per line) atomically."""
    T = np.concatenate([traj.poses.R, traj.poses.c[:, :, None]], axis=2).reshape(-1, 12)
    atomic_write_text(path, _rows_text(T))


def _times(values, name: str) -> np.ndarray:
    """A 1-D float array of timestamps; NaN or infinite entries are refused with their count."""
    t = as_real_array(values, name)
    if t.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array of timestamps, got shape {t.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: {int(bad.sum())} of {len(t)} timestamps are not finite (first at index "
                         f"{first}: {t[first]}); drop or fix those poses before pairing (they would never pair)")
    return t


def _nearest(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each ``a`` entry the index into ``b`` of its nearest entry (ties: first in ``b``'s order)."""
    order = np.argsort(b, kind="stable")
    bs = b[order]
    pos = np.searchsorted(bs, a)
    # leftmost of equal values on each side: argmin's first-index choice for sorted b
    left = np.searchsorted(bs, bs[np.clip(pos - 1, 0, len(bs) - 1)], side="left")
    right = np.searchsorted(bs, bs[np.clip(pos, 0, len(bs) - 1)], side="left")
    dl, dr = np.abs(a - bs[left]), np.abs(bs[right] - a)
    tie_right_first = (dr == dl) & (order[right] < order[left])
    return order[np.where((dr < dl) | tie_right_first, right, left)]


def _first_per_key(key: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Positions that keep, for each distinct ``key``, the entry of least ``dist`` (ties: the first)."""
    pos = np.arange(len(key))
    order = np.lexsort((pos, dist, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return np.sort(order[first])


def associate(times_a, times_b, max_diff: float = 0.02, one_to_one: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Pair each time in ``a`` with the nearest time in ``b`` within ``max_diff``.

    With ``one_to_one=False`` (the default), as evo's ``matching_time_indices``: every ``a``
    entry takes its nearest ``b`` entry (of equally near ones, the first in ``b``'s order;
    unlike evo's ``argmin`` over rounded differences, "nearest" is decided exactly, which
    differs only for times of wildly different magnitude), so one ``b`` entry can serve
    several ``a`` entries; entries with no partner within ``max_diff`` are left out of the
    pairing (their count is ``len(times_a) - len(ia)``).

    With ``one_to_one=True``, as evo's ``associate_trajectories`` (what ``evo_ape`` and
    ``egocp calibrate`` pair with): the shorter of the two sequences is matched against the
    longer one, and each entry on either side is used at most once (where two entries want
    the same partner, the nearer keeps it, ties the first). The pairs are then the same
    whichever file is called ``a``: on TUM fr2/desk with ORB-SLAM, 2174 pairs at
    ``max_diff = 0.01`` both ways, where the many-to-one rule pairs every one of the
    ground truth's 20 000 poses when it is passed as ``a``.

    Parameters
    ----------
    times_a, times_b : array_like, shape (Na,), (Nb,)
        Timestamps (seconds), for example estimate and ground truth; NaN and infinite
        timestamps are refused (with their count), never dropped silently.
    max_diff : float
        Largest accepted time difference (seconds, >= 0; ``inf`` accepts any nearest).
        evo's default is 0.01 s, the TUM benchmark's ``associate.py`` uses 0.02 s.
    one_to_one : bool
        Use each entry of ``b`` (and of ``a``) at most once, see above.

    Returns
    -------
    ia, ib : numpy.ndarray of int
        Indices into ``a`` and ``b`` of the matched pairs, in ``a``'s order.

    Raises
    ------
    ValueError
        Naming ``max_diff`` where it is negative or NaN, ``times_a``/``times_b`` where they
        are not 1-D or hold non-finite values.

    Examples
    --------
    >>> associate([0.0, 0.004, 1.0], [0.0, 1.0], max_diff=0.01)[1].tolist()
    [0, 0, 1]
    >>> associate([0.0, 0.004, 1.0], [0.0, 1.0], max_diff=0.01, one_to_one=True)[1].tolist()
    [0, 1]
    """
    tol = math.nan
    if not isinstance(max_diff, (bool, np.bool_, str, bytes)):
        try:
            tol = float(max_diff)
        except (TypeError, ValueError):
            pass
    if math.isnan(tol):
        raise ValueError(f"max_diff: expected a number of seconds >= 0, got {max_diff!r}")
    if not tol >= 0:
        raise ValueError(f"max_diff: must be >= 0 seconds, got {max_diff!r} (a negative tolerance pairs nothing)")
    a, b = _times(times_a, "times_a"), _times(times_b, "times_b")
    empty = np.zeros(0, dtype=np.int64)
    if len(b) == 0 or len(a) == 0:
        return empty, empty.copy()
    if one_to_one and len(b) < len(a):
        ib, ia = associate(b, a, tol)                 # the shorter side looks for partners
        keep = _first_per_key(ia, np.abs(a[ia] - b[ib]))
        ia, ib = ia[keep], ib[keep]
        order = np.argsort(ia, kind="stable")
        return ia[order], ib[order]
    pick = _nearest(a, b)
    keep = np.abs(a - b[pick]) <= tol
    ia, ib = np.flatnonzero(keep), pick[keep]
    if one_to_one:
        keep = _first_per_key(ib, np.abs(a[ia] - b[ib]))
        ia, ib = ia[keep], ib[keep]
    return ia, ib
