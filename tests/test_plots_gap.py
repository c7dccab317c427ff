"""The figures, tables and sentences of pages 01 and 02 (egocp.study.pages.gap, .gap_participant,
.scores) and the paper's Table 1 beside this run's (egocp.study.reported), drawn from small hand-made tables."""


import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from egocp.study.pages import GROUP_COLOURS, predictor_colours  # noqa: E402
from egocp.study.pages import gap as G, gap_participant as GP, scores as S  # noqa: E402
from egocp.study.reported import compare_reported, reported_table1  # noqa: E402

LABELS = {"const-vel": "Const-vel", "monodepth2": "MonoDepth2 (simulated depth)"}
NAMES = ["const-vel", "monodepth2"]


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture
def gap():
    """Three participants x two predictors x two horizons, coverages chosen by hand."""
    rows = []
    cov = iter(np.linspace(0.80, 0.97, 12))
    for pid in ("P01", "P02", "P03"):
        for name in NAMES:
            for k in (10, 20):
                c = float(next(cov))
                rows.append({"participant": pid, "predictor": name, "backend": f"{name}-b", "k": k,
                             "n_cal": 100, "n_test": 80 + k, "coverage": c, "q4_own": max(0.0, (c - 0.75) / 0.25),
                             "q4_identity": max(0.0, (c - 0.75) / 0.25) + (0.01 if pid == "P02" else 0.0),
                             "q4_displacement": c - 0.1, "fallback_rate": 0.1, "coverage_no_fallback": c,
                             "radius_trans": 20.0 + k, "threshold": 30.0, "note": ""})
    return pd.DataFrame(rows)


@pytest.fixture
def strata(gap):
    rows = []
    for r in gap.itertuples():
        for stratifier in ("own score", "displacement"):
            for q in (1, 2, 3, 4):
                cov = 1.0 if (stratifier == "own score" and q < 4) else r.coverage - 0.05 * (q - 2)
                rows.append({"participant": r.participant, "predictor": r.predictor, "k": r.k,
                             "stratifier": stratifier, "quartile": q, "n": 20, "coverage": cov})
    return pd.DataFrame(rows)


@pytest.fixture
def cell():
    """One evaluation's anchors: 6 calibration, 6 test (2 missed) over two videos."""
    score = np.array([1, 2, 3, 4, 5, 6, 2, 3, 9, 4, 12, 5], float)
    return pd.DataFrame({
        "participant": "P07", "predictor": "const-vel", "k": 10,
        "video": ["v1"] * 6 + ["v1", "v1", "v1", "v2", "v2", "v2"],
        "role": ["calibration"] * 6 + ["test"] * 6, "score_geodesic": score, "threshold": 6.0,
        "covered": score <= 6.0, "true_cx": np.arange(12.0) * 100, "true_cy": np.arange(12.0) * 50})


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in (*ax.get_xticklabels(), ax.title)]


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


# -- page 01 ---------------------------------------------------------------------------------

def test_predictor_colours_follow_the_run_order():
    assert predictor_colours(["b", "a", "c"]) == {"b": "C0", "a": "C1", "c": "C2"}


def test_coverage_summary_counts_misses_of_the_target_and_converts_the_radius(gap):
    cov = G.coverage_summary(gap, alpha=0.1)
    assert list(cov[["predictor", "k"]].itertuples(index=False, name=None)) == [
        ("const-vel", 10), ("const-vel", 20), ("monodepth2", 10), ("monodepth2", 20)]
    first = gap[(gap.predictor == "const-vel") & (gap.k == 10)]
    row = cov.iloc[0]
    assert row.participants == 3 and row["mean"] == pytest.approx(first.coverage.mean())
    assert row.below_target == int((first.coverage < 0.9).sum())
    assert row.median_radius == 30.0 and "median_radius_mm" not in cov
    mm = G.coverage_summary(gap, alpha=0.1, unit_mm=0.5)
    assert "median_radius" not in mm and mm.median_radius_mm.iloc[0] == 15.0


def test_coverage_figure_has_one_dot_set_and_mean_bar_per_evaluation_cell(gap):
    fig = G.coverage_figure(gap, 0.1, LABELS)
    (ax,) = fig.axes
    assert len(ax.collections) == 4                      # one scatter per (predictor, k)
    assert [len(c.get_offsets()) for c in ax.collections] == [3] * 4
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks == ["Const-vel\nk=10", "Const-vel\nk=20", "MonoDepth2 (simulated depth)\nk=10",
                     "MonoDepth2 (simulated depth)\nk=20"]
    assert ax.get_ylabel() == "test coverage" and "target 0.90" in ax.get_title()
    means = [ln.get_ydata()[0] for ln in ax.lines if ln.get_linestyle() == "-"]
    assert means[0] == pytest.approx(gap[(gap.predictor == "const-vel") & (gap.k == 10)].coverage.mean())


def test_the_same_generator_draws_the_same_figure(gap):
    a = G.coverage_figure(gap, 0.1, rng=np.random.default_rng(3)).axes[0].collections[0].get_offsets()
    b = G.coverage_figure(gap, 0.1, rng=np.random.default_rng(3)).axes[0].collections[0].get_offsets()
    np.testing.assert_array_equal(a, b)


def test_identity_note_reports_the_largest_residual(gap):
    text = G.identity_note(gap)
    assert "over 12 evaluations: 0.0100" in text and "test sets of 90..100 frames" in text


def test_q4_identity_figure_draws_both_views_with_a_legend_per_predictor(gap):
    fig = G.q4_identity_figure(gap, 0.1, LABELS)
    left, right = fig.axes
    assert _legend(left) == ["Const-vel", "MonoDepth2 (simulated depth)", "y = x"]
    assert _legend(right) == ["(c − 0.75) / 0.25", "Const-vel", "MonoDepth2 (simulated depth)"]
    assert right.get_title() == "At c = 0.90 the identity gives 0.60"
    assert right.get_xlim()[0] == pytest.approx(min(0.7, gap.coverage.min() - 0.01))


def test_group_summary_and_motion_groups_figure(gap):
    rule = pd.DataFrame({"participant": ["P01", "P02", "P03"], "group": ["High", "Low", "Low"]})
    by_group = G.group_summary(gap, rule)
    assert len(by_group) == 2 * 2 * 2
    low = by_group[(by_group.group == "Low") & (by_group.predictor == "const-vel") & (by_group.k == 10)].iloc[0]
    src = gap[gap.participant.isin(["P02", "P03"]) & (gap.predictor == "const-vel") & (gap.k == 10)]
    assert low.participants == 2 and low.q4_displacement == pytest.approx(src.q4_displacement.mean())
    fig = G.motion_groups_figure(by_group, 0.1, NAMES, [10, 20], LABELS)
    assert [ax.get_title() for ax in fig.axes] == ["Const-vel", "MonoDepth2 (simulated depth)"]
    ax = fig.axes[0]
    assert len(ax.patches) == 2 * 2 * 2                  # 2 metrics x 2 groups x 2 horizons
    assert {p.get_facecolor()[:3] for p in ax.patches} == {matplotlib.colors.to_rgb(c) for c in GROUP_COLOURS.values()}
    assert set(_legend(fig.axes[-1])) == {"High: Q4 by own score", "Low: Q4 by own score",
                                          "High: Q4 by displacement", "Low: Q4 by displacement"}


def test_motion_groups_figure_with_one_group_only(gap):
    rule = pd.DataFrame({"participant": ["P01", "P02", "P03"], "group": "Low"})
    fig = G.motion_groups_figure(G.group_summary(gap, rule), 0.1)
    assert len(fig.axes[0].patches) == 2 * 2 and len(fig.axes) == 2


def test_quartile_coverage_figure_averages_over_participants(strata):
    fig = G.quartile_coverage_figure(strata, "const-vel", 10, 0.1, LABELS)
    (ax,) = fig.axes
    assert len(ax.patches) == 8 and [len(c.get_offsets()) for c in ax.collections] == [12, 12]
    assert "Const-vel, k = 10" in ax.get_title() and "mean over 3 participant(s)" in ax.get_title()
    assert [p.get_height() for p in ax.patches[:3]] == [1.0, 1.0, 1.0]   # own score: Q1-Q3 covered
    assert _legend(ax) == ["quartiles of own score", "quartiles of displacement"]


@pytest.fixture
def paper():
    rows = [{"table": 1, "metric": "q4_coverage_by_own_score", "participant": p, "predictor": "const-vel",
             "k": k, "value": v} for p, k, v in (("P01", 10, 0.4), ("P02", 10, 0.8), ("P09", 10, 0.5),
                                                 ("P01", 40, 0.5))]
    rows.append({"table": 2, "metric": "q4_coverage_by_own_score", "participant": "", "predictor": "const-vel",
                 "k": 10, "value": 0.9})
    return pd.DataFrame(rows)


def test_reported_table1_keeps_the_participants_and_horizons_here(paper, gap):
    rep = reported_table1(paper, ["P01", "P02", "P03"], [10, 20])
    assert list(rep.participant) == ["P01", "P02"]
    assert list(rep.implied_coverage) == pytest.approx([0.85, 0.95])
    both, compare = compare_reported(rep, gap)
    assert len(both) == len(gap)                          # every reported cell is also here
    row = compare[(compare.predictor == "const-vel") & (compare.k == 10)].iloc[0]
    assert row.reported_q4 == pytest.approx(0.6) and row.implied_coverage_max == pytest.approx(0.95)
    assert row.reproduced_coverage == pytest.approx(gap[(gap.predictor == "const-vel") & (gap.k == 10)].coverage.mean())
    fig = G.reported_figure(rep, gap, 0.1, LABELS, predictor_colours(NAMES))
    left, right = fig.axes
    assert _legend(left) == ["Const-vel"] and len(left.collections[0].get_offsets()) == 2
    assert [t.get_text() for t in right.get_xticklabels()] == ["Const-vel", "MonoDepth2 (simulated depth)"]
    assert _legend(right) == ["paper: 0.75 + 0.25·Q4", "this run: observed c"]


def test_page_quartiles_figure_one_bar_per_predictor_and_quartile(strata):
    fig = GP.page_quartiles_figure(strata, "P02", 20, 0.1, NAMES, LABELS)
    own, disp = fig.axes
    assert len(own.patches) == len(disp.patches) == 8
    assert own.get_title() == "quartiles of the own score" and disp.get_title() == "quartiles of camera displacement"
    assert fig._suptitle.get_text() == "P02, k = 20: coverage per quartile"
    assert _legend(disp) == ["Const-vel", "MonoDepth2 (simulated depth)"]


def test_page_scores_figure_marks_the_threshold_and_the_test_coverage(cell):
    fig = GP.page_scores_figure(cell, unit_mm=0.5, score_unit="scene units of 0.5 mm", labels=LABELS)
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and "scene units of 0.5 mm" in ax.get_xlabel()
    assert _legend(ax) == ["calibration (6 frames)", "test (6 frames)", "CP threshold 6 (≈ 3 mm)"]
    assert ax.get_legend().get_title().get_text() == "test coverage 0.667"
    assert ax.get_title() == "P07, Const-vel, k = 10: scores and the CP threshold"
    plain = GP.page_scores_figure(cell).axes[0]
    assert _legend(plain)[-1] == "CP threshold 6"


def test_page_trajectory_figure_one_panel_per_world_frame(cell):
    fig = GP.page_trajectory_figure(cell, length_scale=1e-3, length_unit="m", shared_frame=True)
    (ax,) = fig.axes
    assert ax.get_title() == "v1, v2: 2 of 6 missed" and ax.get_xlabel() == "x [m]"
    missed = ax.collections[1].get_offsets()
    np.testing.assert_allclose(missed, [[0.8, 0.4], [1.0, 0.5]])    # scaled to metres
    per_video = GP.page_trajectory_figure(cell, shared_frame=False)
    assert [a.get_title() for a in per_video.axes] == ["v1: 1 of 3 missed", "v2: 1 of 3 missed"]
    assert per_video.axes[0].get_xlabel() == "x [COLMAP units]"


def test_summary_markdown_says_what_the_numbers_say(gap, paper):
    text = G.summary_markdown(gap, 0.1, [10, 20], "the synthetic kitchens", "scene units of 0.5 mm", synthetic=True)
    lines = text.splitlines()
    assert len(lines) == 5 and all(ln.startswith("- ") for ln in lines)
    assert "Skipped" not in text and "imply test coverages" not in text
    assert "by at most 0.0100" in text and "(`score_unit_mm` in the set's metadata)." in text
    below = int((gap.q4_displacement < 0.9).sum())
    assert f"{below} of 12 evaluations below 0.90" in text
    rep = reported_table1(paper, ["P01", "P02"], [10])
    text = G.summary_markdown(gap, 0.1, [10, 20], "EPIC", "COLMAP units", failed=["lightglue"], reported=rep)
    assert "Skipped: lightglue." in text and "in COLMAP units." in text
    assert text.splitlines()[-1].endswith("imply test coverages of 0.850–0.950 under the identity.")


# -- page 02 ---------------------------------------------------------------------------------

@pytest.fixture
def anatomy():
    rows = []
    for i, pid in enumerate(("P01", "P02", "P03")):
        for name in NAMES:
            for k in (10, 20):
                rows.append({"participant": pid, "predictor": name, "k": k, "n": 50, "theta_deg_median": 0.5 + i,
                             "centre_err_median": 40.0 + i, "rot_share_median": 1e-4 * (i + 1),
                             "spearman_chordal": 0.9999, "spearman_vector": 0.2 + 0.1 * i,
                             "overlap_chordal": 1.0, "overlap_vector": 0.3 + 0.1 * i,
                             "overlap_rotation_only": 1.0})
    return pd.DataFrame(rows)


@pytest.fixture
def quartiles():
    rows = [{"predictor": name, "k": k, "score": kind, "quartile": q, "mean_displacement": float(q * (j + 1)),
             "n": 10} for name in NAMES for k in (10, 20) for j, kind in enumerate(S.SCORES) for q in (1, 2, 3, 4)]
    return pd.DataFrame(rows)


@pytest.fixture
def geo():
    return pd.DataFrame([{"predictor": name, "k": k, "score": kind, "coverage": 0.9 + 0.01 * j + 0.02 * (k == 20),
                          "q4_own": 0.6 + 0.04 * j} for name in NAMES for k in (10, 20)
                         for j, kind in enumerate(S.SCORES)])


def test_anatomy_summary_aggregates_over_participants(anatomy):
    out = S.anatomy_summary(anatomy)
    assert len(out) == 4 and out.participants.tolist() == [3] * 4
    row = out.iloc[0]
    assert row.theta_deg == 1.5 and row.overlap_vector_min == 0.3 and row.overlap_vector_max == 0.5
    assert row.rho_vector == pytest.approx(0.3)


def test_with_split_and_backend_names_the_split_and_the_backends(geo):
    anchors = pd.DataFrame([{"predictor": name, "k": k, "backend": f"{name}-{k}"} for name in NAMES for k in (10, 20)])
    out = S.with_split_and_backend(geo, anchors, "P06", ["P07", "P08"])
    assert list(out.columns[:3]) == ["split", "predictor", "backend"] and "backend" not in geo
    assert set(out.split) == {"cal=P06 test=P07+P08"}
    assert out.backend.iloc[0] == "const-vel-10" and out.backend.iloc[-1] == "monodepth2-20"
    assert S.table2_caption(0.1, "P06", ["P07", "P08"], "X").startswith(
        r"Cross-participant standard split CP ($\alpha=0.1$; calibration P06, test P07+P08)")


def test_overlap_figure_one_panel_per_predictor(anatomy):
    fig = S.overlap_figure(anatomy, ["P01", "P02", "P03"], NAMES, [10, 20], LABELS)
    assert [ax.get_title() for ax in fig.axes] == ["Const-vel", "MonoDepth2 (simulated depth)"]
    ax = fig.axes[0]
    assert len(ax.collections) == 2 * 2                  # (chordal, vector) x horizons
    assert [t.get_text() for t in fig.axes[-1].get_xticklabels()] == ["P01", "P02", "P03"]   # shared x
    assert _legend(ax) == ["chordal, k=10", "raw vector, k=10", "chordal, k=20", "raw vector, k=20"]
    np.testing.assert_allclose(ax.collections[1].get_offsets()[:, 1], [0.3, 0.4, 0.5])


def test_quartile_displacement_figure_scales_to_the_unit(quartiles):
    fig = S.quartile_displacement_figure(quartiles, 10, "P06", ["P07", "P08"], scale=0.5, unit="mm", labels=LABELS)
    assert [ax.get_title() for ax in fig.axes] == ["quartiles of the geodesic score", "quartiles of the chordal score",
                                                   "quartiles of the raw vector score"]
    assert fig.axes[0].get_ylabel() == "mean true displacement [mm / frame]"
    assert [p.get_height() for p in fig.axes[1].patches[:4]] == [1.0, 2.0, 3.0, 4.0]   # chordal x2, scaled 0.5
    assert fig._suptitle.get_text() == "Test frames of cal P06 / test P07+P08, k = 10"


def test_q4_displacement_ratio(quartiles):
    ratio = S.q4_displacement_ratio(quartiles)
    assert list(ratio.columns) == list(S.SCORES) and len(ratio) == 4
    assert ratio.loc[("const-vel", 10), "geodesic"] == pytest.approx(4 / 2)   # 4 over mean of 1, 2, 3


def test_reported_table2_and_summary(geo, anatomy):
    paper = pd.DataFrame([{"table": "2", "metric": "q4_coverage_by_own_score", "method": f"std-cp/{s}",
                           "setting": "cal P06", "predictor": "const-vel", "k": 10, "value": v}
                          for s, v in (("geodesic", 0.873), ("euclidean", 0.705))])
    compare, setting = S.reported_table2(paper, geo, [10, 20])
    assert setting == "cal P06"
    assert compare.loc[("const-vel", 10), "paper_geodesic_implied_c"] == pytest.approx(0.75 + 0.25 * 0.873)
    assert compare.loc[("monodepth2", 20), "here_vector"] == pytest.approx(0.68)
    assert S.reported_table2(paper.iloc[:0], geo, [10])[1] == "?"
    text = S.summary_markdown(anatomy, geo, "X", "P06", ["P07", "P08"], NAMES, [10, 20], "COLMAP units")
    assert len(text.splitlines()) == 5 and "Skipped" not in text
    assert "cross split cal P06 / test P07+P08" in text and "(centre error in COLMAP units)" in text
    assert "Cross split coverage (geodesic): 0.900–0.920; raw vector: 0.920–0.940." in text
    assert "Skipped: sift." in S.summary_markdown(anatomy, geo, "X", "P06", ["P07"], NAMES, [10], "u", ["sift"])


def test_the_summary_says_what_the_paper_weights_and_the_balanced_weight_bound():
    import pandas as pd

    from egocp.study.pages.scores import balanced_lines

    anatomy = pd.DataFrame({"rot_share_median": [2e-6, 5e-6]})
    geo = pd.DataFrame({"score": ["geodesic", "balanced", "geodesic", "balanced"], "coverage": [0.95, 0.9, 0.93, 0.91],
                        "radius_deg": [180.0, 31.7, 180.0, 99.0], "overlap_with_geodesic": [1.0, 0.62, 1.0, 0.7],
                        "w_rot": [1.0, 4.0e4, 1.0, 9.0e4]})
    first, second = balanced_lines(anatomy, geo, "P06")
    assert "in effect, the centre distance" in first and "in 2 of 2 cells" in first
    assert "l = 200–300" in second and "rotation bound 31.7–99.0 deg" in second and "P06" in second
    assert balanced_lines(anatomy, geo[geo.score == "geodesic"], "P06") == []
    assert "dominated by" in balanced_lines(anatomy.assign(rot_share_median=0.05), geo, "P06")[0]
