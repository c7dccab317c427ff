"""Table 3 of page 03 as the page shows it: every split and predictor as a methods x horizons
text pivot, and the table's LaTeX caption.

=============================  ==============================================================
function                       what it gives
=============================  ==============================================================
:func:`method_pivots`          every split and predictor of Table 3 as a heading and a pivot
:func:`method_pivot`           one split and predictor as methods x horizons text
:func:`table3_caption`         the LaTeX caption of Table 3
:func:`table3_captioner`       that caption for any predictors, from the stored stage
=============================  ==============================================================

The input is the result table of :func:`egocp.study.tables.adaptive.adaptive_table` (coverages as
fractions in [0, 1]); the caption names the run's settings (data, frames, source, backbone,
backends, the Stage 1 stride).
"""

from __future__ import annotations

import pandas as pd

__all__ = ["method_pivots", "method_pivot", "table3_caption", "table3_captioner"]

#: The Table 3 caption's reading guide (after the settings of the run).
_CAPTION_GUIDE = (
    r"Cov.: test coverage; Q4 own: coverage of the quarter of test frames with the largest own score (the "
    r"paper's Q4; for standard CP it equals $(c-0.75)/0.25$); Q4 $\sigma$: coverage of the quarter with the "
    r"largest Bridge $\sigma$ (known before the outcome). The oracle row ($\sigma$ = the true score) is an "
    r"upper bound, not a method; the leaky rows are ablations whose features are the motion around the target "
    r"frame $i+k$ (poses after the anchor; no residual, forecast or score); Mondrian on displacement: one "
    r"threshold per quartile of the camera step, edges from the calibration frames; the "
    r"oracle-calibration row is a reference calibrated on the first half of each test participant's own frames, "
    r"its numbers are those of the second halves.")


def method_pivots(adaptive: pd.DataFrame, splits: dict, backends: dict, methods):
    """Every split and predictor of Table 3 as a heading and a :func:`method_pivot`.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table`.
    splits : dict of str to (str, sequence of str)
        ``{split: (calibration participant, test participants)}``.
    backends : dict of str to str
        ``{predictor: backend}``, in the order shown.
    methods : sequence of str

    Yields
    ------
    tuple of (str, pandas.DataFrame)
        A Markdown heading and the pivot it names.
    """
    for split, (cal, tests) in splits.items():
        for name, backend in backends.items():
            yield (f"**{split}** (calibration {cal}, test {', '.join(tests)}), {name} "
                   f"[{backend}]: coverage / q4_own / q4_sigma", method_pivot(adaptive, split, name, methods))


def method_pivot(adaptive: pd.DataFrame, split: str, predictor: str, methods) -> pd.DataFrame:
    """One split and predictor of Table 3 as text: a row per method, a column per horizon.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table`.
    split, predictor : str
    methods : sequence of str
        The rows, in order.

    Returns
    -------
    pandas.DataFrame
        Cells ``"coverage / q4_own / q4_sigma"`` (three decimals), columns ``k=10``, ...
    """
    d = adaptive[(adaptive.split == split) & (adaptive.predictor == predictor)].copy()
    d["cell"] = (d.coverage.map("{:.3f}".format) + " / " + d.q4_own.map("{:.3f}".format) + " / "
                 + d.q4_sigma.map("{:.3f}".format))
    pivot = d.pivot(index="method", columns="k", values="cell").reindex(list(methods))
    pivot.columns = [f"k={k}" for k in pivot.columns]
    return pivot


def table3_caption(alpha: float, data_label: str, frames, registered, source: str, backbone: str,
                   backends: dict, stage1_stride: int, skipped=(), pooled=(), unbounded: dict | None = None) -> str:
    """The caption of Table 3 (LaTeX; ``$...$`` is math).

    Parameters
    ----------
    alpha : float
        Target miscoverage.
    data_label : str
        The data (:func:`egocp.study.dataset.data_description`).
    frames : int or str
        Frames per participant as generated, or ``"all"``.
    registered : dict of str to int, optional
        Registered frames per participant (their range is quoted); None to leave it out.
    source : str
        The participant the difficulty models learnt from.
    backbone : str
        The Stage 1 backbone (:func:`egocp.study.pages.adaptive_notes.backbone_text`).
    backends : dict of str to str
        ``{predictor label: backend}`` of the predictors the table shows.
    stage1_stride : int
        The Stage 1 rows use every ``stage1_stride``-th anchor.
    skipped : sequence of str
        Predictors that could not be built.
    pooled : sequence of str
        The participants that ``pooled``, ``quantile`` and ``weighted`` also learnt from.
    unbounded : dict of str to (float, float), optional
        ``{method: (smallest, largest fraction)}`` of test frames whose region is the whole
        space, for the methods that had any.

    Returns
    -------
    str
    """
    counts = list(registered.values()) if registered else []
    whole = "".join(f" {m}'s region is the whole space for {100 * lo:.1f}--{100 * hi:.1f}% of the test frames "
                    "(counted as covered, and as infinite in its median radius)."
                    for m, (lo, hi) in (unbounded or {}).items())
    trained = (f"Difficulty models trained on {source} only" if not pooled else
               f"Difficulty models trained on {source} (pooled, quantile and weighted: {source} and "
               f"{', '.join(pooled)})")
    return (rf"Adaptive CP across participants ($\alpha={alpha:g}$) on {data_label}, "
            rf"{frames} frames per participant"
            + (f" ({min(counts)}--{max(counts)} registered)" if registered else "")
            + rf". {trained}; Stage 1 backbone: {backbone}. "
            + "Backends: " + "; ".join(f"{n} = {b}" for n, b in backends.items()) + ". "
            + f"The Stage 1 rows use the anchors at every {stage1_stride}th frame." + whole + " "
            + _CAPTION_GUIDE
            + (f" Skipped predictors: {', '.join(skipped)}." if skipped else ""))


def table3_captioner(results, alpha: float, frames, source: str, backbone: str, stage1_stride: int):
    """The caption of Table 3 for a subset of predictors, from the stored adaptive stage.

    Parameters
    ----------
    results : egocp.study.run.adaptive.AdaptiveResults
        Its ``data``, ``labels``, ``backends``, ``skipped`` and the pooled participants.
    alpha, frames, source, backbone, stage1_stride
        As :func:`table3_caption` (``frames`` as generated; ``"all"`` is used on EPIC-Fields).

    Returns
    -------
    callable
        ``caption(predictors) -> str``.
    """
    data = results.data

    def caption(predictors):
        table = getattr(results, "table", None)
        shown = table[table["predictor"].isin(list(predictors))] if table is not None and len(table) else None
        unbounded = {}
        if shown is not None and "unbounded_fraction" in shown:
            for m, g in shown.groupby("method", sort=False):
                f = g["unbounded_fraction"].dropna()
                if len(f) and f.max() > 0:
                    unbounded[m] = (float(f.min()), float(f.max()))
        return table3_caption(alpha, data["label"], frames if data["synthetic"] else "all",
                              data["frames_of"] if data["synthetic"] else None, source, backbone,
                              {results.labels.get(n, n): results.backends[n] for n in predictors}, stage1_stride,
                              results.skipped, results.record.get("pooled", ()), unbounded)

    return caption
