"""The findings and the summary of section 03 (adaptive CP), beside its figures (:mod:`egocp.study.pages.adaptive`).

Everything here takes what the adaptive stage stored (:mod:`egocp.study.run.adaptive`: the
result table of :func:`egocp.study.tables.adaptive.adaptive_study`, its per-frame regions, the
rank, shift and transfer tables) and returns a small display table or the sentences of the
page. What the page prints about its run is in :mod:`egocp.study.pages.adaptive_notes`, Table
3's pivots and caption in :mod:`egocp.study.pages.table3_text`; the stream, the tube's regions
and the training record are computed in :mod:`egocp.study.streams`, :mod:`egocp.study.tube` and
:mod:`egocp.study.training_record`, the comparison with the paper in
:mod:`egocp.study.reported`. The names notebook 03 calls from those modules are also
reachable here.

Units: scores, sigmas and radii are in the data's scene unit (``score_unit_mm`` millimetres
per unit on the synthetic set, COLMAP units on EPIC-Fields); coverages are fractions in
[0, 1].

============================  ==================================================================
function                      what it gives
============================  ==================================================================
:func:`focus_cell`            the (split, predictor, k) the figures zoom into
:func:`tube`                  the tube figure's video, path and per-anchor regions
:func:`method_table`          every method that ran, read from the stored provenance
:func:`sigma_ranks`           Spearman correlation of each method's sigma with the test scores
:func:`rank_sentences`        what the rank table's paired intervals say about the focus cell
:func:`rotation_extents`      the rotation extents of the median regions
:func:`shift_markdown`        the two splits' asymmetry, from the shift and second-half tables
:func:`transfer_pivot`        the transfer checks per method, split and horizon
:func:`summary_lines`         the bullet points of the page's summary (the sentences chosen from
                              the numbers)
============================  ==================================================================
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.pages.adaptive_notes import undertrained
from egocp.study.streams import OnlineStream
from egocp.study.tube import tube_regions, tube_video, video_paths

# re-exported for the notebooks (03_adaptive calls them as summary.<name>)
from egocp.study.pages.adaptive_notes import (backbone_report, backbone_text, histories, stored_note,  # noqa: F401
                                              training_note)
from egocp.study.pages.table3_text import method_pivots, table3_captioner  # noqa: F401
from egocp.study.reported import reported_comparison  # noqa: F401
from egocp.study.streams import online_stream, stored_streams  # noqa: F401

__all__ = ["focus_cell", "tube", "method_table", "sigma_ranks", "rank_sentences", "rotation_extents", "shift_markdown",
           "transfer_pivot", "summary_lines", "RANKED_METHODS", "SUMMARY_METHODS"]



def __getattr__(name: str):
    # RANKED_METHODS: the methods with a sigma of their own, in the order :func:`sigma_ranks` lists them
    # (read from the registry when looked up, so a method registered later is among them)
    if name == "RANKED_METHODS":
        from egocp.study.methods import method_names

        return method_names(ranked=True, order="ranks")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The methods the summary quotes for every split and horizon.
SUMMARY_METHODS = ("std-cp", "bridge", "mondrian", "oracle", "leaky")


def focus_cell(splits, predictors, horizons, adaptive: pd.DataFrame | None = None) -> tuple:
    """The cell of Table 3 that the figures zoom into: cal-P06, const-vel, k = 10 where they ran.

    Parameters
    ----------
    splits, predictors : iterable of str
        The split names (``"cal-P06"``, ...) and predictor names of the run, in order.
    horizons : sequence of int
        The horizons k of the run (frames).
    adaptive : pandas.DataFrame, optional
        :func:`egocp.study.tables.adaptive.adaptive_table`; where given, the cell must have been evaluated.

    Returns
    -------
    tuple of (str, str, int)
        ``(split, predictor, k)``; each the first of its kind where the preferred one did not run.

    Raises
    ------
    ValueError
        Where ``adaptive`` notes that the cell has no anchors on one side of the split.

    Examples
    --------
    >>> focus_cell(["cal-P10"], ["lightglue", "const-vel"], [20, 30])
    ('cal-P10', 'const-vel', 20)
    """
    splits, predictors = list(splits), list(predictors)
    split, pred, k = ("cal-P06" if "cal-P06" in splits else splits[0],
                      "const-vel" if "const-vel" in predictors else predictors[0],
                      10 if 10 in horizons else horizons[0])
    notes = (adaptive.set_index(["split", "predictor", "k"]).loc[[(split, pred, k)], "note"].fillna("").astype(str)
             if adaptive is not None else pd.Series([], dtype=str))
    if notes.str.contains("no calibration anchors|no test anchors").any():
        raise ValueError(f"{pred} at k={k} has no anchors on one side of {split}: "
                         "pick other predictors/horizons for this notebook")
    return split, pred, k


def tube(anchors: pd.DataFrame, cal: dict, stream: dict, participant: str, alpha: float) -> dict:
    """The tube figure's inputs: the stream video that travels furthest and the
    Bridge-normalized region of each of its anchors.

    Parameters
    ----------
    anchors : pandas.DataFrame
        The per-anchor table (the videos' paths, :func:`egocp.study.tube.video_paths`).
    cal, stream : dict
        :func:`egocp.study.streams.stored_streams`.
    participant : str
        The stream's participant.
    alpha : float

    Returns
    -------
    dict
        ``video`` (id), ``path`` (N, 3), ``pred`` and ``true`` (M, 3) centres of frame i + k,
        ``radius`` (M,) translation radii and ``covered`` (M,); scene units.
    """
    paths = video_paths(anchors, participant)
    video = tube_video(paths, stream["vid"])
    m = stream["vid"] == video
    radius, covered = tube_regions(cal["score"], cal["sigma"], stream["score"][m], stream["sigma"][m], alpha)
    return {"video": video, "path": paths[video], "pred": stream["pred_c"][m], "true": stream["true_c"][m],
            "radius": radius, "covered": covered}


def method_table(regions: pd.DataFrame) -> pd.DataFrame:
    """Every method that ran, what it is and what its sigma was trained on: read from the
    stored regions' provenance (``results/regions.parquet``), not typed in.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (a ``provenance`` JSON per row).

    Returns
    -------
    pandas.DataFrame
        ``method, what it is, sigma from, trained on, training rows`` (the range over the
        cells: the methods that fit their own model train on each predictor's and horizon's
        source anchors), in the registry's table order (:func:`egocp.study.methods.method_names`).
    """
    import json

    from egocp.study.methods import method_labels, method_names

    ADAPTIVE_METHODS, METHOD_LABELS = method_names(), method_labels()

    rows = []
    have = regions.drop_duplicates(["method", "provenance"])[["method", "provenance"]]
    for m in [m for m in ADAPTIVE_METHODS if m in set(have["method"])] + sorted(set(have["method"]) - set(ADAPTIVE_METHODS)):
        prov = [json.loads(p) for p in have.loc[have["method"] == m, "provenance"]]
        trained = list(dict.fromkeys(p for d in prov for p in d.get("trained_on", [])))
        n = sorted({int(d.get("training_rows", 0)) for d in prov})
        rows.append({"method": m, "what it is": METHOD_LABELS.get(m, ""), "sigma from": prov[0].get("inputs", ""),
                     "trained on": ", ".join(trained) or "nothing (no training)",
                     "training rows": (f"{n[0]}" if len(n) == 1 else f"{n[0]}-{n[-1]}") if n != [0] else "0"})
    return pd.DataFrame(rows)


def sigma_ranks(ranks: pd.DataFrame, cell: tuple, methods=None) -> pd.DataFrame:
    """How well each method's sigma ranks the realised test scores in one cell: the stored
    ``results/adaptive_sigma_ranks.csv`` (:func:`egocp.study.uncertainty.sigma_rank_table`).

    Parameters
    ----------
    ranks : pandas.DataFrame
        The stored rank table.
    cell : tuple of (str, str, int)
        ``(split, predictor, k)``.
    methods : sequence of str, optional
        Methods with a sigma of their own, in display order (those that ran); default the
        registry's ranked methods in rank order (``RANKED_METHODS``).

    Returns
    -------
    pandas.DataFrame
        ``sigma from, spearman with test score, 95% interval, minus speed, its 95% interval,
        on calibration, frames``, one row per method: the interval over block-bootstrap
        resamples of the test frames, the paired difference from the untrained speed
        baseline on the same resamples, and the same correlation on the calibration frames.
    """
    from egocp.study.methods import method_names

    methods = method_names(ranked=True, order="ranks") if methods is None else methods
    split, pred, k = cell
    here = ranks[(ranks["split"] == split) & (ranks["predictor"] == pred) & (ranks["k"] == int(k))]
    here = here.set_index("method")
    rows = []
    for m in [m for m in methods if m in here.index]:
        r = here.loc[m]
        rows.append({"sigma from": m, "spearman with test score": float(r.spearman),
                     "95% interval": _interval_text(r.spearman_lo, r.spearman_hi),
                     "minus speed": float(r.vs_baseline),
                     "its 95% interval": _interval_text(r.vs_baseline_lo, r.vs_baseline_hi),
                     "on calibration": float(r.spearman_cal), "frames": int(r.n)})
    return pd.DataFrame(rows)


def _interval_text(lo, hi, digits: int = 2) -> str:
    return "" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def rank_sentences(ranks: pd.DataFrame, cell: tuple, causal=None) -> list:
    """What the stored rank table says about the focus cell, each claim chosen by an interval:
    every learned causal sigma against the untrained speed baseline (paired difference on the
    same resamples), and the leakage ablation against the causal sigma that ranks the
    calibration frames best (chosen without test outcomes).

    Parameters
    ----------
    ranks : pandas.DataFrame
        The stored rank table (:func:`egocp.study.uncertainty.sigma_rank_table`).
    cell : tuple of (str, str, int)
    causal : sequence of str, optional
        The learned causal methods (default the registry's causal, learned, ranked ones).

    Returns
    -------
    list of str
        Markdown bullet lines (none where the cell has no speed row).
    """
    from egocp.study.findings import verdict
    from egocp.study.methods import method_names

    causal = method_names(causal=True, learned=True, ranked=True) if causal is None else causal
    split, pred, k = cell
    here = ranks[(ranks["split"] == split) & (ranks["predictor"] == pred) & (ranks["k"] == int(k))].set_index("method")
    if "speed" not in here.index:
        return []
    speed = here.loc["speed"]
    lines = []
    words = {"holds": "ranks them better than", "inverts": "ranks them worse than",
             "cannot tell": "cannot be told apart from"}
    parts = []
    for m in [m for m in causal if m in here.index]:
        r = here.loc[m]
        said = verdict(r.vs_baseline_lo, r.vs_baseline_hi, 0.0, holds_below=False)
        parts.append(f"{m} (rho {r.spearman:.2f}) {words[said]} it (difference {r.vs_baseline:+.2f}, 95% interval "
                     f"{_interval_text(r.vs_baseline_lo, r.vs_baseline_hi)})")
    inverted = [m for m in causal if m in here.index and "spearman_displacement" in here
                and here.loc[m].spearman_displacement < 0]
    if inverted:
        lines.append("- Why a learned sigma can rank below zero: on these test frames it falls as the camera moves "
                     "faster (rank correlation with the true displacement: " + ", ".join(
                         f"{m} {here.loc[m].spearman_displacement:.2f}" for m in inverted)
                     + "), where the score grows with it: the model extrapolates the source participant's relation "
                       "the wrong way to motion the source did not show.")
    lines.append(f"- Against one raw causal feature ({split}, {pred}, k={k}): the camera's speed over the last step "
                 f"ranks the test scores with rho = {speed.spearman:.2f} "
                 f"{_interval_text(speed.spearman_lo, speed.spearman_hi)}, untrained; " + "; ".join(parts) + ".")
    # the like-for-like ablation where it ran (the same model class on the leaky features)
    leak = next((m for m in ("leaky-loglinear", "leaky") if m in here.index), None)
    best = here.loc[leak].best_causal if leak else ""
    if isinstance(best, str) and best in here.index:
        r = here.loc[leak]
        said = verdict(r.vs_best_causal_lo, r.vs_best_causal_hi, 0.0, holds_below=False)
        verdict_text = {"holds": "ranks them better, as a model that sees the future must",
                        "inverts": "ranks them worse, so the ablation does not show what a leak buys here",
                        "cannot tell": "cannot be told apart from it, so the ablation does not show a leak here"}[said]
        lines.append(f"- The leakage ablation against the recommended causal sigma (picked on the calibration frames: {best}, "
                     f"rho {here.loc[best].spearman_cal:.2f} there): {leak} rho {r.spearman:.2f} vs "
                     f"{here.loc[best].spearman:.2f} on the test frames; it {verdict_text} (paired difference "
                     f"{r.vs_best_causal:+.2f}, 95% interval {_interval_text(r.vs_best_causal_lo, r.vs_best_causal_hi)}).")
    return lines



def rotation_extents(adaptive: pd.DataFrame) -> str:
    """The distinct rotation extents of the median regions (degrees, one decimal), e.g. ``"180"``."""
    return ", ".join(f"{d:g}" for d in sorted(adaptive.radius_deg_median.round(1).unique()))


def shift_markdown(shift: pd.DataFrame, halves: pd.DataFrame, splits, predictor: str, k: int, alpha: float,
                   unit: str) -> str:
    """The page's account of the two splits' asymmetry: one sentence per split from the
    shift table (:func:`egocp.study.findings.shift_sentence`) and, for each split, the
    methods whose coverage on the oracle calibration's second halves is below, not told apart
    from and above the oracle's (paired 95% intervals).

    Parameters
    ----------
    shift, halves : pandas.DataFrame
        ``results/adaptive_shift.csv`` and ``results/adaptive_second_halves.csv``.
    splits : iterable of str
    predictor : str
    k : int
    alpha : float
    unit : str
        The length unit of the camera steps.

    Returns
    -------
    str
        Markdown; a note where the tables are empty (a run before they existed).
    """
    from egocp.study.findings import shift_sentence, verdict

    if shift is None or shift.empty:
        return "*No shift table in this run's results (rerun `egocp reproduce`).*"
    lines = []
    for split in splits:
        text = shift_sentence(shift, split, predictor, k, alpha, unit)
        if not text:
            continue
        lines.append(f"- **{split}**: {text}")
        d = halves[(halves["split"] == split) & (halves["predictor"] == predictor) & (halves["k"] == int(k))
                   & (halves["method"] != "oracle-calibration")]
        if len(d):
            said = {v: [] for v in ("holds", "cannot tell", "inverts")}
            for r in d.itertuples():
                said[verdict(r.vs_reference_coverage_lo, r.vs_reference_coverage_hi, 0.0, holds_below=True)].append(
                    f"`{r.method}`")
            lines.append(f"  On the same second halves, below the oracle calibration: {', '.join(said['holds']) or 'none'}; "
                         f"not told apart from it: {', '.join(said['cannot tell']) or 'none'}; above it: "
                         f"{', '.join(said['inverts']) or 'none'}.")
    return "\n".join(lines)


def transfer_pivot(transfer: pd.DataFrame) -> pd.DataFrame | None:
    """The transfer checks per method, split and horizon: coverage, coverage in each
    calibration-edged displacement quartile (``q1`` slowest .. ``q4``), radius ratio to
    standard CP; the recommended causal method of each cell (the calibration-only rule, the
    headline's pick) is marked ``*`` after its name where the table says it. None where the
    run has none (no const-vel)."""
    if transfer is None or not len(transfer):
        return None
    values = [c for c in ("coverage", "q1", "q2", "q3", "q4", "radius_ratio") if c in transfer]
    pivot = transfer.pivot_table(index="method", columns=["split", "k"], values=values, sort=False).round(3)
    if "recommended" in transfer:
        picked = set(transfer.loc[transfer["method"] == transfer["recommended"], "method"])
        pivot.index = [f"{m} *" if m in picked else m for m in pivot.index]
    return pivot


def summary_lines(adaptive: pd.DataFrame, ranks: pd.DataFrame, online: OnlineStream, *, data_label: str,
                  source: str, splits: dict, backends: dict, horizons, skipped, backbone: str, backbone_note,
                  focus: tuple, unit: str, stream_participant: str, training: pd.DataFrame | None = None,
                  quality: pd.DataFrame | None = None, transfer: pd.DataFrame | None = None,
                  alpha: float = 0.1, rank_table: pd.DataFrame | None = None) -> list:
    """The bullet points of the page's summary; the sentences about the leak, the Bridge's ranking
    and the training are chosen from the numbers.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table`.
    ranks : pandas.DataFrame
        :func:`sigma_ranks` on the focus cell (at least the bridge, kinematic and leaky rows).
    rank_table : pandas.DataFrame, optional
        The stored rank table with its intervals: where given, the comparisons with the speed
        baseline and the leakage ablation are chosen from its paired intervals
        (:func:`rank_sentences`).
    online : OnlineStream
        The stream of :func:`egocp.study.streams.online_stream`.
    data_label, source : str
        The data (:func:`egocp.study.dataset.data_description`) and the source participant.
    splits : dict of str to (str, sequence of str)
        ``{split: (calibration participant, test participants)}``.
    backends : dict of str to str
        ``{predictor: backend}``.
    horizons : list of int
    skipped : sequence of str
        Predictors that could not be built.
    backbone : str
        The Stage 1 backbone (:func:`~egocp.study.pages.adaptive_notes.backbone_text`);
        ``backbone_note`` is truthy where DINOv2 was asked for but its weights were missing.
    focus : tuple of (str, str, int)
        The focus cell (:func:`focus_cell`): ranks were computed there, and the coverage lines
        quote its predictor.
    unit : str
        The length unit of the radii.
    stream_participant : str
    training : pandas.DataFrame, optional
        :func:`egocp.study.training_record.training_table` of the difficulty regressors; those
        whose early stopping never triggered (:func:`~egocp.study.pages.adaptive_notes.undertrained`)
        are named.
    quality, transfer : pandas.DataFrame, optional
        Stage 1 per backbone and the transfer checks: their sentences close the summary
        (:func:`egocp.study.backbone_quality.quality_sentence`,
        :func:`egocp.study.transfer.transfer_sentences` at ``alpha``); an empty table adds none.

    Returns
    -------
    list of str
        Markdown list items.
    """
    split_f, pred_f, k_f = focus
    lines = [f"- Data: {data_label}; source {source}; splits " + "; ".join(
        f"{s} (test {'+'.join(t)})" for s, (c, t) in splits.items()) + "; predictors "
        + ", ".join(f"{n} [{b}]" for n, b in backends.items()) + f"; horizons {horizons}."
        + (f" Skipped: {', '.join(skipped)}." if skipped else ""),
        f"- Stage 1 backbone: {backbone}" + (" (DINOv2 weights not available offline)." if backbone_note else ".")]
    mine = adaptive[adaptive.predictor == pred_f]
    for s in splits:
        for k in horizons:
            parts = []
            for m in SUMMARY_METHODS:
                r = mine[(mine.split == s) & (mine.k == k) & (mine.method == m)].iloc[0]
                parts.append(f"{m} {r.coverage:.3f}/{r.q4_own:.3f}/{r.q4_sigma:.3f} (r {r.radius_trans_median:.0f})")
            lines.append(f"- {s}, {pred_f}, k={k} (coverage/q4_own/q4_sigma, median radius {unit}): "
                         + "; ".join(parts))
    lines.append(f"- Online ({stream_participant}, {online.T} anchors): " + "; ".join(
        f"{m} {c.mean():.3f}" for m, c in online.covered.items()) + f"; ACI bound {online.bound:.4f}.")
    lines.append(f"- Rotation extents of the median regions: {rotation_extents(adaptive)} deg (the translation "
                 "term dominates the score).")
    rho = ranks.set_index("sigma from")["spearman with test score"]
    lines.append(f"- How well sigma ranks the test errors ({split_f}, {pred_f}, k={k_f}; Spearman): "
                 + ", ".join(f"{m} {v:.2f}" for m, v in rho.items()) + ".")
    if rank_table is not None:
        lines += rank_sentences(rank_table, focus)
    if rho["bridge"] < 0.3:
        lines.append(f"- The Bridge's sigma hardly ranks the test errors (rho = {rho['bridge']:.2f}): normalized CP "
                     "then moves coverage between sigma quartiles (the top quartile gains what the bottom one loses) "
                     "instead of repairing the frames that are actually hard.")
    late = list(undertrained(training)) if training is not None else []
    if late:
        lines.append("- Early stopping never triggered (validation loss still improving) for: "
                     f"{', '.join(late)} (see the training curves; `train_batch_size` sets the "
                     "mini-batch size).")
    if quality is not None and len(quality):
        from egocp.study.backbone_quality import quality_sentence

        lines.append(quality_sentence(quality))
    if transfer is not None and len(transfer):
        from egocp.study.transfer import transfer_sentences

        lines += transfer_sentences(transfer, alpha)
    return lines
