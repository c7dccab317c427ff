"""Progress bars: tqdm where it is installed (every extra but the core brings it), silent
iteration where it is not, so that the core library runs on numpy and scipy alone."""

from __future__ import annotations

__all__ = ["progress_bar"]


def progress_bar(iterable=None, **options):
    """``tqdm.auto.tqdm(iterable, **options)``, or ``iterable`` itself without tqdm.

    Parameters
    ----------
    iterable : iterable
        What to iterate over.
    **options
        tqdm's options (``total``, ``desc``, ``unit``, ``disable``); ignored without tqdm.
    """
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return iterable
    return tqdm(iterable, **options)
