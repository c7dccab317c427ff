"""Text of the index page: the landing-page summary, the headline sentence, the links to the
pages, the run's warnings and the numbers ``paper/main.tex`` quotes (its macros).

Every function takes what it words (the run's manifest, result tables, paths) and returns the
text, a list of sentences or a dict; none of them writes anything (the notebook and the run's
outputs stage do). The inputs (``run``, ``gap``, ``geo``, ``by_table``, ``headline``) and
``labels`` are those of :mod:`egocp.study.pages.overview`, whose tables and figures sit beside
this text. Coverages are fractions in [0, 1], written with three decimals (:func:`pct`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from egocp.study.pages.overview import _label, mean_of, minutes

#: Why the pages wrote a file they should only read (``notebooks_wrote``), in the run's log and
#: the front page's warnings.
WROTE_WHY = "a stage a page reads was not current for its parameters, or a page writes"

__all__ = ["PAGE_TITLES", "SUMMARY_PAGES", "FINDING_TITLES", "run_warnings", "page_links", "identity_check",
           "paper_numbers", "page_link", "pages_sentence", "pct", "summary_markdown", "headline_markdown",
           "where_lines"]

#: Link text of each section page (by notebook stem); a participant page of 01 is named after its id.
PAGE_TITLES = {"00_data": "00 · The data", "01_gap": "01 · The conditional coverage gap",
               "02_geo_vs_euclidean": "02 · Geodesic vs Euclidean scores", "03_adaptive": "03 · Adaptive CP"}

#: The pages the landing-page summary links to: (link text, executed notebook), in order.
SUMMARY_PAGES = (("the run", "index.ipynb"), ("data", "00_data.ipynb"), ("coverage gap", "01_gap.ipynb"),
                 ("geodesic vs Euclidean", "02_geo_vs_euclidean.ipynb"), ("adaptive CP", "03_adaptive.ipynb"))

_SUMMARY_ROWS = {1: "Table 1, Q4 coverage (within)", 2: "Table 2, Q4 coverage (cross)", 3: "Table 3"}

_BACKBONES = {"image-stats": "handcrafted image statistics (image-stats; DINOv2 weights were not available)",
              "disk": "DISK descriptors pooled over the frame (the LightGlue checkpoint; DINOv2 weights were not "
                      "available)",
              "dinov2-vits14": "DINOv2 ViT-S/14"}


def run_warnings(run: Mapping) -> list[str]:
    """What may be stale in this run: the notebooks that failed, the sections skipped and the
    files the pages wrote where they should only read.

    A section that failed or was skipped leaves the CSVs of an earlier run in place; the page
    says so wherever its numbers appear.

    Parameters
    ----------
    run : dict
        The manifest: ``notebooks`` (each with ``name``, ``error``), ``skipped_sections``
        (``{section: why}``), ``notebooks_wrote`` (``"created: path"`` lines).

    Returns
    -------
    list of str
        One sentence per failed notebook, then one per skipped section, then one for the files
        the pages wrote (naming the first three).
    """
    failed = [r["name"] for r in run.get("notebooks", []) if r.get("error")]
    skipped = run.get("skipped_sections", {})
    wrote = run.get("notebooks_wrote") or []
    return ([f"notebook {n} FAILED in this run: numbers from its section may be stale" for n in failed]
            + [f"section {n} skipped: {why}" for n, why in skipped.items()]
            + ([f"the pages wrote {len(wrote)} file(s) they should only read ({'; '.join(wrote[:3])}"
                f"{' ...' if len(wrote) > 3 else ''}): {WROTE_WHY}"]
               if wrote else []))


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
        :func:`egocp.study.report.latex.latex_macros` (floats: coverages and overlaps in [0, 1], NaN where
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
    from egocp.study.pages.where_it_holds import WHERE_MACROS

    where = set(WHERE_MACROS.values())
    shown = [(FINDING_TITLES.get(k, k), v) for k, v in (findings or {}).items()
             if v and v != "n/a" and k not in where]
    lines = []
    if shown:
        lines += (["**Which findings hold on this run** (each cell tested on its bootstrap standard error, "
                   "calibration and test resampled together, Holm-corrected over its family; three outcomes: "
                   "holds, equivalent, cannot tell):", ""]
                  + [f"- {title}: {text[0].upper() + text[1:].rstrip('.')}." for title, text in shown] + [""])
    return lines + where_lines(findings)


def where_lines(findings: Mapping | None) -> list:
    """The landing page's block on where each finding holds (the synthetic world, real motion)
    and which method to pick, one bullet per sentence of
    :func:`egocp.study.pages.where_it_holds.where_it_holds` as
    :func:`egocp.study.report.paper_text.finding_sentences` returns them (under
    :data:`~egocp.study.pages.where_it_holds.WHERE_MACROS`); ``[]`` where it has none.

    Parameters
    ----------
    findings : dict or None
        ``{macro: text}``.

    Returns
    -------
    list of str
        Markdown lines, ending with a blank one.
    """
    from egocp.study.pages.where_it_holds import WHERE_MACROS

    said = [findings[m] for m in WHERE_MACROS.values() if findings and findings.get(m) and findings[m] != "n/a"]
    if not said:
        return []
    return (["**Where each finding holds** (the synthetic world; real head motion apart from hand-held cameras "
             "and the non-head control, KITTI), **and which method to pick**:", ""]
            + [f"- {text}" for text in said] + [""])


def summary_markdown(run: Mapping, by_table: pd.DataFrame, warnings: Sequence[str], pages, base,
                     labels: Mapping | None = None, findings: Mapping | None = None) -> str:
    """The landing page's summary: the run in a sentence, reported vs reproduced, warnings, pages.

    Parameters
    ----------
    run : dict
        The manifest.
    by_table : pandas.DataFrame
        :func:`egocp.study.pages.overview.compare_summary`.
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


def headline_markdown(headline: pd.DataFrame, image, alpha: float, relative_to=None) -> str:
    """The front page's opening: the headline figure, a sentence read from its numbers and
    every one of them in a table (every split, horizon, quartile, overall and radius).

    Parameters
    ----------
    headline : pandas.DataFrame
        As :func:`egocp.study.pages.overview.headline_figure`.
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
    from egocp.study.methods import RULE
    from egocp.study.pages.overview import headline_frame

    if headline is None or headline.empty:
        return ""
    if relative_to is not None:
        image = Path(os.path.relpath(image, relative_to)).as_posix()
    frame = headline_frame(headline)
    rec = frame[frame["role"] == "recommended causal sigma"]
    picks = ", ".join(f"{r.split} k = {r.k} ({r.calibration}): `{r.method}`" for r in rec.itertuples())
    target = 1 - alpha
    low = headline.groupby(["role", "method", "split", "k"], sort=False)["coverage"].min()
    spans = {}
    for role, v in low.groupby(level=0, sort=False):
        v = v[np.isfinite(v)]
        if len(v):
            spans[role] = f"{role} {v.min():.3f}-{v.max():.3f}"
    said = "; ".join(spans.values())
    lines = [
        f"![Coverage of the test frames by quartile of the true camera step (edges from the calibration frames) "
        f"and overall: standard CP, the recommended causal sigma and Mondrian CP on displacement, every split "
        f"and horizon, calibrated across participants (the split's calibration participant) and within them (each "
        f"test participant's first half), with 95% intervals that resample calibration and test together.]({image})", "",
        f"**The recommended causal sigma** is {RULE}: {picks}. **Each method's lowest calibration-edged "
        f"displacement quartile** (target {target:g}; the point estimates' span over the cells, intervals in the "
        f"table): {said}. The camera step is known at the "
        "anchor, so these strata are fixed before any outcome.", "",
        "| split | calibration | k | method | Q1 (slow) | Q2 | Q3 | Q4 (fast) | all | mean radius (deg; translation) |",
        "|---|---|---:|---|---|---|---|---|---|---|"]
    for r in frame.itertuples():
        lines.append(f"| {r.split} | {r.calibration} | {r.k} | `{r.method}` ({r.role}) | {r.Q1} | {r.Q2} | {r.Q3} | {r.Q4} | {r.all} | "
                     f"{r.radius:.3g} ({r.radius_deg:.1f} deg; {r.radius_trans:.3g}) |")
    return "\n".join(lines + [""])