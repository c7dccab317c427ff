"""Atomic writers of the study's outputs: text, CSV, Parquet and figures (PNG and PDF).

Every writer is atomic: the content goes to a temporary file in the destination folder,
which is then renamed over the destination (:func:`os.replace`), so an interrupted run
never leaves a half-written table that a later ``latexmk`` would pick up.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from egocp._io import atomic_write, atomic_write_text

__all__ = ["write_text", "write_csv", "write_parquet", "save_figure"]


def write_text(text: str, path) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_text(path, text)


def write_csv(df: pd.DataFrame, path, index: bool = False) -> Path:
    """Write a DataFrame as CSV atomically (tidy results: ``index=False``)."""
    return atomic_write(path, lambda tmp: df.to_csv(tmp, index=index))


def write_parquet(df, path) -> Path:
    """Write a DataFrame (or the rows of several, one after another) as Parquet atomically
    (no index; pyarrow)."""
    if not isinstance(df, pd.DataFrame):
        df = pd.concat(list(df), ignore_index=True)
    return atomic_write(path, lambda tmp: df.to_parquet(tmp, index=False), suffix=".parquet")


def save_figure(fig, path, dpi: int = 150, formats=("png", "pdf"), **savefig_kw) -> list[Path]:
    """Save a matplotlib figure as PNG and PDF next to each other, each atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Destination without suffix, or with one of ``formats`` (which is replaced).
    dpi : int
        Resolution of the raster formats.
    formats : sequence of str

    Returns
    -------
    list of Path
        The written files, in the order of ``formats``.
    """
    path = Path(path)
    if path.suffix.lstrip(".").lower() in formats:
        path = path.with_suffix("")
    kw = {"bbox_inches": "tight", **savefig_kw}
    out = []
    for fmt in formats:
        dest = path.with_name(f"{path.name}.{fmt}")
        out.append(atomic_write(dest, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt, dpi=dpi, **kw)))
    return out
