"""A guard for tests of inputs that could block (a FIFO with no writer): fail, do not hang."""

from __future__ import annotations

import contextlib
import signal

import pytest


@contextlib.contextmanager
def no_hang(seconds: int = 10, what: str = "the call"):
    """Fail the calling test if the block runs longer than ``seconds`` (POSIX ``SIGALRM``).

    Parameters
    ----------
    seconds : int
        Wall-clock limit of the block.
    what : str
        Named in the failure message.
    """
    if not hasattr(signal, "SIGALRM"):      # pragma: no cover - Windows: run unguarded
        yield
        return

    def fail(signum, frame):
        pytest.fail(f"{what} blocked for more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, fail)
    signal.alarm(int(seconds))
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
