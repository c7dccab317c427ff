"""The figures and sentences of the study pages, by page and section.

The notebooks hold narrative, parameters and the calls that draw; every function here takes
the data it draws (rows of the per-anchor table, a result table, arrays) and returns a
:class:`matplotlib.figure.Figure`, the text it builds or a small table the page displays, so
that a figure can be redrawn from ``results/`` without running a notebook. What a page shows
but does not draw or word (the study's tables, streams, training record, the paper's numbers
beside this run's) is computed in the study's own modules.

Shared here: the page style (:func:`use_style`) and the colours every page uses for the same
thing (:data:`GROUP_COLOURS`, :data:`SCORE_COLOURS`, :func:`predictor_colours`,
:func:`group_colours`, :func:`group_legend`). The modules:

- the data page (``00_data``): :mod:`~egocp.study.pages.data` (its tables, fallback causes, the
  world's checks, the motion-group rule and the summary sentences),
  :mod:`~egocp.study.pages.data_motion` (trajectories over the kitchen, head speeds, synthetic
  vs real motion, coverage by displacement) and :mod:`~egocp.study.pages.data_frames` (easy and
  hard frames, sharpness, depth, registration gaps);
- page 01: :mod:`~egocp.study.pages.gap` (coverage, the Q4 identity, motion groups, displacement
  quartiles, reported vs reproduced, the summary) and :mod:`~egocp.study.pages.gap_participant`
  (the participant page);
- page 02: :mod:`~egocp.study.pages.scores` (score anatomy, top-quartile overlap, displacement per
  score quartile, Table 2's caption, reported vs reproduced and the summary);
- page 03: :mod:`~egocp.study.pages.adaptive` (its figures: training curves, coverage and region
  radius by sigma quartile, the online (ACI) stream, the uncertainty tube, Table 3 against the
  paper), :mod:`~egocp.study.pages.adaptive_summary` (its findings and summary),
  :mod:`~egocp.study.pages.adaptive_notes` (what it prints about the run),
  :mod:`~egocp.study.pages.table3_text` (Table 3's pivots and caption) and
  :mod:`~egocp.study.pages.real_data` (the real-data row);
- the index page: :mod:`~egocp.study.pages.overview` (its tables and figures: what ran, reported
  vs reproduced, the headline figure) and :mod:`~egocp.study.pages.overview_text` (its text: the
  macros of ``paper/tables/numbers.tex`` (:func:`~egocp.study.pages.overview_text.paper_numbers`),
  the landing-page summary, the headline sentence and the links to the pages).
"""

from __future__ import annotations

__all__ = ["STYLE", "GROUP_COLOURS", "SCORE_COLOURS", "use_style", "predictor_colours", "group_colours",
           "group_legend"]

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


def predictor_colours(names) -> dict:
    """``{predictor: "C<i>"}``: matplotlib's colour cycle in the order the predictors ran.

    Parameters
    ----------
    names : iterable of str
        Predictor names (the keys of the page's ``predictions``), in order.

    Returns
    -------
    dict of str to str
    """
    return {name: f"C{i}" for i, name in enumerate(names)}


def group_colours(keys, groups, default: str = "0.6") -> list:
    """The :data:`GROUP_COLOURS` colour of each of ``keys`` (participants) under ``groups``
    (``{participant: "High" | "Low"}``); ``default`` where a participant has no group."""
    return [GROUP_COLOURS.get(groups.get(k), default) for k in keys]


def group_legend(alpha: float | None = None, suffix: str = "") -> list:
    """One legend patch per motion group (``"High<suffix>"``, ``"Low<suffix>"``) in its colour."""
    from matplotlib.patches import Patch

    return [Patch(color=c, alpha=alpha, label=f"{g}{suffix}") for g, c in GROUP_COLOURS.items()]
