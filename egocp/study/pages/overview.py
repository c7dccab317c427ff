"""Figures and tables of the index page (the run: what was computed and how it compares); its
text (the landing-page summary, the headline sentence, the page links and the paper's macros) is
:mod:`egocp.study.pages.overview_text`.

Every function takes what it shows (the run's manifest, result tables, paths) and returns a
:class:`matplotlib.figure.Figure` or a :class:`pandas.DataFrame` (:func:`minutes` and
:func:`mean_of`: the duration and the mean shown); none of them writes, saves or shows
anything (the notebook does). The inputs:

============  ======================================================================  ==================================
name          what                                                                    made by
============  ======================================================================  ==================================
``run``       dict: ``results/run.json`` (profile, data, predictors, stages, ...)     ``egocp reproduce``
``gap``       (participant, predictor, k): ``coverage, q4_own, q4_identity, ...``     ``results/gap.csv``
``geo``       (predictor, k, score): ``coverage, q4_own, overlap_with_geodesic ...``  ``results/geo_vs_euclidean.csv``
``compare``   reported value: ``table, metric, predictor, here_score, paper, here``   ``reported_vs_reproduced``
``by_table``  (table, metric, here_score): ``cells, computed, paper_mean, ...``       :func:`compare_summary`
``headline``  (split, k, method, quartile): ``coverage, overall, radius, ...``         ``results/adaptive_headline.csv``
============  ======================================================================  ==================================

A result table that a run did not write is passed as ``None``. Units: coverages are fractions
in [0, 1]; times in seconds (shown by :func:`minutes`); frame counts in registered frames.
``labels`` (``{predictor: label}``) names the predictors; ``None`` means
:data:`egocp.study.labels.PREDICTOR_LABELS` (a name without a label is shown as it is).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from egocp.study.labels import PREDICTOR_LABELS

__all__ = ["minutes", "mean_of", "read_result", "what_ran_table", "predictors_table", "versions_table",
           "pages_table", "compare_summary", "reported_figure", "headline_figure", "headline_frame", "HEADLINE_STYLES"]

#: Marker of each predictor in :func:`reported_figure`.
MARKERS = {"const-vel": "o", "lightglue": "s", "monodepth2": "^", "sift": "D"}


def _label(labels: Mapping | None, name: str) -> str:
    return (PREDICTOR_LABELS if labels is None else labels).get(name, name)


def minutes(seconds: float) -> str:
    """A duration as ``"<m.m> min"`` from 90 s on, else ``"<s> s"``.

    Parameters
    ----------
    seconds : float

    Returns
    -------
    str
    """
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"


def mean_of(df: pd.DataFrame | None, col: str, **where) -> float:
    """Mean of ``df[col]`` over the rows where every ``column == value`` of ``where`` holds.

    Parameters
    ----------
    df : pandas.DataFrame or None
    col : str
    **where
        ``column=value`` conditions, all of which a row must meet.

    Returns
    -------
    float
        NaN where ``df`` is None, has no ``col`` or no row meets ``where``.
    """
    if df is None or col not in df:
        return float("nan")
    m = np.ones(len(df), bool)
    for key, value in where.items():
        m &= (df[key] == value).to_numpy()
    return float(df.loc[m, col].mean()) if m.any() else float("nan")


def read_result(path) -> pd.DataFrame | None:
    """A result CSV, or None where the run did not write it.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    pandas.DataFrame or None
    """
    path = Path(path)
    return pd.read_csv(path) if path.is_file() else None


def _stage_times(stages: Mapping) -> str:
    return ", ".join(f"{k} {minutes(v)}" for k, v in stages.items())


def _lightglue(lg: Mapping | None) -> str:
    if lg is None:
        return "not needed"
    if lg.get("available"):
        return "present" + (", installed by this run" if lg.get("installed_now") else "")
    return f"absent: {lg.get('reason')}"


def what_ran_table(run: Mapping) -> pd.DataFrame:
    """What ran: profile, data, participants, horizons, backbone, device and wall times.

    Parameters
    ----------
    run : dict
        The manifest. ``data.participants`` is ``{participant: registered frames}``;
        ``stages`` is ``{stage: seconds}``; ``runs`` (optional) lists the runs whose results
        this one reused, each with ``started``, ``wall_seconds`` and ``stages``.

    Returns
    -------
    pandas.DataFrame
        Index ``item``, one column ``value`` (text); a row "wall time, all runs" (stage times
        summed over the runs) where there was more than one run.
    """
    d, bb = run["data"], run.get("backbone", {})
    frames = d["participants"]
    rows = [
        ("profile", f"{run['profile']}: {run.get('profile_budget', '')}"),
        ("data", f"{d['kind']} ({d['root']})" + (" - synthetic kitchens, not EPIC-Fields"
                                                  if d["kind"] == "synthetic" else "")),
        ("participants", f"{len(frames)}: " + ", ".join(frames)),
        ("registered frames", f"{sum(frames.values())} in {d['videos']} videos "
                              f"({min(frames.values())}-{max(frames.values())} per participant)"),
        ("horizons k", ", ".join(map(str, run["horizons"]))),
        ("alpha", f"{run['alpha']:g} (target coverage {1 - run['alpha']:.2f})"),
        ("Stage-1 backbone", f"{bb.get('backbone')} ({bb.get('note')})"),
        ("LightGlue weights", _lightglue(run.get("lightglue_weights"))),
        ("device", run["versions"].get("device")),
        ("scheduler", run.get("scheduler") or "local processes"),
        ("wall time, this run", minutes(run["wall_seconds"]) + " (" + _stage_times(run["stages"]) + ")"),
    ]
    history = run.get("runs", [])
    if len(history) > 1:   # earlier runs computed what this one reused (cached predictions, unchanged pages)
        total = {}
        for r in history:
            for key, value in r["stages"].items():
                total[key] = total.get(key, 0.0) + value
        rows.append(("wall time, all runs", f"{minutes(sum(r['wall_seconds'] for r in history))} over "
                     f"{len(history)} runs since {history[0]['started']} (" + _stage_times(total) + ")"))
    return pd.DataFrame(rows, columns=["item", "value"]).set_index("item")


def predictors_table(run: Mapping, labels: Mapping | None = None) -> pd.DataFrame:
    """Each predictor of the run: backend, anchors, predictions, fallback share, time, error.

    Parameters
    ----------
    run : dict
        The manifest: ``predictors`` is ``{name: {backend, config, predictions, fallback,
        seconds, error}}`` (a predictor that could not be built has ``error``).
    labels : dict, optional
        See the module docstring.

    Returns
    -------
    pandas.DataFrame
        One row per predictor, in the order they ran: ``predictor, backend, anchors,
        predictions, fallback`` (percent, text), ``time`` (text), ``skipped because``.
    """
    rows = []
    for name, p in run["predictors"].items():
        stride = (p.get("config") or {}).get("anchor_stride", 1)
        rows.append({"predictor": _label(labels, name), "backend": p.get("backend", "-"),
                     "anchors": "every frame" if stride == 1 else f"every {stride}th frame",
                     "predictions": p.get("predictions", 0),
                     "fallback": f"{p['fallback']:.1%}" if "fallback" in p else "-",
                     "time": minutes(p["seconds"]), "skipped because": p.get("error", "")})
    return pd.DataFrame(rows)


def versions_table(run: Mapping) -> pd.DataFrame:
    """The software versions (and device) of the run.

    Parameters
    ----------
    run : dict
        The manifest: ``versions`` is ``{package: version}``.

    Returns
    -------
    pandas.DataFrame
        Index: package; one column ``version``.
    """
    return pd.Series(run["versions"], name="version").to_frame()


def pages_table(run: Mapping) -> pd.DataFrame:
    """The executed pages of the run and how each came about.

    Parameters
    ----------
    run : dict
        The manifest: ``notebooks``, each with ``name, output, reused, error, seconds``.

    Returns
    -------
    pandas.DataFrame
        ``page, file, executed`` (its time, "reused from an earlier run" or "FAILED").
    """
    rows = []
    for r in run.get("notebooks", []):
        state = "reused from an earlier run" if r["reused"] else ("FAILED" if r["error"] else minutes(r["seconds"]))
        rows.append({"page": r["name"], "file": r["output"], "executed": state})
    return pd.DataFrame(rows)


def compare_summary(compare: pd.DataFrame) -> pd.DataFrame:
    """Reported vs reproduced, one row per (table, metric, score of ours).

    Parameters
    ----------
    compare : pandas.DataFrame
        :func:`egocp.study.reported.reported_vs_reproduced`.

    Returns
    -------
    pandas.DataFrame
        ``table, metric, here_score, cells, computed`` (cells with a value here),
        ``paper_mean, here_mean, mean_abs_difference``; scores in the order geodesic, vector,
        chordal.
    """
    ordered = compare.assign(here_score=pd.Categorical(compare.here_score, ["geodesic", "vector", "chordal"]))
    return (ordered.groupby(["table", "metric", "here_score"], sort=True, observed=True)
            .agg(cells=("paper", "size"), computed=("here", lambda v: int(v.notna().sum())),
                 paper_mean=("paper", "mean"), here_mean=("here", "mean"),
                 mean_abs_difference=("difference", lambda v: float(v.abs().mean())))
            .reset_index())


def reported_figure(compare: pd.DataFrame, data_kind: str, profile: str, labels: Mapping | None = None) -> Figure:
    """Each reported value of the paper (x) against this run's value of the same cell (y).

    Parameters
    ----------
    compare : pandas.DataFrame
        :func:`egocp.study.reported.reported_vs_reproduced`: ``table, predictor, here_score, paper, here``.
    data_kind : str
        The run's data (``"synthetic"`` or ``"epic-fields"``), for the y label.
    profile : str
        The run's profile, for the y label.
    labels : dict, optional
        See the module docstring.

    Returns
    -------
    matplotlib.figure.Figure
        Three axes (shared x and y, [0, 1.02]), one per table, each titled ``"Table <t>"``
        with one scatter per (predictor, score) (legend: the predictor's label, and the score
        where it is not geodesic) and the diagonal.
    """
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharex=True, sharey=True)
    for ax, (t, d) in zip(axes, compare.groupby("table")):
        for (pred, score), dd in d.groupby(["predictor", "here_score"]):
            ax.scatter(dd.paper, dd.here, s=18, alpha=0.75, marker=MARKERS.get(pred, "o"),
                       label=_label(labels, pred) + ("" if score == "geodesic" else f" ({score})"))
        ax.plot([0, 1], [0, 1], "k--", lw=0.8)
        ax.set_title(f"Table {t}", fontsize=10)
        ax.set_xlabel("paper (EPIC-Fields)")
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel(f"this run ({data_kind}, profile {profile})")
    axes[0].set_xlim(0, 1.02)
    axes[0].set_ylim(0, 1.02)
    fig.tight_layout()
    return fig


#: Colour, marker and x offset of each headline role (:data:`egocp.study.headline.ROLES`).
HEADLINE_STYLES = {"one threshold": ("0.35", "o", -0.15), "recommended causal sigma": ("tab:red", "s", 0.0),
                   "Mondrian on displacement": ("tab:blue", "^", 0.15)}


def headline_frame(headline: pd.DataFrame) -> pd.DataFrame:
    """The headline as one row per (split, k, method): every quartile, overall and the radius.

    Parameters
    ----------
    headline : pandas.DataFrame
        :func:`egocp.study.headline.headline_table` (``results/adaptive_headline.csv``).

    Returns
    -------
    pandas.DataFrame
        Columns ``split, calibration, k, role, method``, ``Q1``..``Q4`` and ``all`` (coverage with its 95%
        interval, ``"0.863 [0.782, 0.944]"``; ``--`` where a quartile holds no test frame),
        ``radius`` (mean region radius, score units), ``radius_deg`` (its rotation bound,
        degrees; 180: none) and ``radius_trans`` (its translation bound, scene units), in the
        table's order.
    """
    def cov(c, lo, hi):
        return "--" if not np.isfinite(c) else f"{c:.3f} [{lo:.3f}, {hi:.3f}]"

    rows = []
    h = _with_calibration(headline)
    for (split, calibration, k, method), d in h.groupby(["split", "calibration", "k", "method"], sort=False):
        first = d.iloc[0]
        row = {"split": split, "calibration": calibration, "k": int(k), "role": first["role"], "method": method}
        for r in d.sort_values("quartile").itertuples():
            row[f"Q{int(r.quartile)}"] = cov(r.coverage, r.coverage_lo, r.coverage_hi)
        row["all"] = cov(first["overall"], first["overall_lo"], first["overall_hi"])
        row.update(radius=float(first["overall_radius"]), radius_deg=float(first["overall_radius_deg"]),
                   radius_trans=float(first["overall_radius_trans"]))
        rows.append(row)
    return pd.DataFrame(rows, columns=["split", "calibration", "k", "role", "method", "Q1", "Q2", "Q3", "Q4", "all",
                                       "radius", "radius_deg", "radius_trans"])


def _with_calibration(headline: pd.DataFrame) -> pd.DataFrame:
    """The headline with its ``calibration`` column (tables written before it: across participants)."""
    return headline if "calibration" in headline else headline.assign(calibration="across participants")


def headline_figure(headline: pd.DataFrame, alpha: float, title: str) -> Figure:
    """Coverage by calibration-edged displacement quartile and overall: standard CP, the
    recommended causal sigma and Mondrian CP on displacement, one panel per (k, split), with
    95% intervals.

    Parameters
    ----------
    headline : pandas.DataFrame
        :func:`egocp.study.headline.headline_table` (``results/adaptive_headline.csv``).
    alpha : float
        The target ``1 - alpha`` is drawn as a line.
    title : str
        The figure's title (the data and the predictor).

    Returns
    -------
    matplotlib.figure.Figure
        One row of axes per horizon, one column per split and calibration (across or within
        participants): x the quartile of the true camera
        step (edges from the calibration frames) and ``all`` (every test frame), y coverage,
        error bars the intervals; each legend entry names the method and its mean radius.
    """
    headline = _with_calibration(headline)
    ks = sorted(int(k) for k in headline["k"].unique())
    columns = list(dict.fromkeys(zip(headline["split"], headline["calibration"])))
    nr, nc = max(1, len(ks)), max(1, len(columns))
    fig, axes = plt.subplots(nr, nc, figsize=(4.6 * nc, 3.0 * nr + 0.6), sharey=True, squeeze=False)
    for i, k in enumerate(ks):
        for j, (split, calibration) in enumerate(columns):
            ax = axes[i][j]
            cell = headline[(headline["k"] == k) & (headline["split"] == split)
                            & (headline["calibration"] == calibration)]
            for (role, method), d in cell.groupby(["role", "method"], sort=False):
                colour, marker, dx = HEADLINE_STYLES.get(role, ("tab:green", "D", 0.0))
                d = d.sort_values("quartile")
                x = np.r_[d["quartile"].to_numpy(float), 5.0] + dx
                y = np.r_[d["coverage"].to_numpy(float), d["overall"].iloc[0]]
                lo = np.r_[d["coverage_lo"].to_numpy(float), d["overall_lo"].iloc[0]]
                hi = np.r_[d["coverage_hi"].to_numpy(float), d["overall_hi"].iloc[0]]
                err = np.clip(np.vstack([y - lo, hi - y]), 0, None)
                ax.errorbar(x, y, yerr=np.nan_to_num(err), color=colour, marker=marker, capsize=3, lw=1.0,
                            ls="none", label=f"{method} (radius {d['overall_radius'].iloc[0]:.3g})")
            ax.axhline(1 - alpha, color="k", ls="--", lw=0.8)
            ax.axvline(4.5, color="0.8", lw=0.8)
            ax.set_xticks([1, 2, 3, 4, 5], ["Q1 (slow)", "Q2", "Q3", "Q4 (fast)", "all"])
            ax.set_title(f"{split}, k = {k}, {calibration}", fontsize=9)
            ax.legend(fontsize=7, loc="lower left")
            if j == 0:
                ax.set_ylabel("test coverage (95% interval)")
    for ax in axes[-1]:
        ax.set_xlabel("quartile of the camera step (calibration edges)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
