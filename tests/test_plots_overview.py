"""The figures, tables and text of the index page (egocp.study.pages.overview, overview_text), from a small
hand-made run manifest and result tables."""

from __future__ import annotations

import json
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from egocp.study.report.latex import latex_macros  # noqa: E402
from egocp.study.pages import overview as O  # noqa: E402
from egocp.study.pages import overview_text as T  # noqa: E402


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def make_run(**changes) -> dict:
    run = {
        "started": "2024-05-06T07:08:09", "profile": "quick", "profile_budget": "minutes on a laptop",
        "alpha": 0.1, "horizons": [10, 20],
        "data": {"kind": "synthetic", "root": "data/synthetic/quick", "videos": 4,
                 "participants": {"P01": 300, "P02": 500}},
        "backbone": {"backbone": "image-stats", "note": "no weights"},
        "lightglue_weights": {"available": False, "reason": "offline"},
        "versions": {"python": "3.11", "device": "cpu"},
        "wall_seconds": 150.0, "stages": {"data": 30.0, "notebooks": 120.0},
        "predictors": {"const-vel": {"backend": "const-vel", "predictions": 100, "fallback": 0.0, "seconds": 5.0},
                       "lightglue": {"backend": "sift-fallback", "config": {"anchor_stride": 3}, "predictions": 40,
                                     "fallback": 0.125, "seconds": 200.0},
                       "monodepth2": {"error": "no weights", "seconds": 0.0}},
        "notebooks": [{"name": "00_data", "output": "results/notebooks/00_data.ipynb", "reused": True,
                       "error": None, "seconds": 3.0},
                      {"name": "01_gap (P01)", "output": "results/notebooks/gap/P01.ipynb", "reused": False,
                       "error": "boom", "seconds": 1.0},
                      {"name": "index", "output": "results/notebooks/index.ipynb", "reused": False,
                       "error": None, "seconds": 100.0}],
        "skipped_sections": {"03_adaptive": "too few participants"},
    }
    run.update(changes)
    return run


@pytest.fixture
def gap():
    rows = []
    for pid, base in (("P01", 0.85), ("P02", 0.95)):
        for pred, shift in (("const-vel", 0.0), ("lightglue", 0.02)):
            c = base + shift
            rows.append({"participant": pid, "predictor": pred, "k": 10, "coverage": c,
                         "q4_own": (c - 0.75) / 0.25, "q4_identity": (c - 0.75) / 0.25 + (0.01 if pred == "lightglue" else 0.002),
                         "q4_displacement": c - 0.2, "n_test": 100 if pid == "P01" else 120})
    return pd.DataFrame(rows)


@pytest.fixture
def geo():
    return pd.DataFrame({"predictor": ["const-vel"] * 4, "k": [10, 10, 20, 20],
                         "score": ["vector", "chordal", "vector", "chordal"],
                         "overlap_with_geodesic": [0.5, 0.9, 0.7, 0.8]})


@pytest.fixture
def compare():
    return pd.DataFrame({
        "table": [1, 1, 2, 2, 2, 3, 3],
        "metric": ["q4_coverage_by_own_score"] * 5 + ["overall_coverage", "q4_coverage_by_own_score"],
        "predictor": ["const-vel", "lightglue", "const-vel", "const-vel", "const-vel", "const-vel", "const-vel"],
        "here_score": ["geodesic", "geodesic", "geodesic", "vector", "chordal", "geodesic", "geodesic"],
        "paper": [0.4, 0.5, 0.3, 0.2, 0.2, 0.9, 0.6],
        "here": [0.6, np.nan, 0.35, 0.25, 0.3, 0.88, 0.5],
    }).assign(difference=lambda d: d.here - d.paper)


def test_minutes_and_pct():
    assert O.minutes(89) == "89 s" and O.minutes(90) == "1.5 min" and O.minutes(600) == "10.0 min"
    assert T.pct(0.12345) == "0.123" and T.pct(None) == "n/a" and T.pct(float("nan")) == "n/a"


def test_mean_of(gap):
    assert O.mean_of(gap, "coverage") == pytest.approx(gap.coverage.mean())
    assert O.mean_of(gap, "coverage", predictor="lightglue", participant="P02") == pytest.approx(0.97)
    assert math.isnan(O.mean_of(gap, "coverage", predictor="sift"))
    assert math.isnan(O.mean_of(gap, "no_such_column"))
    assert math.isnan(O.mean_of(None, "coverage"))


def test_read_result(tmp_path, gap):
    gap.to_csv(tmp_path / "gap.csv", index=False)
    pd.testing.assert_frame_equal(O.read_result(tmp_path / "gap.csv"), gap)
    assert O.read_result(tmp_path / "missing.csv") is None


def test_run_warnings():
    assert T.run_warnings(make_run()) == [
        "notebook 01_gap (P01) FAILED in this run: numbers from its section may be stale",
        "section 03_adaptive skipped: too few participants"]
    assert T.run_warnings(make_run(notebooks=[], skipped_sections={})) == []


def test_what_ran_table():
    t = O.what_ran_table(make_run())
    assert t.index.name == "item" and list(t.columns) == ["value"]
    v = t["value"]
    assert v["participants"] == "2: P01, P02"
    assert v["registered frames"] == "800 in 4 videos (300-500 per participant)"
    assert v["data"] == "synthetic (data/synthetic/quick) - synthetic kitchens, not EPIC-Fields"
    assert v["alpha"] == "0.1 (target coverage 0.90)"
    assert v["LightGlue weights"] == "absent: offline"
    assert v["scheduler"] == "local processes"
    assert v["wall time, this run"] == "2.5 min (data 30 s, notebooks 2.0 min)"
    assert "wall time, all runs" not in t.index
    history = [{"started": "A", "wall_seconds": 60.0, "stages": {"data": 60.0}},
               {"started": "B", "wall_seconds": 60.0, "stages": {"data": 20.0, "notebooks": 40.0}}]
    t = O.what_ran_table(make_run(runs=history, lightglue_weights=None))
    assert t.loc["wall time, all runs", "value"] == "2.0 min over 2 runs since A (data 80 s, notebooks 40 s)"
    assert t.loc["LightGlue weights", "value"] == "not needed"
    lg = {"available": True, "installed_now": True}
    assert O.what_ran_table(make_run(lightglue_weights=lg)).loc["LightGlue weights", "value"] == \
        "present, installed by this run"


def test_predictors_and_versions_tables():
    t = O.predictors_table(make_run())
    assert list(t.columns) == ["predictor", "backend", "anchors", "predictions", "fallback", "time",
                               "skipped because"]
    assert list(t.predictor) == ["Const-vel", "LightGlue", "MonoDepth2"]   # egocp.study.labels.PREDICTOR_LABELS
    assert list(t.anchors) == ["every frame", "every 3th frame", "every frame"]
    assert list(t.fallback) == ["0.0%", "12.5%", "-"]
    assert list(t.backend)[2] == "-" and list(t["skipped because"]) == ["", "", "no weights"]
    assert list(O.predictors_table(make_run(), labels={}).predictor) == ["const-vel", "lightglue", "monodepth2"]
    v = O.versions_table(make_run())
    assert list(v.columns) == ["version"] and v.loc["device", "version"] == "cpu"


def test_pages(tmp_path):
    pages = tmp_path / "results" / "notebooks"
    links = T.page_links(make_run(), tmp_path, pages)
    assert links == ("[00 · The data](00_data.ipynb) · [01 · participant P01](gap/P01.ipynb) · "
                     "[index](index.ipynb)")
    t = O.pages_table(make_run())
    assert list(t.columns) == ["page", "file", "executed"]
    assert list(t.executed) == ["reused from an earlier run", "FAILED", "1.7 min"]


def test_page_link_and_sentence(tmp_path):
    pages = tmp_path / "results" / "notebooks"
    assert T.page_link("01_gap.ipynb", pages, tmp_path) == "results/notebooks/01_gap.ipynb"
    assert T.page_link("01_gap.ipynb", pages, pages) == "01_gap.ipynb"
    assert T.page_link("01_gap.ipynb", pages, pages / "gap") == "../01_gap.ipynb"
    s = T.pages_sentence(pages, pages)
    assert s == ("Pages: [the run](index.ipynb), [data](00_data.ipynb), [coverage gap](01_gap.ipynb), "
                 "[geodesic vs Euclidean](02_geo_vs_euclidean.ipynb), [adaptive CP](03_adaptive.ipynb).")
    assert T.pages_sentence(pages, tmp_path).count("](results/notebooks/") == 5


def test_compare_summary(compare):
    t = O.compare_summary(compare)
    assert list(t.columns) == ["table", "metric", "here_score", "cells", "computed", "paper_mean", "here_mean",
                               "mean_abs_difference"]
    assert list(t.table) == [1, 2, 2, 2, 3, 3]
    assert list(t.here_score.astype(str))[1:4] == ["geodesic", "vector", "chordal"]
    first = t.iloc[0]
    assert (first.cells, first.computed) == (2, 1)
    assert first.paper_mean == pytest.approx(0.45) and first.here_mean == pytest.approx(0.6)
    assert first.mean_abs_difference == pytest.approx(0.2)


def test_reported_figure(compare):
    fig = O.reported_figure(compare, "synthetic", "quick")
    axes = fig.axes
    assert len(axes) == 3
    assert [ax.get_title() for ax in axes] == ["Table 1", "Table 2", "Table 3"]
    assert axes[0].get_ylabel() == "this run (synthetic, profile quick)"
    assert all(ax.get_xlabel() == "paper (EPIC-Fields)" for ax in axes)
    assert axes[0].get_xlim() == (0, 1.02) and axes[2].get_ylim() == (0, 1.02)
    legend = [t.get_text() for t in axes[1].get_legend().get_texts()]
    assert legend == ["Const-vel (chordal)", "Const-vel", "Const-vel (vector)"]   # groupby order
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["Const-vel", "LightGlue"]


def test_identity_check(gap):
    assert T.identity_check(None) == "results/gap.csv is missing: section 01 did not run"
    assert T.identity_check(gap) == ("Table 1 here: 4 evaluations; max |Q4 - (c - 0.75)/0.25| = 0.0100 "
                                     "(quartile rounding only); mean coverage 0.910")


def test_paper_numbers(tmp_path, gap, geo):
    """A fake run.json and result CSVs, read back as the page reads them."""
    (tmp_path / "run.json").write_text(json.dumps(make_run()))
    gap.to_csv(tmp_path / "gap.csv", index=False)
    geo.to_csv(tmp_path / "geo_vs_euclidean.csv", index=False)
    run = json.loads((tmp_path / "run.json").read_text())
    n = T.paper_numbers(run, O.read_result(tmp_path / "gap.csv"), O.read_result(tmp_path / "geo_vs_euclidean.csv"))
    assert list(n) == ["EgoProfile", "EgoRunDate", "EgoAlpha", "EgoDataText", "EgoParticipants", "EgoFrames",
                       "EgoBackends", "EgoBackbone", "EgoGapEvaluations", "EgoGapCoverage", "EgoGapQFour",
                       "EgoGapQFourDisplacement", "EgoIdentityMaxDev", "EgoIdentityMaxDevConstVel",
                       "EgoConstVelTestFrames", "EgoLightGlueTestFrames", "EgoOverlapVector", "EgoOverlapChordal"]
    assert n["EgoProfile"] == "quick" and n["EgoRunDate"] == "2024-05-06" and n["EgoAlpha"] == "0.1"
    assert n["EgoDataText"] == "the synthetic egocentric kitchens shipped with egocp (not EPIC-Fields)"
    assert (n["EgoParticipants"], n["EgoFrames"], n["EgoGapEvaluations"]) == (2, 800, 4)
    assert n["EgoBackends"] == "Const-vel (const-vel), LightGlue (sift-fallback); skipped: MonoDepth2"
    assert n["EgoBackbone"].startswith("handcrafted image statistics")
    assert n["EgoGapCoverage"] == pytest.approx(0.91)
    assert n["EgoGapQFour"] == pytest.approx((0.91 - 0.75) / 0.25)
    assert n["EgoGapQFourDisplacement"] == pytest.approx(0.71)
    assert n["EgoIdentityMaxDev"] == pytest.approx(0.01)
    assert n["EgoIdentityMaxDevConstVel"] == pytest.approx(0.002)
    assert n["EgoConstVelTestFrames"] == 110 and n["EgoLightGlueTestFrames"] == 110
    assert isinstance(n["EgoConstVelTestFrames"], int)
    assert n["EgoOverlapVector"] == pytest.approx(0.6) and n["EgoOverlapChordal"] == pytest.approx(0.85)
    tex = latex_macros(n, tmp_path / "numbers.tex").read_text()
    assert r"\newcommand{\EgoGapCoverage}{0.910}" in tex and r"\newcommand{\EgoFrames}{800}" in tex


def test_paper_numbers_without_results():
    run = make_run(data={"kind": "epic-fields", "root": "/epic", "videos": 1, "participants": {"P01": 10}},
                   backbone={"backbone": "dinov2-vits14"})
    n = T.paper_numbers(run, None, None, labels={})
    assert n["EgoDataText"] == "EPIC-Fields camera trajectories" and n["EgoBackbone"] == "DINOv2 ViT-S/14"
    assert n["EgoBackends"] == "const-vel (const-vel), lightglue (sift-fallback); skipped: monodepth2"
    assert n["EgoGapEvaluations"] == 0 and n["EgoConstVelTestFrames"] == 0
    assert n["EgoLightGlueTestFrames"] == "n/a (LightGlue did not run)"
    for key in ("EgoGapCoverage", "EgoIdentityMaxDev", "EgoIdentityMaxDevConstVel", "EgoOverlapVector"):
        assert math.isnan(n[key]), key


def test_summary_markdown(tmp_path, compare):
    pages = tmp_path / "results" / "notebooks"
    by_table = O.compare_summary(compare)
    run = make_run()
    text = T.summary_markdown(run, by_table, T.run_warnings(run), pages, tmp_path)
    lines = text.split("\n")
    assert lines[0] == ("**Last run:** profile `quick` on the synthetic data (2 participants, 800 registered frames), "
                        "2.5 min on cpu; Stage-1 backbone `image-stats`; predictors Const-vel (const-vel), "
                        "LightGlue (sift-fallback), MonoDepth2 (skipped).")
    assert lines[2:4] == ["| | cells | paper mean | this run mean |", "|---|---:|---:|---:|"]
    assert lines[4:10] == ["| Table 1, Q4 coverage (within) | 1/2 | 0.450 | 0.600 |",
                           "| Table 2, Q4 coverage (cross), geodesic | 1/1 | 0.300 | 0.350 |",
                           "| Table 2, Q4 coverage (cross), Euclidean = vector | 1/1 | 0.200 | 0.250 |",
                           "| Table 2, Q4 coverage (cross), Euclidean = chordal | 1/1 | 0.200 | 0.300 |",
                           "| Table 3, coverage | 1/1 | 0.900 | 0.880 |",
                           "| Table 3, Q4 | 1/1 | 0.600 | 0.500 |"]
    assert lines[11].startswith("**Warning:** notebook 01_gap (P01) FAILED") and lines[11].endswith(".")
    assert lines[-1] == T.pages_sentence(pages, tmp_path) and lines[-2] == ""
    assert "results/notebooks/index.ipynb" in lines[-1]
    history = [{"started": "A", "wall_seconds": 60.0, "stages": {}}, {"started": "B", "wall_seconds": 120.0,
                                                                     "stages": {}}]
    first = T.summary_markdown(make_run(runs=history), by_table, [], pages, pages).split("\n")[0]
    assert "2.5 min on cpu (all runs since A: 3.0 min); Stage-1" in first
