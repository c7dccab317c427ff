"""The figures of the study pages, one module per page.

The notebooks hold narrative, parameters and the calls that draw; every function here takes
the data it draws (rows of the per-anchor table, a result table, arrays) and returns a
:class:`matplotlib.figure.Figure` (or the text it builds), so that a figure can be redrawn
from ``results/`` without running a notebook.

Shared here: the page style (:func:`use_style`) and the colours every page uses for the same
thing. The modules, one per page:

- :mod:`egocp.study.pages.data`: the data page (``00_data``): trajectories over the kitchen, head
  speeds, synthetic vs real motion, coverage by displacement, fallback causes, the motion-group
  rule, easy/hard frames, sharpness, depth, registration gaps, and the page's summary sentences;
- :mod:`egocp.study.pages.gap` (page 01): coverage, the Q4 identity, motion groups, displacement
  quartiles, reported vs reproduced, the participant page and its summary;
- :mod:`egocp.study.pages.scores` (page 02): score anatomy, top-quartile overlap, displacement per
  score quartile, Table 2's caption, reported vs reproduced and the summary;
- :mod:`egocp.study.pages.adaptive` (page 03): training curves, coverage and region radius by sigma
  quartile, the online (ACI) stream, the uncertainty tube, Table 3 against the paper; its
  analyses and text are in :mod:`egocp.study.pages.adaptive_summary`, the real-data row's text in
  :mod:`egocp.study.pages.real_ranks`;
- :mod:`egocp.study.pages.overview` (the index page): what ran, reported vs reproduced, the macros of
  ``paper/tables/numbers.tex`` (:func:`~egocp.study.pages.overview.paper_numbers`) and the landing-page
  summary.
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
