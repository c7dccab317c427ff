"""The figures of the study pages, one module per page.

The notebooks hold narrative, parameters and the calls that draw; every function here takes
the data it draws (rows of the per-anchor table, a result table, arrays) and returns a
:class:`matplotlib.figure.Figure` (or the text it builds), so that a figure can be redrawn
from ``results/`` without running a notebook.

Shared here: the page style (:func:`use_style`) and the colours every page uses for the same
thing.
"""

from __future__ import annotations

__all__ = ["STYLE", "GROUP_COLOURS", "SCORE_COLOURS", "use_style"]

#: Matplotlib settings of every page.
STYLE = {"figure.dpi": 100, "axes.grid": True, "grid.alpha": 0.3}

#: Colour of each motion group (the paper's High/Low split).
GROUP_COLOURS = {"High": "tab:red", "Low": "tab:blue"}

#: Colour of each score kind.
SCORE_COLOURS = {"geodesic": "tab:green", "chordal": "tab:orange", "vector": "tab:purple"}


def use_style() -> None:
    """Apply :data:`STYLE` to matplotlib's global settings."""
    import matplotlib.pyplot as plt

    plt.rcParams.update(STYLE)
