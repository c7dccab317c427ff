"""Delimited text tables with a header, their columns picked by name: the shared reader of the
CSV-like trajectory formats (EuRoC, Aria MPS, ``csv``) of :mod:`egocp.data.formats`.

numpy only. Errors name the file and line (``path:line: ...``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from decimal import Decimal
from pathlib import Path

import numpy as np

from egocp.data.trajectories import (
    _NUMBER,
    Trajectory,
    _check_centres,
    _no_poses,
    _text_lines,
    _unit_quat_rotations,
)
from egocp.geometry import Poses

#: The pose roles of a table: camera centre, quaternion w-x-y-z (``t``, the time, is optional).
POSE_ROLES = ("x", "y", "z", "qw", "qx", "qy", "qz")

#: A trailing unit such as `` [m]`` or `` []`` in a header name.
_UNIT = re.compile(r"\s*\[[^\]]*\]\s*$")
_INTEGER = re.compile(r"[+-]?[0-9]+")


# --- tables with a header -----------------------------------------------------------------


def _delimiter(header: str) -> str | None:
    """The delimiter a header line uses: comma, tab or semicolon, else whitespace (None)."""
    for d in (",", "\t", ";"):
        if d in header:
            return d
    return None


def _split(text: str, delim: str | None) -> list[str]:
    return [p.strip() for p in text.split(delim)] if delim else text.split()


def _header_names(text: str) -> tuple[list[str], str | None]:
    """Column names of a header line (a leading ``#`` dropped) and its delimiter."""
    delim = _delimiter(text)
    names = _split(text, delim)
    if names:
        names[0] = names[0].lstrip("#").strip()
    # spreadsheet exports quote their header names ("time","px",...)
    names = [n[1:-1] if len(n) >= 2 and n[0] == n[-1] and n[0] in "\"'" else n for n in names]
    return names, delim


def _column_hits(names: list[str], wanted: str) -> list[int]:
    """Indices of the header entries named ``wanted`` (exactly, else without a ``[unit]``)."""
    hits = [i for i, n in enumerate(names) if n == wanted]
    return hits or [i for i, n in enumerate(names) if _UNIT.sub("", n) == wanted]


def _column_index(hits: list[int], names: list[str], wanted: str, path: Path, no: int, fmt: str) -> int:
    if len(hits) > 1:
        raise ValueError(f"{path}:{no}: column {wanted!r} appears {len(hits)} times in the header")
    if not hits:
        have = ", ".join(names)
        raise ValueError(f"{path}:{no}: the {fmt} header has no column {wanted!r} "
                         f"(its columns: {have[:400]})")
    return hits[0]


def _read_table(path: Path, wanted: Mapping[str, str], fmt: str, text_roles=(), optional=()):
    """Columns of a delimited text table with a header, picked by name.

    Parameters
    ----------
    wanted : mapping role -> column name
    text_roles : roles kept as strings (all others must be plain numbers)
    optional : roles whose column may be absent (left out of the result)

    Returns
    -------
    cols : dict role -> list of str (the raw cells)
    names : dict role -> column name as in the header
    lines : numpy.ndarray of int, the 1-based line of each row
    """
    header_no, idx, delim, ncol, header = None, {}, None, 0, []
    cols: dict[str, list[str]] = {}
    lines: list[int] = []
    for no, line in _text_lines(path):
        text = line.strip()
        if not text:
            continue
        if header_no is None:
            names, delim = _header_names(text)
            if all(_NUMBER.fullmatch(n) for n in names):
                raise ValueError(f"{path}:{no}: expected the {fmt} header line naming the columns, "
                                 f"got a row of numbers: {text[:80]!r}")
            for role, name in wanted.items():
                hits = _column_hits(names, name)
                if hits or role not in optional:
                    idx[role] = _column_index(hits, names, name, path, no, fmt)
            header_no, ncol, header = no, len(names), names
            cols = {role: [] for role in idx}
            continue
        if text.startswith("#"):
            continue
        parts = _split(text, delim)
        if len(parts) != ncol:
            raise ValueError(f"{path}:{no}: expected {ncol} values (as the header on line "
                             f"{header_no}), got {len(parts)}: {text[:80]!r}")
        for role, i in idx.items():
            cols[role].append(parts[i])
        lines.append(no)
    if not lines:
        raise _no_poses(path)
    line_arr = np.array(lines, dtype=np.int64)
    for role, i in idx.items():
        if role in text_roles:
            continue
        for tok, no in zip(cols[role], lines):
            if _NUMBER.fullmatch(tok) is None:
                raise ValueError(f"{path}:{no}: not a plain decimal number in column "
                                 f"{header[i]!r}: {tok[:40]!r}")
    return cols, {role: header[i] for role, i in idx.items()}, line_arr


def _floats(tokens: list[str], name: str, path: Path, lines: np.ndarray) -> np.ndarray:
    arr = np.array([float(t) for t in tokens], dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}:{lines[i]}: non-finite value {tokens[i]!r} in column {name!r}")
    return arr


def _seconds(tokens: list[str], power: int, name: str, path: Path, lines: np.ndarray) -> np.ndarray:
    """Timestamps in units of ``10**-power`` s as float seconds, correctly rounded."""
    if power == 0:
        return _floats(tokens, name, path, lines)
    scale = 10 ** power
    out = np.empty(len(tokens), dtype=np.float64)
    for k, tok in enumerate(tokens):
        if _INTEGER.fullmatch(tok):
            out[k] = int(tok) / scale                 # int / int: correctly rounded
        else:
            out[k] = float(Decimal(tok).scaleb(-power))
    bad = ~np.isfinite(out)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}:{lines[i]}: non-finite value {tokens[i]!r} in column {name!r}")
    return out


def _trajectory(cols, names, lines, path: Path, power: int | None) -> Trajectory:
    """Build the trajectory from the role columns (quaternion w-x-y-z, centre x-y-z)."""
    vals = {r: _floats(cols[r], names[r], path, lines) for r in POSE_ROLES}
    q_wxyz = np.column_stack([vals["qw"], vals["qx"], vals["qy"], vals["qz"]])
    c = np.column_stack([vals["x"], vals["y"], vals["z"]])
    _check_centres(c, path, lines)
    R = _unit_quat_rotations(q_wxyz, path, lines)
    if "t" in cols:
        ts = _seconds(cols["t"], power or 0, names["t"], path, lines)
    else:
        ts = np.arange(len(lines), dtype=np.float64)
    return Trajectory(ts, Poses(R, c, validate=False))


