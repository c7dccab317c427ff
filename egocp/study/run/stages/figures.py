"""The figures stage: the paper's figures and the front page's, under ``paper/figures``.

Each figure is drawn by the page function the notebook that shows it calls, from the stored
tables; the notebooks show their figures inline and write none.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.run.registry import stage
from egocp.study.run.stages.adaptive import adaptive_settings
from egocp.study.run.stages.tables import focus_of, run_facts, stored_adaptive

__all__ = ["PAPER_FIGURES", "STREAM", "figures_stage", "draw_figure"]

#: The online stream of page 03's ACI figure: test participant, ACI step size, rolling window (frames).
STREAM = {"participant": "P07", "gamma": 0.01, "window": 300}


def _gap_figures(run) -> dict:
    from egocp.study.pages import gap as page

    f, alpha = run_facts(run), run.options.alpha
    gap = pd.read_csv(run.layout.results / "gap.csv")
    strata = pd.read_csv(run.layout.results / "gap_strata.csv")
    horizons = list(run.profile.horizons)
    pred = "const-vel" if "const-vel" in f.predictors else f.predictors[0]
    k = 10 if 10 in horizons else horizons[0]
    colours = page.predictor_colours(f.predictors)
    return {"gap_q4_identity": lambda: page.q4_identity_figure(gap, alpha, f.labels, colours),
            "gap_displacement_quartiles": lambda: page.quartile_coverage_figure(strata, pred, k, alpha, f.labels,
                                                                                np.random.default_rng(0))}


def _geo_figures(run) -> dict:
    from egocp.study.pages import scores as page

    path = run.layout.results / "geo_overlap.csv"
    if not path.is_file() or "skipped" in (run.record.entries.get("table2") or {}):
        return {}
    f = run_facts(run)
    anatomy = pd.read_csv(path)
    return {"geo_overlap": lambda: page.overlap_figure(anatomy, f.participants, f.predictors,
                                                       list(run.profile.horizons), f.labels)}


def _adaptive_figures(run) -> dict:
    from egocp.study.methods import RANKED_METHODS, method_names
    from egocp.study.quartiles import quartile_coverage
    from egocp.study.tables.adaptive import cell_regions
    from egocp.study.pages import adaptive as page, adaptive_summary as summary
    from egocp.study.streams import online_stream, stored_streams

    if "skipped" in (run.record.entries.get("adaptive") or {}):
        return {}
    A, s = stored_adaptive(run), adaptive_settings(run)
    methods, alpha = method_names(), s.alpha
    split, pred, k = focus_of(A, s.horizons)
    cal_pid, test_pids = A.splits[split]
    unit = A.data["unit"]

    def sigma_quartiles():
        regions = cell_regions(A.regions, split, pred, k)
        quart = quartile_coverage(regions, {"bridge sigma": "bridge_sigma"}, by=("method",)).drop(columns="stratifier")
        return page.sigma_quartile_figure(quart, methods, alpha, f"{pred}, k = {k}, cal {cal_pid} / test "
                                          f"{'+'.join(test_pids)}; sigma from models trained on {s.source} "
                                          f"(Stage 1: {A.backbone})")

    def aci_stream():
        who = STREAM["participant"]
        cal_s, stream = stored_streams(A.regions, A.anchors, A.splits, (split, pred, k), who)
        online = online_stream(cal_s["score"], cal_s["sigma"], stream["score"], stream["sigma"], alpha,
                               STREAM["gamma"], STREAM["window"])
        return page.aci_stream_figure(online.covered, stream["score"], online.fixed_threshold, online.aci.threshold,
                                      online.aci_normalized.threshold, stream["vid"], alpha, online.window, unit,
                                      f"{who} stream (cal {cal_pid}, {pred}, k = {k}); ACI bound |miss - alpha| <= "
                                      f"{online.bound:.3f} after {online.T} frames",
                                      f"Online coverage; Bridge sigma from models trained on {s.source} "
                                      f"(Stage 1: {A.backbone})")

    out = {"adaptive_sigma_ranks": lambda: page.rank_figure(A.sigma_ranks, A.learning, pred, RANKED_METHODS),
           "adaptive_sigma_quartiles": sigma_quartiles,
           "adaptive_shift": lambda: page.shift_figure(A.shift, A.halves, pred, k, alpha, methods)}
    if STREAM["participant"] in test_pids:
        out["adaptive_aci_stream"] = aci_stream
    return out


def _index_figures(run) -> dict:
    from egocp.study.pages import overview

    results, record = run.layout.results, run.record.to_json()
    out = {}
    headline = overview.read_result(results / "adaptive_headline.csv")
    if headline is not None and len(headline):
        out["index_headline"] = lambda: overview.headline_figure(headline, run.options.alpha,
                                                                 f"{record['data']['kind']} data, const-vel")
    compare = overview.read_result(results / "reported_vs_reproduced.csv")
    if compare is not None:
        out["index_reported_vs_reproduced"] = lambda: overview.reported_figure(compare, record["data"]["kind"],
                                                                               record["profile"])
    return out


#: The figures the stage draws, by the page that shows them.
PAPER_FIGURES = {"gap": _gap_figures, "geo": _geo_figures, "adaptive": _adaptive_figures, "index": _index_figures}


def draw_figure(run, name: str):
    """The figure ``name`` of the stage (one of the names the :data:`PAPER_FIGURES` give)."""
    for recipes in PAPER_FIGURES.values():
        figures = recipes(run)
        if name in figures:
            return figures[name]()
    raise KeyError(f"figure {name!r}: not one of the figures stage's")


def _key(run) -> dict:
    return {"alpha": run.options.alpha, "settings": adaptive_settings(run).to_json(), "stream": STREAM}


@stage("figures", after=("report",), key=_key,
       reads=("results/gap.csv", "results/gap_strata.csv", "results/geo_overlap.csv?", "results/regions.parquet?",
              "results/adaptive_sigma_ranks.csv?", "results/adaptive_shift.csv?", "results/adaptive_headline.csv?",
              "results/reported_vs_reproduced.csv?"),
       writes=("paper/figures/gap_q4_identity.png", "paper/figures/gap_displacement_quartiles.png",
               "paper/figures/*.pdf"))
def figures_stage(run) -> None:
    """The paper's figures and the front page's headline figure (PNG and PDF) under ``paper/figures``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from egocp.study.pages import use_style
    from egocp.study.report.files import save_figure

    use_style()
    written = []
    for recipes in PAPER_FIGURES.values():
        for name, draw in recipes(run).items():
            fig = draw()
            written += save_figure(fig, run.layout.figures / name)
            plt.close(fig)
    run.record.entries["figures"] = sorted(str(p.name) for p in written)
    run.log(f"  figures: {len(written)} files -> {run.layout.figures}")
