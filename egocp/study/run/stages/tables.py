"""The stages of the paper's tables: Tables 1-3 (CSV and LaTeX), the comparisons with the
paper's reported numbers and the numbers its prose quotes (``paper/tables/numbers.tex``).

Every table is a group-by over the stored spine (``results/anchors.parquet``,
``results/regions.parquet``); the notebooks show these files and write none.
"""

from __future__ import annotations

import pandas as pd

from egocp.study.run.registry import stage
from egocp.study.run.stages.adaptive import adaptive_settings
from egocp.study.run.stages.inputs import data_root

__all__ = ["run_facts", "reported_table", "table1_stage", "table2_stage", "table3_stage", "report_stage",
           "TABLE1_FILES", "TABLE2_FILES", "TABLE3_FILES", "REPORT_FILES", "geo_split", "focus_of"]

TABLE1_FILES = ("results/gap.csv", "results/gap_strata.csv", "results/block_sensitivity.csv",
                "results/gap_vs_reported.csv?",
                "paper/tables/table1_gap.tex")
TABLE2_FILES = ("results/geo_overlap.csv", "results/geo_vs_euclidean.csv", "results/geo_vs_euclidean_quartiles.csv",
                "paper/tables/table2_geo_vs_euclidean.tex")
TABLE3_FILES = ("paper/tables/table3_adaptive.tex", "paper/tables/table3_adaptive_all.tex",
                "paper/tables/table3_adaptive_balanced.tex?", "results/adaptive_sigma_quartiles.csv",
                "results/adaptive_effect.csv",
                "results/adaptive_vs_reported.csv?", "paper/tables/table_headline.tex")
REPORT_FILES = ("results/reported_vs_reproduced.csv?", "paper/tables/numbers.tex")


def run_facts(run, participants=None):
    """:class:`~egocp.study.facts.StudyFacts` of the run's stored per-anchor table (the profile's
    predictors that ran, its horizons)."""
    from egocp.data.synthetic import METADATA_NAME, read_metadata
    from egocp.study.facts import StudyFacts

    anchors = run.memory.get("anchors")
    if anchors is None:
        anchors = pd.read_parquet(run.layout.anchors)
    root = data_root(run)
    meta = run.memory["meta"] if "meta" in run.memory else (
        read_metadata(root) if (root / METADATA_NAME).is_file() else None)
    predictors = run.record.entries.get("predictors", {})
    skipped = {n: p["error"] for n, p in predictors.items() if "error" in p}
    ran = [p for p in run.profile.predictors if p not in skipped]
    return StudyFacts.from_anchors(anchors, root, meta, skipped, predictors=ran, horizons=run.profile.horizons,
                                   participants=participants)


def reported_table(run) -> pd.DataFrame | None:
    """The paper's reported numbers (the project's ``data/paper_reported.csv``), None where absent."""
    path = run.layout.reported_csv
    return pd.read_csv(path) if path.is_file() else None


def _key(run) -> dict:
    return {"alpha": run.options.alpha, "horizons": list(run.profile.horizons), "predictors": run.profile.predictors,
            "reported": str(run.layout.reported_csv) if run.layout.reported_csv.is_file() else None}


@stage("table1", after=("predictions",), reads=("results/anchors.parquet",), writes=TABLE1_FILES, key=_key)
def table1_stage(run) -> None:
    """Table 1: within-participant standard CP per participant, predictor and horizon, its
    quartile coverages (own score and true displacement), how its intervals depend on the
    bootstrap block (``results/block_sensitivity.csv``) and the paper's numbers beside it."""
    from egocp.study.quartiles import quartile_coverage
    from egocp.study.tables.gap import block_sensitivity_table, gap_table, within_participant_regions
    from egocp.study.pages import gap as page
    from egocp.study.report.files import write_csv
    from egocp.study.report.paper_tables import table1_latex
    from egocp.study.reported import compare_reported, reported_table1

    f, alpha, out = run_facts(run), run.options.alpha, run.layout
    gap = gap_table(f.participants, f.predictors, ks=run.profile.horizons, alpha=alpha, progress=False,
                    anchors=f.anchors)
    write_csv(gap, out.results / "gap.csv")
    write_csv(block_sensitivity_table(f.anchors, alpha), out.results / "block_sensitivity.csv")
    table1_latex(gap, out.tables / "table1_gap.tex", caption=page.table1_caption(alpha, f.data_label))
    regions = within_participant_regions(f.anchors, alpha)
    strata = quartile_coverage(regions[regions.role == "test"],
                               {"own score": "score_geodesic", "displacement": "displacement"})
    write_csv(strata, out.results / "gap_strata.csv")
    paper = reported_table(run)
    reported = None if paper is None else reported_table1(paper, f.participants, run.profile.horizons)
    if reported is not None:
        both, _ = compare_reported(reported, gap)
        write_csv(both, out.results / "gap_vs_reported.csv")
    else:
        (out.results / "gap_vs_reported.csv").unlink(missing_ok=True)
    run.log(f"  Table 1: {len(gap)} cells -> {out.results / 'gap.csv'}")


def geo_split(run) -> tuple:
    """The cross split of Table 2: (calibration participant, test participants)."""
    from egocp.study.protocol import GEO_SPLIT

    return GEO_SPLIT[0], tuple(GEO_SPLIT[1])


@stage("table2", after=("predictions",), reads=("results/anchors.parquet",), writes=TABLE2_FILES, key=_key)
def table2_stage(run) -> None:
    """Table 2: the geodesic score against the chordal and raw-vector ones on the cross split,
    with the score anatomy (which frames each score calls hard)."""
    from egocp.study.tables.scores import geo_vs_euclidean_table, score_anatomy
    from egocp.study.pages import scores as page
    from egocp.study.report.files import write_csv
    from egocp.study.report.paper_tables import table2_latex

    f, alpha, out = run_facts(run), run.options.alpha, run.layout
    cal, tests = geo_split(run)
    missing = [p for p in (cal, *tests) if p not in f.participants]
    if missing:
        run.record.entries["table2"] = {"skipped": f"the data lack participant(s) {missing} of its split"}
        return
    write_csv(score_anatomy(f.anchors), out.results / "geo_overlap.csv")
    geo, quartiles = geo_vs_euclidean_table(f.participants, f.predictors, ks=run.profile.horizons, alpha=alpha,
                                            split=(cal, tests), progress=False, anchors=f.anchors)
    geo = page.with_split_and_backend(geo, f.anchors, cal, list(tests))
    write_csv(geo, out.results / "geo_vs_euclidean.csv")
    write_csv(quartiles, out.results / "geo_vs_euclidean_quartiles.csv")
    table2_latex(geo, out.tables / "table2_geo_vs_euclidean.tex",
                 caption=page.table2_caption(alpha, cal, list(tests), f.data_label))
    run.record.entries.pop("table2", None)
    run.log(f"  Table 2: {len(geo)} rows -> {out.results / 'geo_vs_euclidean.csv'}")


def focus_of(adaptive_results, horizons) -> tuple:
    """The cell of Table 3 the figures zoom into (cal-P06, const-vel, k = 10 where they ran)."""
    from egocp.study.pages import adaptive_summary as summary

    return summary.focus_cell(adaptive_results.splits, list(adaptive_results.backends), list(horizons),
                              adaptive_results.table)


def stored_adaptive(run):
    """The adaptive stage's stored results for the run's settings."""
    from egocp.study.run.adaptive import load_adaptive, stale_reason

    settings = adaptive_settings(run)
    stored = load_adaptive(run.layout.results, settings)
    if stored is None:
        raise FileNotFoundError(f"{run.layout.results}: the adaptive stage's files are not current "
                                f"({stale_reason(run.layout.results, settings)})")
    return stored


def _table3_key(run) -> dict:
    return {**_key(run), "settings": adaptive_settings(run).to_json(), "frames": run.profile.frames}


@stage("table3", after=("adaptive",), key=_table3_key, writes=TABLE3_FILES,
       reads=("results/adaptive.csv", "results/adaptive_balanced.csv", "results/regions.parquet",
              "results/adaptive.json"))
def table3_stage(run) -> None:
    """Table 3 in LaTeX (const-vel, every predictor, the balanced score), the headline table
    (``paper/tables/table_headline.tex``), the sigma quartiles of
    its focus cell, the Bridge's effect on calibration-edged displacement quartiles with
    calibration resampled too (``results/adaptive_effect.csv``) and the paper's Table 3 beside
    this run's."""
    from egocp.study.methods import method_names
    from egocp.study.quartiles import quartile_coverage
    from egocp.study.tables.adaptive import cell_regions
    from egocp.study.tables.effects import method_effect_table
    from egocp.study.pages.adaptive_notes import backbone_text
    from egocp.study.pages.table3_text import table3_captioner
    from egocp.study.report.files import write_csv
    from egocp.study.report.paper_tables import write_table3s
    from egocp.study.report.headline_latex import HEADLINE_TEX, headline_latex
    from egocp.study.reported import reported_comparison

    if "skipped" in (run.record.entries.get("adaptive") or {}):
        run.record.entries["table3"] = {"skipped": run.record.entries["adaptive"]["skipped"]}
        return
    A, s, out = stored_adaptive(run), adaptive_settings(run), run.layout
    methods = method_names()   # the registry's table order, read now (a method registered later is in it)
    caption_of = table3_captioner(A, s.alpha, run.profile.frames, s.source,
                                          backbone_text(A.backbone), s.stage1_eval_stride)
    write_table3s(A.table, A.balanced, out.tables, caption_of, A.splits, list(s.horizons), methods)
    headline_latex(A.headline, out.tables / HEADLINE_TEX)
    split, pred, k = focus_of(A, s.horizons)
    regions = cell_regions(A.regions, split, pred, k)
    quart = quartile_coverage(regions, {"bridge sigma": "bridge_sigma"}, by=("method",)).drop(columns="stratifier")
    write_csv(quart.assign(split=split, predictor=pred, k=k), out.results / "adaptive_sigma_quartiles.csv")
    write_csv(method_effect_table(A.regions, "bridge", "std-cp", s.alpha), out.results / "adaptive_effect.csv")
    paper = reported_table(run)
    compare = None if paper is None else reported_comparison(paper, A.table, A.splits, list(s.horizons))
    if compare is not None:
        write_csv(compare, out.results / "adaptive_vs_reported.csv")
    else:
        (out.results / "adaptive_vs_reported.csv").unlink(missing_ok=True)
    run.record.entries.pop("table3", None)


@stage("report", after=("table1", "table2", "table3", "real-estimator", "real-ranks", "real-motion"),
       writes=REPORT_FILES,
       reads=("results/gap.csv", "results/geo_vs_euclidean.csv?", "results/adaptive.csv?",
              "results/adaptive_effect.csv?",
              "results/adaptive_sigma_ranks.csv?", "results/adaptive_sigma_ranks_real.csv?",
              "results/adaptive_headline.csv?", "results/adaptive_second_halves.csv?",
              "results/adaptive_shift.csv?", "results/real_motion_coverage.csv?"), key=_key)
def report_stage(run) -> None:
    """Every number the paper reports beside this run's (``results/reported_vs_reproduced.csv``)
    and the numbers and run-dependent sentences its prose quotes (``paper/tables/numbers.tex``)."""
    from egocp.study.report.files import write_csv
    from egocp.study.report.latex import latex_macros

    out = run.layout
    compare, numbers = report_numbers(out.results, run.record.to_json(), reported_table(run))
    if compare is not None:
        write_csv(compare, out.results / "reported_vs_reproduced.csv")
    else:   # no paper numbers in this project: no comparison left over from another run
        (out.results / "reported_vs_reproduced.csv").unlink(missing_ok=True)
    latex_macros(numbers, out.tables / "numbers.tex")
    run.log(f"  paper numbers: {len(numbers)} macros -> {out.tables / 'numbers.tex'}")


def report_numbers(results, record: dict, paper: pd.DataFrame | None) -> tuple:
    """The comparison with the paper and the macros of ``numbers.tex``, from the stored tables.

    Returns
    -------
    compare : pandas.DataFrame or None
        :func:`egocp.study.reported.reported_vs_reproduced` (None without the paper's numbers).
    numbers : dict of str to object
        ``{macro: value}`` (:func:`egocp.study.pages.overview_text.paper_numbers` and the
        run-dependent sentences of :func:`egocp.study.report.paper_text.run_sentences`).
    """
    from egocp.study.pages.overview import read_result
    from egocp.study.pages.overview_text import paper_numbers
    from egocp.study.report.paper_text import run_sentences
    from egocp.study.reported import reported_vs_reproduced

    gap, geo, adaptive = (read_result(results / name)
                          for name in ("gap.csv", "geo_vs_euclidean.csv", "adaptive.csv"))
    compare = None if paper is None else reported_vs_reproduced(paper, gap, geo, adaptive)
    numbers = paper_numbers(record, gap, geo)
    numbers.update(run_sentences(results, record))
    return compare, numbers
