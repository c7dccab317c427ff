"""Atomic file writes: nothing is ever left half-written.

Every writer in egocp goes through :func:`atomic_write`: the content is written to a
temporary file in the destination folder (``.<name>.<8 random characters><suffix>``, from
:func:`tempfile.mkstemp`), flushed to disk (``fsync``), then renamed over the destination
(a rename within one file system is atomic), and the folder is synced so that the rename
itself survives a crash. The temporary file is removed if anything fails.

- An existing destination keeps its permission bits; a new file gets ``0o666`` less the
  process's umask, as ``open`` would give it.
- Only regular files are replaced: a destination that exists and is a device, a pipe or a
  socket (``/dev/null``, ``/dev/stdout``) is refused, since renaming over it would put an
  ordinary file in its place; so is an existing file the process may not write (read-only).
- A destination that is a symbolic link stays a link: the file it points to is replaced
  (the temporary file is made beside the link's final target).
- A process killed between ``mkstemp`` and the rename leaves its temporary file behind;
  :func:`clean_stale_temps` removes such orphans once they are old enough that no live
  writer can still own them. (The command line turns SIGTERM into an exception, so that
  a terminated run removes its temporary files too.)
- Several outputs of one run (a summary and the files it describes) are written as one set
  with :class:`OutputSet`: every content goes to its temporary file first, and only when all
  are written are they renamed, one after another; an error or an interruption before that
  removes every temporary file and leaves every destination as it was.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import stat
import tempfile
import threading
import time
import warnings
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text", "clean_stale_temps", "OutputSet", "STALE_TEMP_AGE_S", "NEW_FILE_MODE"]

#: Permission bits of a file that :func:`atomic_write` creates, before the umask.
NEW_FILE_MODE = 0o666

#: Longest file name component kept in a temporary name (file systems allow 255 bytes;
#: the prefix dot, the 8 random characters and the suffix need room too).
_TEMP_NAME_MAX = 200

#: Age (seconds since the last modification) from which :func:`clean_stale_temps` treats a
#: temporary file as an orphan: far longer than any single write of egocp takes.
STALE_TEMP_AGE_S = 3600.0


def _fsync_file(path: str) -> None:
    """Flush a written file's data to disk (opened again: writers get a path, not a handle)."""
    fd = os.open(path, os.O_RDWR if os.name == "nt" else os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    """Sync a folder's entry table (makes a rename durable) where the OS allows it.

    POSIX systems open a directory read-only for that; Windows cannot (and does not need
    to), and some file systems refuse: those cases are skipped, the rename itself is done.
    """
    if os.name == "nt" or not hasattr(os, "O_DIRECTORY"):
        return
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _destination(path: Path) -> Path:
    """The file to replace: ``path`` itself, or the final target of a symbolic link."""
    if path.is_symlink():
        return Path(os.path.realpath(path))
    return path


def _check_destination(path: Path) -> tuple[Path, os.stat_result | None]:
    """The file to replace and its current status; refuses what :func:`atomic_write` must not replace."""
    dest = _destination(path)
    try:
        st = os.stat(dest)
    except FileNotFoundError:
        st = None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(f"{path}: is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise OSError(f"{path}: not a regular file (a device, pipe or socket); refusing to replace it")
        if not os.access(dest, os.W_OK):
            raise PermissionError(f"{path}: the file is read-only; refusing to replace it")
    return dest, st


def _write_temp(dest: Path, st, write, suffix: str) -> str:
    """Write a destination's content to its temporary file (synced, with the final mode); returns its path."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    mode = stat.S_IMODE(st.st_mode) if st is not None else NEW_FILE_MODE & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name[:_TEMP_NAME_MAX]}.", suffix=suffix, dir=dest.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        _fsync_file(tmp)
        os.chmod(tmp, mode)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return tmp


def atomic_write(path, write, suffix: str = ".tmp") -> Path:
    """Call ``write(tmp_path)`` and rename the temporary file to ``path``.

    Parameters
    ----------
    path : str or Path
        Destination (its folder is created). If it is a symbolic link, the link is kept and
        the file it resolves to is replaced.
    write : callable
        Writes the content to the temporary path it is given.
    suffix : str
        Suffix of the temporary name (some writers, such as ``numpy.savez``, need theirs).

    Returns
    -------
    Path
        ``path`` as given.

    Notes
    -----
    The temporary file is ``fsync``-ed before the rename and the folder after it, so that
    after a power loss the destination holds either the old or the new content, never an
    empty or partial file. The destination's permission bits are kept when it exists
    (``NEW_FILE_MODE`` less the umask otherwise): ``mkstemp`` creates ``0o600`` files, which
    would silently make a shared results folder unreadable to others.

    Raises
    ------
    OSError
        Where the destination exists and is not a regular file, is a folder, or is
        read-only for this process (nothing is written then).
    """
    path = Path(path)
    dest, st = _check_destination(path)
    tmp = _write_temp(dest, st, write, suffix)
    try:
        os.replace(tmp, dest)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(dest.parent)
    return path


#: Signals held back while an output set is renamed (raised again right after the last rename).
DEFERRED_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def signals_deferred():
    """Within the block, Ctrl-C, SIGTERM and SIGHUP are held back and raised again after it.

    An output set's renames take microseconds; a signal between two of them would leave new
    files beside old ones (a new per-frame CSV next to a JSON whose recorded SHA-256 is the
    old one's). Held back, the signal lands after the whole set is in place. Python runs
    signal handlers in the main thread only, so the block swaps the handlers there (a
    ``pthread_sigmask`` would not do: another thread would take the signal); elsewhere it
    runs as it is. A power loss or SIGKILL between two renames can still split a set, which
    the SHA-256 each summary records of its companions then shows.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {}
    for signum in DEFERRED_SIGNALS:
        handler = signal.getsignal(signum)
        if handler is None:            # set outside Python: leave it alone
            continue
        previous[signum] = signal.signal(signum, lambda s, frame: pending.append(s))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(pending):
            signal.raise_signal(signum)


class OutputSet:
    """Files written as one set: all to temporary files first, then all renamed.

    Use it as a context manager: :meth:`add` writes one file's content to its temporary file
    at once (so a later file, such as a summary, can describe the earlier ones through
    :meth:`temporary`); leaving the block without an exception renames every temporary file
    over its destination, in the order added; an exception (``KeyboardInterrupt`` and
    ``SystemExit`` included) removes every temporary file and replaces nothing.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputSet() as out:
    ...     _ = out.add(d / "a.txt", lambda tmp: tmp.write_text("a"))
    ...     _ = out.add(d / "b.txt", lambda tmp: tmp.write_text("b"))
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """

    def __init__(self):
        self._items: list[tuple[Path, Path, str]] = []

    def __enter__(self) -> "OutputSet":
        return self

    def add(self, path, write, suffix: str = ".tmp") -> Path:
        """Write ``path``'s content (``write(tmp_path)``) to its temporary file; returns that file's path.

        Raises
        ------
        OSError
            As :func:`atomic_write`, for a destination that must not be replaced.
        """
        path = Path(path)
        dest, st = _check_destination(path)
        tmp = Path(_write_temp(dest, st, write, suffix))
        self._items.append((path, dest, str(tmp)))
        return tmp

    def temporary(self, path) -> Path:
        """The temporary file holding ``path``'s new content (before the set is renamed)."""
        for p, _, tmp in self._items:
            if p == Path(path):
                return Path(tmp)
        raise KeyError(f"{path}: not in this output set")

    def _discard(self) -> None:
        for _, _, tmp in self._items:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None:
            self._discard()
            return False
        try:
            with signals_deferred():
                for _, dest, tmp in self._items:
                    os.replace(tmp, dest)
        except BaseException:
            self._discard()
            raise
        for folder in {dest.parent for _, dest, _ in self._items}:
            _fsync_dir(folder)
        return False


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _temp_name_pattern(suffix: str) -> re.Pattern:
    # mkstemp(prefix=".<name>.", suffix=suffix): 8 characters of [a-z0-9_] in between
    return re.compile(r"\..+\.[a-z0-9_]{8}" + re.escape(suffix))


def clean_stale_temps(folder, suffix: str = ".tmp", older_than_s: float = STALE_TEMP_AGE_S,
                      now: float | None = None) -> list[Path]:
    """Remove the orphan temporary files that :func:`atomic_write` left in ``folder``.

    A writer killed before its rename leaves ``.<name>.<8 random characters><suffix>``
    behind. Only such names are considered (a real file never starts with a dot in
    egocp's folders), only regular files (never a link or a folder), only directly in
    ``folder`` (not below it), and only files last modified at least ``older_than_s``
    seconds ago: a temporary file of a write still in progress is younger than that and
    is left alone.

    Parameters
    ----------
    folder : str or Path
        Folder to clean; a missing folder has nothing to clean.
    suffix : str
        The ``suffix`` the writers passed to :func:`atomic_write` (``".tmp"`` by default,
        ``".npz"`` for prediction cache entries).
    older_than_s : float
        Minimum age in seconds (>= 0).
    now : float, optional
        The current time (``time.time()``); for tests.

    Returns
    -------
    list of Path
        The files removed. A file that cannot be removed (permissions) is reported with a
        :class:`UserWarning` and kept.
    """
    older_than_s = float(older_than_s)
    if not older_than_s >= 0:
        raise ValueError(f"older_than_s: must be a number >= 0, got {older_than_s!r}")
    if not suffix:
        raise ValueError("suffix: must not be empty (it tells temporary files from real ones)")
    folder = Path(folder)
    if not folder.is_dir():
        return []
    pattern = _temp_name_pattern(suffix)
    now = time.time() if now is None else float(now)
    removed = []
    for entry in os.scandir(folder):
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode) or now - st.st_mtime < older_than_s:
                continue
            os.unlink(entry.path)
        except FileNotFoundError:  # another process cleaned or renamed it meanwhile
            continue
        except OSError as exc:
            warnings.warn(f"clean_stale_temps: cannot remove the orphan temporary file {entry.path} ({exc})",
                          UserWarning, stacklevel=2)
            continue
        removed.append(Path(entry.path))
    return removed
