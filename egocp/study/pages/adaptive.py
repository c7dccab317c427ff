"""The figures of section 03 (adaptive CP): training curves, coverage and radius by sigma
quartile, the online stream, the uncertainty tube and Table 3 against the paper.

Each function takes the data it draws and returns the :class:`matplotlib.figure.Figure`
(made with :mod:`matplotlib.pyplot`, so that a notebook's inline backend shows it). Scores,
thresholds and radii are in the data's scene unit (named by the ``unit`` argument);
coverages are fractions in [0, 1]. The page's findings and sentences are in
:mod:`egocp.study.pages.adaptive_summary`, the stream and the tube they draw in
:mod:`egocp.study.streams` and :mod:`egocp.study.tube`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.patches import Circle

from egocp.conformal import quantile_bins

__all__ = ["METHOD_COLOURS", "ONLINE_COLOURS", "QUARTILE_LABELS", "method_label", "training_figure",
           "sigma_quartile_figure", "rank_figure", "shift_figure", "region_sizes_figure", "aci_stream_figure", "tube_figure",
           "reported_figure"]

#: Colour of each adaptive method (Table 3's rows).
METHOD_COLOURS = {"std-cp": "0.45", "speed": "tab:pink", "knn": "tab:gray", "loglinear": "darkgoldenrod",
                  "leaky-loglinear": "sienna", "conditional": "teal", "bridge": "tab:red", "kinematic": "tab:orange", "pooled": "tab:olive", "quantile": "gold",
                  "weighted": "tab:cyan",
                  "stage1": "tab:purple",
                  "mondrian": "tab:blue", "mondrian-displacement": "navy", "oracle": "tab:green", "oracle-calibration": "darkgreen",
                  "leaky": "tab:brown"}

#: Colours of the online stream's methods, in the order of :attr:`OnlineStream.covered
#: <egocp.study.streams.OnlineStream.covered>` (fixed split CP, fixed normalized CP, ACI,
#: ACI normalized, conformal PID).
ONLINE_COLOURS = ["0.45", "tab:red", "tab:blue", "tab:purple", "tab:olive"]

#: Tick labels of the four sigma quartiles.
QUARTILE_LABELS = ["Q1 (easy)", "Q2", "Q3", "Q4 (hard)"]


def method_label(method: str) -> str:
    """A method's legend entry: the oracle marked as an upper bound, the leaky row as an ablation,
    the untrained speed sigma as the baseline."""
    return method + {"oracle": " (upper bound)", "leaky": " (ablation)", "leaky-loglinear": " (ablation)",
                     "speed": " (baseline)", "oracle-calibration": " (reference)"}.get(method, "")


def training_figure(histories: dict, title: str):
    """Training and validation losses of the difficulty regressors, one panel each.

    Parameters
    ----------
    histories : dict of str to dict
        ``{panel title: history}``; a history holds ``train_loss`` and ``val_loss`` (sequences of
        length E, the loss of log scores per epoch: MSE, or the pinball loss of a quantile
        regressor) and ``best_epoch`` (0-based).
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        One log-scale panel per model: both losses against epoch, the best epoch marked.
    """
    n = len(histories)
    fig, axes = plt.subplots(1, n, figsize=(3.75 * n, 3.4), squeeze=False)
    axes = axes[0]
    for ax, (label, h) in zip(axes, histories.items()):
        ep = np.arange(1, len(h["train_loss"]) + 1)
        ax.plot(ep, h["train_loss"], "-", color="0.4", label="train (dropout on)")
        ax.plot(ep, h["val_loss"], "-", color="tab:red", label="validation (last 20%)")
        b = h["best_epoch"] + 1
        ax.axvline(b, color="k", ls="--", lw=0.8)
        ax.plot(b, h["val_loss"][b - 1], "k*", ms=10, label=f"best epoch {b}")
        ax.set_yscale("log")
        ax.set_xlabel("epoch")
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("loss of log score (MSE; pinball for quantile)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def sigma_quartile_figure(quart, methods, alpha: float, title: str):
    """Test coverage of every method in each quartile of the Bridge's sigma.

    Parameters
    ----------
    quart : pandas.DataFrame
        ``method, quartile`` (1-4), ``coverage``: :func:`egocp.study.quartiles.quartile_coverage`
        of the focus cell's regions by ``method``.
    methods : sequence of str
        The bars of each quartile, in order (colours from :data:`METHOD_COLOURS`).
    alpha : float
        Target miscoverage (the dashed line at 1 - alpha).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        One axes: a group of bars per quartile, the legend outside on the right.
    """
    fig, ax = plt.subplots(figsize=(11, 3.8))
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        d = quart[quart.method == m]
        ax.bar(d.quartile - 0.4 + (j + 0.5) * width, d.coverage, width, color=METHOD_COLOURS[m], alpha=0.85,
               label=method_label(m))
    ax.axhline(1 - alpha, color="k", ls="--", lw=1)
    ax.set_xticks([1, 2, 3, 4], QUARTILE_LABELS)
    ax.set_xlabel("quartile of the Bridge's sigma over the test frames")
    ax.set_ylabel("test coverage")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def rank_figure(ranks, learning, predictor: str = "const-vel", methods=None):
    """How well each sigma ranks the held-out scores, with intervals, and how many source rows
    the log-linear sigma needs.

    Parameters
    ----------
    ranks : pandas.DataFrame
        The stored rank table (:func:`egocp.study.uncertainty.sigma_rank_table`).
    learning : pandas.DataFrame
        The stored learning curve (:func:`egocp.study.learning_curve.learning_curve`); may be
        empty (one panel then).
    predictor : str
        Whose cells are shown.
    methods : sequence of str, optional
        Rows of the left panel, top to bottom (default every method the table ranks).

    Returns
    -------
    matplotlib.figure.Figure
        Left: Spearman's rho of each method (one marker per split and k, 95% block-bootstrap
        interval as a bar). Right: rho of the log-linear sigma against its training rows per
        split, the untrained speed sigma's interval as a band.
    """
    mine = ranks[ranks["predictor"] == predictor]
    methods = list(dict.fromkeys(mine["method"])) if methods is None else [m for m in methods if m in set(mine.method)]
    panels = 2 if learning is not None and len(learning) else 1
    fig, axes = plt.subplots(1, panels, figsize=(11, 0.32 * len(methods) + 1.6), squeeze=False)
    ax = axes[0, 0]
    cells = list(mine.groupby(["split", "k"], sort=True).groups)
    offsets = np.linspace(-0.3, 0.3, len(cells)) if len(cells) > 1 else [0.0]
    for (split, k), dy in zip(cells, offsets):
        d = mine[(mine.split == split) & (mine.k == k)].set_index("method").reindex(methods)
        y = np.arange(len(methods))[::-1] + dy
        ax.errorbar(d.spearman, y, xerr=[d.spearman - d.spearman_lo, d.spearman_hi - d.spearman], fmt="o", ms=3,
                    lw=0.8, capsize=0, label=f"{split}, k={k}")
    ax.set_yticks(np.arange(len(methods))[::-1], [method_label(m) for m in methods], fontsize=7)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("Spearman's rho of sigma with the held-out score (95% interval)")
    ax.set_title(f"{predictor}: every sigma, every split and horizon", fontsize=9)
    ax.legend(fontsize=6, loc="lower right")
    if panels == 2:
        ax = axes[0, 1]
        for split, g in learning.groupby("split", sort=True):
            ll, sp = g[g.model == "loglinear"], g[g.model == "speed"]
            line = ax.errorbar(ll.train_rows, ll.spearman, yerr=[ll.spearman - ll.spearman_lo,
                                                                 ll.spearman_hi - ll.spearman],
                               fmt="o-", ms=3, lw=1, capsize=2, label=f"log-linear, {split}")
            if len(sp):
                ax.axhspan(float(sp.spearman_lo.iloc[0]), float(sp.spearman_hi.iloc[0]), color=line[0].get_color(),
                           alpha=0.15, label=f"speed (no training), {split}")
        ax.set_xscale("log")
        ax.set_xlabel("source anchors the sigma is fitted on (first n in time order)")
        ax.set_ylabel("rho with the held-out score")
        ax.set_title(f"learning curve ({predictor}, k={int(learning.k.iloc[0])})", fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


def shift_figure(shift, halves, predictor: str, k: int, alpha: float, methods=None):
    """Why the calibration participant decides standard CP's coverage, and every method on the
    oracle calibration's second halves.

    Parameters
    ----------
    shift : pandas.DataFrame
        :func:`egocp.study.halves.shift_table`.
    halves : pandas.DataFrame
        :func:`egocp.study.halves.second_half_table`.
    predictor : str
    k : int
        The cell shown.
    alpha : float
    methods : sequence of str, optional
        Rows of the right panel (default every method of ``halves``).

    Returns
    -------
    matplotlib.figure.Figure
        Left: per split and test participant, standard CP's coverage (calibrated on the
        split's participant) and the oracle calibration's (its own first half), 95% intervals,
        each participant's own threshold over the calibration one as the x position. Right:
        each method's coverage minus the oracle calibration's on the same second halves, with
        the paired interval, per split.
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.2))
    cell = shift[(shift["predictor"] == predictor) & (shift["k"] == int(k))]
    for (split, d), marker in zip(cell.groupby("split", sort=True), "os^v"):
        cal = d[d["role"] == "calibration"]
        test = d[d["role"] == "test"]
        if cal.empty or test.empty:
            continue
        x = test["threshold"].to_numpy(float) / float(cal["threshold"].iloc[0])
        for col, colour, name in (("std_coverage", METHOD_COLOURS["std-cp"], "std-cp"),
                                  ("oracle_coverage", METHOD_COLOURS["oracle-calibration"], "oracle-calibration")):
            y = test[col].to_numpy(float)
            err = np.clip(np.vstack([y - test[f"{col}_lo"].to_numpy(float), test[f"{col}_hi"].to_numpy(float) - y]), 0, None)
            left.errorbar(x, y, yerr=err, fmt=marker, color=colour, capsize=2, ms=5,
                          label=f"{name}, {split}")
        for xi, yi, pid in zip(x, test["std_coverage"], test["participant"]):
            left.annotate(pid, (xi, yi), fontsize=7, xytext=(4, 2), textcoords="offset points")
    left.axhline(1 - alpha, color="k", ls="--", lw=0.8)
    left.axvline(1, color="k", lw=0.5)
    left.set_xlabel("test participant's own threshold / the calibration participant's")
    left.set_ylabel("coverage of the test participant (95% interval)")
    left.set_title(f"{predictor}, k = {k}: one threshold from another participant", fontsize=9)
    left.legend(fontsize=6)
    rows = halves[(halves["predictor"] == predictor) & (halves["k"] == int(k))]
    rows = rows[rows["method"] != "oracle-calibration"]
    methods = list(dict.fromkeys(rows["method"])) if methods is None else [m for m in methods if m in set(rows.method)]
    splits = sorted(set(rows["split"]))
    offsets = np.linspace(-0.2, 0.2, len(splits)) if len(splits) > 1 else [0.0]
    for split, dy in zip(splits, offsets):
        d = rows[rows["split"] == split].set_index("method").reindex(methods)
        y = np.arange(len(methods))[::-1] + dy
        v = d["vs_reference_coverage"]
        right.errorbar(v, y, xerr=np.clip([v - d["vs_reference_coverage_lo"], d["vs_reference_coverage_hi"] - v], 0, None),
                       fmt="o", ms=3, lw=0.8, label=split)
    right.set_yticks(np.arange(len(methods))[::-1], [method_label(m) for m in methods], fontsize=7)
    right.axvline(0, color="k", lw=0.6)
    right.set_xlabel("coverage minus the oracle calibration's, same second halves (95% interval)")
    right.set_title("every method against calibrating on the test participant's own past", fontsize=9)
    right.legend(fontsize=7)
    fig.tight_layout()
    return fig


def region_sizes_figure(sizes, regions, methods, cells, unit: str, predictor: str, focus: str, backbone: str):
    """Median translation radius per method: per (split, k) cell, and by sigma quartile on one cell.

    Parameters
    ----------
    sizes : pandas.DataFrame
        Rows of :func:`egocp.study.tables.adaptive.adaptive_table` for one predictor: ``split, k, method,
        radius_trans_median`` (scene units).
    regions : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_regions` of the focus cell: ``method, bridge_sigma,
        radius_trans`` (scene units), one row per (method, test frame).
    methods : sequence of str
        The methods drawn, in order; each must have a row per cell in ``sizes`` and rows in
        ``regions``.
    cells : sequence of (str, int)
        The (split, k) groups of the left panel, in order.
    unit : str
        The length unit, for the axis labels.
    predictor, focus, backbone : str
        For the titles: the predictor of ``sizes``, the focus cell (``"cal-P06, k = 10"``), the
        Stage 1 backbone.

    Returns
    -------
    matplotlib.figure.Figure
        Two log-scale axes: grouped bars (left), median radius against sigma quartile (right).
    """
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.0), gridspec_kw={"width_ratios": [1.5, 1]})
    ax = axes[0]
    cells = list(cells)
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        vals = [float(sizes[(sizes.split == s) & (sizes.k == k) & (sizes.method == m)].radius_trans_median.iloc[0])
                for s, k in cells]
        ax.bar(np.arange(len(cells)) - 0.4 + (j + 0.5) * width, vals, width, color=METHOD_COLOURS[m], alpha=0.85,
               label=m)
    ax.set_xticks(range(len(cells)), [f"{s}\nk={k}" for s, k in cells], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel(f"median translation radius [{unit}]")
    ax.set_title(f"{predictor}: median region radius per method", fontsize=9)
    ax.legend(fontsize=7, ncol=4)
    ax = axes[1]
    by_method = dict(tuple(regions.groupby("method")))
    for m in methods:
        r = by_method[m]
        bins = quantile_bins(r.bridge_sigma.to_numpy(), 4)
        trans = r.radius_trans.to_numpy()
        ax.plot(range(1, 5), [np.median(trans[bins == b]) for b in range(4)], "o-", color=METHOD_COLOURS[m], label=m)
    ax.set_yscale("log")
    ax.set_xticks([1, 2, 3, 4], QUARTILE_LABELS)
    ax.set_xlabel("quartile of the Bridge's sigma")
    ax.set_ylabel(f"median translation radius [{unit}]")
    ax.set_title(f"{focus}: radius by sigma quartile", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.suptitle(f"Region sizes (Stage 1 backbone: {backbone})", fontsize=10)
    fig.tight_layout()
    return fig


def aci_stream_figure(covered: dict, scores, fixed, aci, aci_normalized, videos, alpha: float, window: int,
                      unit: str, title: str, suptitle: str):
    """Rolling coverage (top) and radii (bottom) along one test stream.

    Parameters
    ----------
    covered : dict of str to array_like of bool, each shape (T,)
        Per frame, whether each method covered it (at most four methods; colours
        :data:`ONLINE_COLOURS` in order; the legend gives each long-run coverage).
    scores : array_like, shape (T,)
        The realised scores (scene units).
    fixed, aci, aci_normalized : array_like, shape (T,)
        The radii of fixed split CP, ACI and normalized ACI (score units; infinite radii are
        not drawn).
    videos : array_like of str, shape (T,)
        Video id of each frame (dotted lines where it changes).
    alpha : float
        Target miscoverage (the dashed line at 1 - alpha).
    window : int
        Frames of the rolling coverage.
    unit : str
        The length unit, for the axis label.
    title, suptitle : str
        The top axes' title and the figure's.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes sharing the frame index; the radii on a log scale.
    """
    from egocp.conformal.online import rolling_coverage

    videos = np.asarray(videos)
    T = len(videos)
    t = np.arange(T)
    boundaries = np.flatnonzero(videos[1:] != videos[:-1]) + 1
    fig, axes = plt.subplots(2, 1, figsize=(12, 6.2), sharex=True)
    ax = axes[0]
    for (m, c), col in zip(covered.items(), ONLINE_COLOURS):
        ax.plot(t, rolling_coverage(c, window), color=col, lw=1.2, label=f"{m}: {np.mean(c):.3f}")
    ax.axhline(1 - alpha, color="k", ls="--", lw=1)
    ax.set_ylabel(f"rolling coverage ({window} frames)")
    ax.legend(fontsize=7, loc="lower left", title="long-run coverage", title_fontsize=7)
    ax.set_title(title, fontsize=9)
    ax = axes[1]
    aci, aci_normalized = np.asarray(aci, float), np.asarray(aci_normalized, float)
    ax.plot(t, scores, ".", ms=2, color="0.6", label="realised score")
    ax.plot(t, fixed, color=ONLINE_COLOURS[0], lw=1.2, label="fixed split CP")
    ax.plot(t, np.where(np.isfinite(aci), aci, np.nan), color=ONLINE_COLOURS[2], lw=1.0, label="ACI")
    ax.plot(t, np.where(np.isfinite(aci_normalized), aci_normalized, np.nan), color=ONLINE_COLOURS[3], lw=0.7,
            alpha=0.8, label="ACI normalized (Bridge)")
    ax.set_yscale("log")
    ax.set_ylabel(f"radius / score [{unit}]")
    ax.set_xlabel("anchor index in the stream (time order; dotted lines: video boundaries)")
    ax.legend(fontsize=7, ncol=4, loc="upper left")
    for ax in axes:
        for b in boundaries:
            ax.axvline(b, color="k", ls=":", lw=0.7)
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout()
    return fig


def tube_figure(trajectory, pred, true, radius, covered, unit: str, unit_mm: float | None, heading: str,
                backbone: str, max_drawn: int = 70):
    """A video seen from above with the region of a subsample of its anchors.

    Parameters
    ----------
    trajectory : array_like, shape (N, 3)
        The video's true camera centres (scene units); x-y is drawn.
    pred, true : array_like, shape (M, 3)
        Predicted and true camera centres of frame i + k of each anchor (scene units).
    radius : array_like, shape (M,)
        Each anchor's translation radius (scene units): a circle around its prediction.
    covered : array_like of bool, shape (M,)
        Whether the true pose was inside (green) or not (red).
    unit : str
        The scene unit's name (for the title).
    unit_mm : float or None
        Millimetres per scene unit: the plot is then in metres; None (EPIC-Fields) draws
        scene units.
    heading : str
        Start of the title (video and setting); the title adds how many anchors are drawn,
        the backbone, the median radius and the coverage.
    backbone : str
        The Stage 1 backbone.
    max_drawn : int
        About how many anchors are drawn (every ``ceil(M / max_drawn)``-th).

    Returns
    -------
    matplotlib.figure.Figure
        One equal-aspect axes framed on the trajectory and predictions (not the largest circle).
    """
    radius, covered = np.asarray(radius, float), np.asarray(covered, bool)
    scale = unit_mm * 1e-3 if unit_mm is not None else 1.0   # scene units -> m on the synthetic data
    xy = np.asarray(trajectory, float)[:, :2] * scale
    pc, tc = np.asarray(pred, float)[:, :2] * scale, np.asarray(true, float)[:, :2] * scale
    step = max(1, int(np.ceil(len(radius) / max_drawn)))
    sel = np.arange(0, len(radius), step)
    fig, ax = plt.subplots(figsize=(8, 6.5))
    ax.plot(xy[:, 0], xy[:, 1], "-", color="0.3", lw=0.8, label="true trajectory")
    for ok, col, lab in [(True, "tab:green", "covered"), (False, "tab:red", "missed")]:
        s = sel[covered[sel] == ok]
        ax.add_collection(PatchCollection([Circle(pc[i], radius[i] * scale) for i in s], facecolor="none",
                                          edgecolor=col, alpha=0.55, lw=0.8))
        ax.plot(pc[s, 0], pc[s, 1], ".", color=col, ms=4, label=f"prediction, {lab} ({int((covered == ok).sum())} of "
                f"{len(covered)} anchors)")
    ax.plot(tc[sel, 0], tc[sel, 1], "x", color="k", ms=3, lw=0.5, label="true centre at i+k")
    # frame the trajectory, not the largest circle (a few hard frames get regions of metres)
    pad = max(0.3 if unit_mm is not None else 0.0, 2 * float(np.median(radius)) * scale)
    ax.set_xlim(min(xy[:, 0].min(), pc[:, 0].min()) - pad, max(xy[:, 0].max(), pc[:, 0].max()) + pad)
    ax.set_ylim(min(xy[:, 1].min(), pc[:, 1].min()) - pad, max(xy[:, 1].max(), pc[:, 1].max()) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]" if unit_mm is not None else "x")
    ax.set_ylabel("y [m]" if unit_mm is not None else "y")
    ax.legend(fontsize=7, loc="best")
    median = np.median(radius)
    ax.set_title(f"{heading}, 1 anchor in {step} drawn\nStage 1 backbone: {backbone}; median radius "
                 f"{median:.0f} {unit}" + (f" ({median * unit_mm:.0f} mm)" if unit_mm is not None else "")
                 + f", coverage {covered.mean():.3f}", fontsize=9)
    fig.tight_layout()
    return fig


def reported_figure(compare, alpha: float, title: str):
    """Table 3 as the paper reports it (grey) against this run (the method's colour).

    Parameters
    ----------
    compare : pandas.DataFrame
        :func:`egocp.study.reported.reported_comparison`: ``split, method, k`` and
        ``paper_coverage, here_coverage, paper_q4_own, here_q4_own``.
    alpha : float
        Target miscoverage (the dashed line at 1 - alpha).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (overall coverage, Q4 by own score), a group of bar pairs per (split, method).
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    first_split = compare.split.iloc[0]
    for ax, (metric, label) in zip(axes, [("coverage", "overall coverage"), ("q4_own", "Q4 by own score")]):
        labels = []
        for j, (key, d) in enumerate(compare.groupby(["split", "method"], sort=False)):
            x = np.arange(len(d)) + j * (len(d) + 1)
            ax.bar(x - 0.2, d[f"paper_{metric}"], 0.4, color="0.6", label="paper (EPIC-Fields)" if j == 0 else None)
            ax.bar(x + 0.2, d[f"here_{metric}"], 0.4, color=METHOD_COLOURS.get(key[1], "C0"),
                   label=f"here, {key[1]}" if key[0] == first_split else None)
            labels += [(xx, f"{key[0]}\n{key[1]}\nk={k}") for xx, k in zip(x, d.k)]
        ax.axhline(1 - alpha, color="k", ls="--", lw=1)
        ax.set_xticks([a for a, _ in labels], [b for _, b in labels], fontsize=6)
        ax.set_title(label, fontsize=9)
        ax.set_ylim(0, 1.05)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
