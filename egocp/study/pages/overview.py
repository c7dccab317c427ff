"""Figure, tables and text of the index page (the run: what was computed and how it compares).

Every function takes what it shows (the run's manifest, result tables, paths) and returns a
:class:`matplotlib.figure.Figure`, a :class:`pandas.DataFrame`, a dict or the text it builds;
none of them writes, saves or shows anything (the notebook does). The inputs:

============  ======================================================================  ==================================
name          what                                                                    made by
============  ======================================================================  ==================================
``run``       dict: ``results/run.json`` (profile, data, predictors, stages, ...)     ``egocp reproduce``
``gap``       (participant, predictor, k): ``coverage, q4_own, q4_identity, ...``     ``results/gap.csv``
``geo``       (predictor, k, score): ``coverage, q4_own, overlap_with_geodesic ...``  ``results/geo_vs_euclidean.csv``
``compare``   reported value: ``table, metric, predictor, here_score, paper, here``   ``report.reported_vs_reproduced``
``by_table``  (table, metric, here_score): ``cells, computed, paper_mean, ...``       :func:`compare_summary`
``headline``  (split, k, method, quartile): ``coverage, coverage_lo, coverage_hi``    ``results/adaptive_headline.csv``
============  ======================================================================  ==================================

A result table that a run did not write is passed as ``None``. Units: coverages are fractions
in [0, 1]; times in seconds (shown by :func:`minutes`); frame counts in registered frames.
``labels`` (``{predictor: label}``) names the predictors; ``None`` means
:data:`egocp.study.labels.PREDICTOR_LABELS` (a name without a label is shown as it is).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from egocp.study.labels import PREDICTOR_LABELS

__all__ = ["PAGE_TITLES", "SUMMARY_PAGES", "minutes", "mean_of", "read_result", "run_warnings", "what_ran_table",
           "predictors_table", "versions_table", "page_links", "pages_table", "compare_summary",
           "reported_figure", "identity_check", "paper_numbers", "page_link", "pages_sentence", "pct",
           "summary_markdown", "headline_figure", "headline_markdown"]

#: Link text of each section page (by notebook stem); a participant page of 01 is named after its id.
PAGE_TITLES = {"00_data": "00 · The data", "01_gap": "01 · The conditional coverage gap",
               "02_geo_vs_euclidean": "02 · Geodesic vs Euclidean scores", "03_adaptive": "03 · Adaptive CP"}

#: The pages the landing-page summary links to: (link text, executed notebook), in order.
SUMMARY_PAGES = (("the run", "index.ipynb"), ("data", "00_data.ipynb"), ("coverage gap", "01_gap.ipynb"),
                 ("geodesic vs Euclidean", "02_geo_vs_euclidean.ipynb"), ("adaptive CP", "03_adaptive.ipynb"))

#: Marker of each predictor in :func:`reported_figure`.
MARKERS = {"const-vel": "o", "lightglue": "s", "monodepth2": "^", "sift": "D"}

_SUMMARY_ROWS = {1: "Table 1, Q4 coverage (within)", 2: "Table 2, Q4 coverage (cross)", 3: "Table 3"}

_BACKBONES = {"image-stats": "handcrafted image statistics (image-stats; DINOv2 weights were not available)",
              "disk": "DISK descriptors pooled over the frame (the LightGlue checkpoint; DINOv2 weights were not "
                      "available)",
              "dinov2-vits14": "DINOv2 ViT-S/14"}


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


def run_warnings(run: Mapping) -> list[str]:
    """What may be stale in this run: the notebooks that failed and the sections skipped.

    A section that failed or was skipped leaves the CSVs of an earlier run in place; the page
    says so wherever its numbers appear.

    Parameters
    ----------
    run : dict
        The manifest: ``notebooks`` (each with ``name``, ``error``), ``skipped_sections``
        (``{section: why}``).

    Returns
    -------
    list of str
        One sentence per failed notebook, then one per skipped section.
    """
    failed = [r["name"] for r in run.get("notebooks", []) if r.get("error")]
    skipped = run.get("skipped_sections", {})
    return ([f"notebook {n} FAILED in this run: numbers from its section may be stale" for n in failed]
            + [f"section {n} skipped: {why}" for n, why in skipped.items()])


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


def _page_title(output: str) -> str:
    stem = Path(output).stem
    return PAGE_TITLES.get(stem, f"01 · participant {stem}" if "gap" in Path(output).parts else stem)


def page_links(run: Mapping, site_root, pages) -> str:
    """Markdown links to the executed pages of the run, relative to ``pages``, joined by " · ".

    Parameters
    ----------
    run : dict
        The manifest: ``notebooks``, each with ``output`` (the page's path relative to
        ``site_root``).
    site_root : str or Path
        The project folder (where ``_quarto.yml`` lives).
    pages : str or Path
        The folder of the executed notebooks (this page's folder).

    Returns
    -------
    str
    """
    links = []
    for r in run.get("notebooks", []):
        rel = os.path.relpath(Path(site_root) / r["output"], pages)
        links.append(f"[{_page_title(r['output'])}]({rel})")
    return " · ".join(links)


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
        :func:`egocp.study.report.writers.reported_vs_reproduced`.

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
        :func:`egocp.study.report.writers.reported_vs_reproduced`: ``table, predictor, here_score, paper, here``.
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


def identity_check(gap: pd.DataFrame | None) -> str:
    """Section 01's identity, Q4 = (c - 0.75)/0.25, over the run's within-participant evaluations.

    Parameters
    ----------
    gap : pandas.DataFrame or None
        ``results/gap.csv``: ``q4_own, q4_identity, coverage``.

    Returns
    -------
    str
        The largest deviation and the mean coverage, or that section 01 did not run.
    """
    if gap is None:
        return "results/gap.csv is missing: section 01 did not run"
    dev = (gap.q4_own - gap.q4_identity).abs()
    return (f"Table 1 here: {len(gap)} evaluations; max |Q4 - (c - 0.75)/0.25| = {dev.max():.4f} "
            f"(quartile rounding only); mean coverage {gap.coverage.mean():.3f}")


def paper_numbers(run: Mapping, gap: pd.DataFrame | None, geo: pd.DataFrame | None,
                  labels: Mapping | None = None) -> dict:
    """The numbers ``paper/main.tex`` quotes in its prose, as LaTeX macros.

    Parameters
    ----------
    run : dict
        The manifest: ``profile, started, alpha, data`` (``kind``, ``participants``:
        ``{participant: registered frames}``), ``predictors``, ``backbone``.
    gap : pandas.DataFrame or None
        ``results/gap.csv``; None leaves its macros 0 or NaN.
    geo : pandas.DataFrame or None
        ``results/geo_vs_euclidean.csv``; None leaves its macros NaN.
    labels : dict, optional
        See the module docstring.

    Returns
    -------
    dict of str to object
        ``{macro name: value}`` in the order of ``paper/tables/numbers.tex``, for
        :func:`egocp.study.report.writers.latex_macros` (floats: coverages and overlaps in [0, 1], NaN where
        not computed; ints: counts of participants, frames, evaluations and median test frames).
    """
    frames = run["data"]["participants"]
    backends = ", ".join(f"{_label(labels, n)} ({p['backend']})" for n, p in run["predictors"].items()
                         if "backend" in p)
    skipped = [_label(labels, n) for n, p in run["predictors"].items() if "error" in p]
    backbone = run.get("backbone", {}).get("backbone")
    dev = None if gap is None else (gap.q4_own - gap.q4_identity)
    no_lightglue = gap is None or not (gap.predictor == "lightglue").any()
    return {
        "EgoProfile": run["profile"],
        "EgoRunDate": run["started"][:10],
        "EgoAlpha": f"{run['alpha']:g}",
        "EgoDataText": ("the synthetic egocentric kitchens shipped with egocp (not EPIC-Fields)"
                        if run["data"]["kind"] == "synthetic" else "EPIC-Fields camera trajectories"),
        "EgoParticipants": len(frames),
        "EgoFrames": sum(frames.values()),
        "EgoBackends": backends + (f"; skipped: {', '.join(skipped)}" if skipped else ""),
        "EgoBackbone": _BACKBONES.get(backbone, str(backbone)),
        "EgoGapEvaluations": 0 if gap is None else len(gap),
        "EgoGapCoverage": mean_of(gap, "coverage"),
        "EgoGapQFour": mean_of(gap, "q4_own"),
        "EgoGapQFourDisplacement": mean_of(gap, "q4_displacement"),
        "EgoIdentityMaxDev": float("nan") if gap is None else float(dev.abs().max()),
        "EgoIdentityMaxDevConstVel": float("nan") if gap is None else
        float(dev[gap.predictor == "const-vel"].abs().max()),
        "EgoConstVelTestFrames": 0 if gap is None else int(gap[gap.predictor == "const-vel"].n_test.median()),
        "EgoLightGlueTestFrames": "n/a (LightGlue did not run)" if no_lightglue
        else int(gap[gap.predictor == "lightglue"].n_test.median()),
        "EgoOverlapVector": mean_of(geo, "overlap_with_geodesic", score="vector"),
        "EgoOverlapChordal": mean_of(geo, "overlap_with_geodesic", score="chordal"),
    }


def page_link(name: str, pages, base) -> str:
    """The link to an executed page from ``base``, with ``/`` separators.

    Parameters
    ----------
    name : str
        The page's file in ``pages``, e.g. ``"01_gap.ipynb"``.
    pages : str or Path
        The folder of the executed notebooks.
    base : str or Path
        Where the link is read from: the project root for the landing page, ``pages`` for
        this page.

    Returns
    -------
    str
    """
    return os.path.relpath(Path(pages) / name, base).replace(os.sep, "/")


def pages_sentence(pages, base) -> str:
    """``"Pages: [the run](...), [data](...), ..."``: links to :data:`SUMMARY_PAGES` from ``base``.

    Parameters
    ----------
    pages, base : str or Path
        See :func:`page_link`.

    Returns
    -------
    str
    """
    return "Pages: " + ", ".join(f"[{text}]({page_link(name, pages, base)})" for text, name in SUMMARY_PAGES) + "."


def pct(v: float | None) -> str:
    """A fraction with three decimals; ``"n/a"`` for None or a non-finite value.

    Parameters
    ----------
    v : float or None

    Returns
    -------
    str
    """
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3f}"


def _summary_row(r) -> str:
    table = int(r.table)
    extra = "" if table != 2 else (", geodesic" if r.here_score == "geodesic" else f", Euclidean = {r.here_score}")
    metric = "" if table != 3 else (", coverage" if r.metric == "overall_coverage" else ", Q4")
    return f"| {_SUMMARY_ROWS[table]}{metric}{extra} | {r.computed}/{r.cells} | {pct(r.paper_mean)} | {pct(r.here_mean)} |"


#: What each verdict of :func:`egocp.study.report.paper_text.finding_sentences` is about.
FINDING_TITLES = {"EgoGapVerdict": "Table 1, the coverage gap of one threshold",
                  "EgoGeoVerdict": "Table 2, geodesic against Euclidean scores",
                  "EgoAdaptiveVerdict": "Table 3, adaptive CP against standard CP",
                  "EgoShiftSentence": "Why the calibration participant decides standard CP's coverage",
                  "EgoRealRanks": "Real trajectories, the learned sigma against the speed baseline"}


def _finding_lines(findings: Mapping | None) -> list:
    shown = [(FINDING_TITLES.get(k, k), v) for k, v in (findings or {}).items() if v and v != "n/a"]
    if not shown:
        return []
    return (["**Which findings hold on this run** (each cell judged by its 95% block-bootstrap interval):", ""]
            + [f"- {title}: {text[0].upper() + text[1:].rstrip('.')}." for title, text in shown] + [""])


def summary_markdown(run: Mapping, by_table: pd.DataFrame, warnings: Sequence[str], pages, base,
                     labels: Mapping | None = None, findings: Mapping | None = None) -> str:
    """The landing page's summary: the run in a sentence, reported vs reproduced, warnings, pages.

    Parameters
    ----------
    run : dict
        The manifest.
    by_table : pandas.DataFrame
        :func:`compare_summary`.
    warnings : sequence of str
        :func:`run_warnings`; each becomes a bold "Warning:" line.
    pages, base : str or Path
        See :func:`page_link`: the links of the last line start from ``base``.
    labels : dict, optional
        See the module docstring.
    findings : dict, optional
        :func:`egocp.study.report.paper_text.finding_sentences`: the verdicts counted from the
        cells' intervals, listed under the run's sentence (``"n/a"`` ones are left out).

    Returns
    -------
    str
        Markdown lines joined by newlines, without a trailing newline.
    """
    frames, history = run["data"]["participants"], run.get("runs", [])
    bb = run.get("backbone", {})
    lines = [
        f"**Last run:** profile `{run['profile']}` on the {run['data']['kind']} data "
        f"({len(frames)} participants, {sum(frames.values())} registered frames), "
        f"{minutes(run['wall_seconds'])} on {run['versions'].get('device')}"
        + (f" (all runs since {history[0]['started']}: {minutes(sum(r['wall_seconds'] for r in history))})"
           if len(history) > 1 else "") + "; Stage-1 backbone "
        f"`{bb.get('backbone')}`; predictors " + ", ".join(
            f"{_label(labels, n)} ({p.get('backend', 'skipped')})" for n, p in run["predictors"].items()) + ".",
        "",
        *_finding_lines(findings),
        "| | cells | paper mean | this run mean |",
        "|---|---:|---:|---:|",
        *[_summary_row(r) for _, r in by_table.iterrows()],
        "",
        *[f"**Warning:** {w}." for w in warnings],
    ]
    return "\n".join(lines + ["", pages_sentence(pages, base)])


def _headline_k(headline: pd.DataFrame) -> int:
    return 10 if (headline["k"] == 10).any() else int(headline["k"].min())


def headline_figure(headline: pd.DataFrame, alpha: float, title: str) -> Figure:
    """Coverage by calibration-edged difficulty quartile: one threshold against the best causal
    σ, one panel per split, at k = 10 (else the smallest horizon), with 95% intervals.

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
        One axis per split: x the quartile of the true camera step (edges from the
        calibration frames), y coverage, error bars the intervals.
    """
    k = _headline_k(headline)
    rows = headline[headline["k"] == k]
    splits = list(dict.fromkeys(rows["split"]))
    fig, axes = plt.subplots(1, max(1, len(splits)), figsize=(5.2 * max(1, len(splits)), 3.8), sharey=True,
                             squeeze=False)
    styles = {"one threshold": ("0.35", "o", -0.08), "best causal sigma": ("tab:red", "s", 0.08)}
    for ax, split in zip(axes[0], splits):
        for role, d in rows[rows["split"] == split].groupby("role", sort=False):
            colour, marker, dx = styles.get(role, ("tab:blue", "^", 0.0))
            x = d["quartile"].to_numpy(float) + dx
            y = d["coverage"].to_numpy(float)
            err = np.vstack([y - d["coverage_lo"].to_numpy(float), d["coverage_hi"].to_numpy(float) - y])
            ax.errorbar(x, y, yerr=np.clip(err, 0, None), color=colour, marker=marker, capsize=3, lw=1.2,
                        label=f"{role} ({d['method'].iloc[0]})")
        ax.axhline(1 - alpha, color="k", ls="--", lw=0.8)
        ax.set_xticks([1, 2, 3, 4], ["Q1 (slow)", "Q2", "Q3", "Q4 (fast)"])
        ax.set_title(f"{split}, k = {k}", fontsize=10)
        ax.set_xlabel("quartile of the camera step (calibration edges)")
        ax.legend(fontsize=8, loc="lower left")
    axes[0][0].set_ylabel("test coverage (95% interval)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def headline_markdown(headline: pd.DataFrame, image, alpha: float, relative_to=None) -> str:
    """The front page's opening: the headline figure and one sentence read from its numbers.

    Parameters
    ----------
    headline : pandas.DataFrame
        As :func:`headline_figure`.
    image : str or Path
        The figure's path.
    alpha : float
    relative_to : str or Path, optional
        The folder of the page that includes the text: the image is linked relative to it.

    Returns
    -------
    str
        Markdown (``""`` where ``headline`` is empty).
    """
    if headline is None or headline.empty:
        return ""
    if relative_to is not None:
        image = Path(os.path.relpath(image, relative_to)).as_posix()
    k = _headline_k(headline)
    q4 = headline[(headline["k"] == k) & (headline["quartile"] == 4)]
    parts = []
    for split, d in q4.groupby("split", sort=False):
        one = d[d["role"] == "one threshold"].iloc[0]
        best = d[d["role"] == "best causal sigma"].iloc[0]
        parts.append(f"{split}: {one.coverage:.3f} [{one.coverage_lo:.3f}, {one.coverage_hi:.3f}] with one "
                     f"threshold, {best.coverage:.3f} [{best.coverage_lo:.3f}, {best.coverage_hi:.3f}] with "
                     f"`{best.method}`")
    return "\n".join([
        f"![Coverage of the test frames by quartile of the true camera step (edges from the calibration frames), "
        f"one threshold against the best causal sigma (chosen by its rank on the calibration frames), "
        f"k = {k}, with 95% block-bootstrap intervals.]({image})", "",
        f"**The fastest quarter of frames** (target {1 - alpha:g}): " + "; ".join(parts) + ". The camera step "
        "is known at the anchor (it is the untrained `speed` baseline's sigma), so these strata are fixed before "
        "any outcome, and a sigma built from the speeds aims at them.", ""])
