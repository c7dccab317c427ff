"""Atomic file writes: nothing is ever left half-written.

Every writer in egocp goes through :func:`atomic_write`: the content is written to a
temporary file in the destination folder, which is then renamed over the destination (a
rename within one file system is atomic), and removed if anything fails.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text"]


def atomic_write(path, write, suffix: str = ".tmp") -> Path:
    """Call ``write(tmp_path)`` and rename the temporary file to ``path``.

    Parameters
    ----------
    path : str or Path
        Destination (its folder is created).
    write : callable
        Writes the content to the temporary path it is given.
    suffix : str
        Suffix of the temporary name (some writers, such as ``numpy.savez``, need theirs).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
