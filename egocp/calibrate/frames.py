"""A small table of numpy columns: ``egocp calibrate``'s one row per (estimate, ground-truth) pair.

Shaped after evo's ``Result`` (per-pose arrays in one container, written by separate tools),
so that the core library needs no pandas: columns are numpy arrays of one length,
:meth:`FrameTable.to_csv` writes them with the standard library, and
:meth:`FrameTable.to_pandas` hands them to pandas where it is installed.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping

import numpy as np

__all__ = ["FrameTable"]


class FrameTable:
    """Columns of equal length, in a fixed order.

    Parameters
    ----------
    columns : mapping of str to array_like
        ``{name: values}``, each of shape (N,).

    Examples
    --------
    >>> t = FrameTable({"set": ["cal", "test"], "score": [0.5, 2.0]})
    >>> len(t), t.columns, t["score"].tolist()
    (2, ('set', 'score'), [0.5, 2.0])
    >>> t.rows(t["set"] == "test")["score"].tolist()
    [2.0]
    """

    def __init__(self, columns: Mapping):
        self._data = {str(k): np.asarray(v) for k, v in columns.items()}
        lengths = {k: v.shape for k, v in self._data.items()}
        if any(len(s) != 1 for s in lengths.values()) or len({s[0] for s in lengths.values()}) > 1:
            raise ValueError(f"FrameTable: columns must be 1-D arrays of one length, got shapes {lengths}")

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names in order."""
        return tuple(self._data)

    def __len__(self) -> int:
        return len(next(iter(self._data.values()))) if self._data else 0

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[name]
        except KeyError:
            raise KeyError(f"FrameTable: no column {name!r} (columns: {', '.join(self._data)})") from None

    def __repr__(self) -> str:
        return f"FrameTable({len(self)} rows: {', '.join(self._data)})"

    def rows(self, mask) -> "FrameTable":
        """The rows where ``mask`` (bool, shape (N,)) is true, or at the given indices."""
        return FrameTable({k: v[mask] for k, v in self._data.items()})

    def select(self, names: Iterable[str]) -> "FrameTable":
        """A table of the named columns, in the order given."""
        return FrameTable({n: self[n] for n in names})

    @classmethod
    def concat(cls, tables: Iterable["FrameTable"]) -> "FrameTable":
        """Rows of ``tables`` one after another (every table has the same columns)."""
        tables = list(tables)
        names = tables[0].columns
        if any(t.columns != names for t in tables):
            raise ValueError("FrameTable.concat: tables have different columns")
        return cls({n: np.concatenate([t[n] for t in tables]) for n in names})

    def to_csv(self, path) -> None:
        """Write a header line and one line per row (floats in Python's shortest round-trip
        form, as pandas writes them; booleans as ``True``/``False``)."""
        with open(path, "w", newline="", encoding="utf-8") as fh:
            self.write_csv(fh)

    def write_csv(self, fh) -> None:
        """:meth:`to_csv` into an open text file (``newline=""``) or an ``io.StringIO``."""
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(zip(*(v.tolist() for v in self._data.values())))

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (needs pandas: ``egocp[study]``)."""
        from egocp._extras import require

        return require("pandas", what="FrameTable.to_pandas").DataFrame(self._data)
