"""Safe file reads: only regular files are opened (a FIFO with no writer would block forever).

:func:`open_regular` opens without blocking (``O_NONBLOCK``) and checks, on the open
descriptor (no race with a file swapped in between), that the path is a regular file; a
FIFO, a socket, a character or block device (``/dev/null``, ``/dev/stdin``, a terminal) or
a folder is refused with :class:`NotRegularFileError` (an ``OSError`` naming the path and
what it is). Every trajectory and EPIC-Fields reader opens its files through it. (The
writers' counterpart, which refuses to replace such paths, is :mod:`egocp._io`.)
"""

from __future__ import annotations

import errno
import os
import stat

__all__ = ["open_regular", "NotRegularFileError", "file_kind"]


class NotRegularFileError(OSError):
    """A path to read is not a regular file (a FIFO, socket, device or folder); ``filename``
    is the path, ``strerror`` says what it is."""

    def __str__(self) -> str:
        return f"{self.filename}: {self.strerror}"


def file_kind(mode: int) -> str:
    """What an ``st_mode`` is, in words (``"a FIFO"``, ``"a character device"``, ...)."""
    for test, name in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"  # pragma: no cover - every POSIX type is named above


def open_regular(path, mode: str = "rb", **kwargs):
    """Open a regular file for reading, refusing FIFOs, sockets, devices and folders.

    Parameters
    ----------
    path : str or Path
        The file (a symbolic link to a regular file is fine).
    mode : {"rb", "r"}
        Binary or text reading.
    **kwargs
        Passed to :func:`open` on the descriptor (``encoding``, ``buffering``, ...).

    Returns
    -------
    file object

    Raises
    ------
    FileNotFoundError, PermissionError
        As :func:`open` raises them.
    NotRegularFileError
        Where ``path`` is not a regular file; nothing was read (the non-blocking open of a
        FIFO returns at once, and the descriptor is closed).
    """
    if mode not in ("rb", "r"):
        raise ValueError(f"mode: open_regular reads only ('rb' or 'r'), got {mode!r}")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except IsADirectoryError:      # Windows; POSIX opens a folder and fstat tells below
        raise NotRegularFileError(errno.EISDIR, "is a folder, not a file", str(path)) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = file_kind(st.st_mode)
            code = errno.EISDIR if stat.S_ISDIR(st.st_mode) else errno.EINVAL
            raise NotRegularFileError(code, f"is {kind}, not a regular file (egocp reads files only: a pipe or "
                                            "device could block or never end)", str(path))
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return open(fd, mode, **kwargs)
    except BaseException:
        os.close(fd)
        raise

