"""The figures of section 03 (egocp.study.pages.adaptive) and its findings, notes and sentences
(egocp.study.pages.adaptive_summary, .adaptive_notes, .table3_text), on small hand-made data."""

from __future__ import annotations

from types import SimpleNamespace

import io
import json
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402

from egocp.study.pages import adaptive as plots  # noqa: E402
from egocp.study.pages import adaptive_notes as notes, adaptive_summary as summary, table3_text as table3  # noqa: E402
from egocp.study.streams import online_stream  # noqa: E402
from egocp.study.training_record import ModelRow, training_table  # noqa: E402

METHODS = ["std-cp", "bridge", "kinematic", "stage1", "mondrian", "oracle", "leaky"]
SPLITS = {"cal-P06": ("P06", ("P07", "P08")), "cal-P10": ("P10", ("P06", "P07"))}
HORIZONS = [10, 20]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def adaptive_rows(coverage=0.9) -> pd.DataFrame:
    """A stand-in for adaptive_table: every split, predictor, k and method."""
    rows = []
    for s in SPLITS:
        for p in ("const-vel", "lightglue"):
            for k in HORIZONS:
                for j, m in enumerate(METHODS):
                    rows.append({"split": s, "predictor": p, "k": k, "method": m, "coverage": coverage,
                                 "q4_own": 0.6 + 0.01 * j, "q4_sigma": 0.7, "radius_median": 10.0 + j,
                                 "radius_deg_median": 180.0, "radius_trans_median": 10.0 * (j + 1) + k,
                                 "note": ""})
    return pd.DataFrame(rows)


def regions_rows(n=40, seed=0) -> pd.DataFrame:
    """A stand-in for adaptive_regions: every method on n test frames."""
    rng = np.random.default_rng(seed)
    score = rng.gamma(2.0, 10.0, n)
    bridge = score * rng.uniform(0.5, 2.0, n)
    out = []
    for m in METHODS:
        sigma = {"oracle": score, "leaky": score + rng.normal(0, 1, n), "std-cp": np.full(n, np.nan),
                 "mondrian": np.full(n, np.nan)}.get(m, bridge)
        out.append(pd.DataFrame({"method": m, "score_geodesic": score, "bridge_sigma": bridge, "sigma": sigma,
                                 "radius_trans": np.where(np.isnan(sigma), 20.0, sigma),
                                 "covered": rng.uniform(size=n) < 0.9}))
    return pd.concat(out, ignore_index=True)


def history(epochs=12, best=7) -> dict:
    losses = list(np.linspace(1.0, 0.2, epochs))
    return {"train_loss": [x + 0.1 for x in losses], "val_loss": losses[:best + 1] + [losses[best] + 0.01] *
            (epochs - best - 1), "best_epoch": best}


def model_row(label, epochs, max_epochs=60, rows=1000, batch=64, loss="mse"):
    reg = SimpleNamespace(history=history(epochs, best=epochs - 2),
                          config=SimpleNamespace(max_epochs=max_epochs, val_fraction=0.2, batch_size=batch, loss=loss))
    return ModelRow(label.lower(), label, "features", "log score", rows, reg)


# ----------------------------------------------------------------------------- figures

def test_training_figure_has_one_log_panel_per_model_with_the_best_epoch_marked():
    fig = plots.training_figure({"Stage 1\nemb": history(), "Bridge\nkin": history(20, 5)}, "trained on P01")
    axes = fig.axes
    assert len(axes) == 2 and fig._suptitle.get_text() == "trained on P01"
    assert [ax.get_title() for ax in axes] == ["Stage 1\nemb", "Bridge\nkin"]
    assert all(ax.get_yscale() == "log" for ax in axes)
    assert axes[0].get_ylabel() == "loss of log score (MSE; pinball for quantile)" and axes[1].get_ylabel() == ""
    labels = [t.get_text() for t in axes[1].get_legend().get_texts()]
    assert labels == ["train (dropout on)", "validation (last 20%)", "best epoch 6"]
    train = axes[1].lines[0]
    assert len(train.get_xdata()) == 20 and train.get_xdata()[0] == 1


def test_sigma_quartile_figure_draws_a_bar_per_method_and_quartile():
    quart = pd.DataFrame([{"method": m, "quartile": q, "coverage": 0.8 + 0.02 * q}
                          for m in METHODS for q in range(1, 5)])
    fig = plots.sigma_quartile_figure(quart, METHODS, 0.1, "a title")
    (ax,) = fig.axes
    assert len(ax.patches) == 4 * len(METHODS)
    assert [t.get_text() for t in ax.get_xticklabels()] == plots.QUARTILE_LABELS
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "oracle (upper bound)" in labels and "leaky (ablation)" in labels and "bridge" in labels
    target = [ln for ln in ax.lines if list(ln.get_ydata()) == [0.9, 0.9]]
    assert target, "the 1 - alpha line"
    assert ax.get_title() == "a title" and ax.get_ylim() == (0, 1.05)
    bridge = [p for p in ax.patches if p.get_facecolor()[:3] == matplotlib.colors.to_rgb("tab:red")]
    assert len(bridge) == 4


def test_region_sizes_figure_bars_per_cell_and_a_quartile_curve_per_method():
    a = adaptive_rows()
    sizes = a[a.predictor == "const-vel"]
    cells = [(s, k) for s in SPLITS for k in HORIZONS]
    fig = plots.region_sizes_figure(sizes, regions_rows(), METHODS, cells, "scene units", "const-vel",
                                    "cal-P06, k = 10", "image-stats")
    left, right = fig.axes
    assert len(left.patches) == len(cells) * len(METHODS)
    assert left.get_ylabel() == "median translation radius [scene units]" and left.get_yscale() == "log"
    assert [t.get_text() for t in left.get_xticklabels()] == [f"{s}\nk={k}" for s, k in cells]
    heights = sorted(p.get_height() for p in left.patches)
    assert heights[0] == 20.0 and heights[-1] == 10.0 * len(METHODS) + 20
    assert len(right.lines) == len(METHODS) and all(len(ln.get_xdata()) == 4 for ln in right.lines)
    assert right.get_title() == "cal-P06, k = 10: radius by sigma quartile"
    std = right.lines[0].get_ydata()
    assert np.allclose(std, 20.0)                                   # flat: one radius for every frame
    assert "image-stats" in fig._suptitle.get_text()


def test_aci_stream_figure_marks_video_boundaries_and_skips_infinite_radii():
    T = 30
    covered = {name: np.arange(T) % 10 != 0 for name in ("fixed", "normalized", "ACI", "ACI n")}
    aci = np.full(T, 5.0)
    aci[:3] = np.inf
    videos = np.array(["v1"] * 10 + ["v2"] * 20)
    fig = plots.aci_stream_figure(covered, np.linspace(1, 9, T), np.full(T, 6.0), aci, np.full(T, 4.0), videos,
                                  0.1, 10, "scene units", "top title", "figure title")
    top, bottom = fig.axes
    assert top.get_title() == "top title" and fig._suptitle.get_text() == "figure title"
    assert [t.get_text() for t in top.get_legend().get_texts()] == [f"{m}: 0.900" for m in covered]
    boundaries = [ln for ln in bottom.lines if ln.get_linestyle() == ":"]
    assert [list(ln.get_xdata()) for ln in boundaries] == [[10, 10]]
    aci_line = next(ln for ln in bottom.lines if ln.get_label() == "ACI")
    assert np.isnan(aci_line.get_ydata()[:3]).all() and np.isfinite(aci_line.get_ydata()[3:]).all()
    assert bottom.get_yscale() == "log" and bottom.get_ylabel() == "radius / score [scene units]"
    assert top.get_ylabel() == "rolling coverage (10 frames)"


@pytest.mark.parametrize("unit_mm", [0.5, None])
def test_tube_figure_draws_circles_for_a_subsample_in_metres_where_the_unit_is_known(unit_mm):
    M = 140
    rng = np.random.default_rng(1)
    traj = np.cumsum(rng.normal(0, 100, (200, 3)), axis=0)
    pred = traj[:M] + rng.normal(0, 5, (M, 3))
    covered = np.arange(M) % 4 != 0
    fig = plots.tube_figure(traj, pred, traj[10:M + 10], np.full(M, 20.0), covered, "scene units", unit_mm,
                            "v01: regions", "image-stats")
    (ax,) = fig.axes
    circles = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(circles) == 2 and sum(len(c.get_paths()) for c in circles) == 70   # 1 anchor in 2
    assert "1 anchor in 2 drawn" in ax.get_title() and ax.get_title().startswith("v01: regions")
    assert ("(10 mm)" in ax.get_title()) == (unit_mm is not None)
    assert ax.get_xlabel() == ("x [m]" if unit_mm else "x")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "prediction, covered (105 of 140 anchors)" in labels and "prediction, missed (35 of 140 anchors)" in labels
    scale = unit_mm * 1e-3 if unit_mm else 1.0
    assert np.allclose(ax.lines[0].get_xdata(), traj[:, 0] * scale)


def test_reported_figure_pairs_the_paper_with_this_run():
    compare = pd.DataFrame([{"split": s, "predictor": "const-vel", "k": k, "method": m, "paper_coverage": 0.9,
                             "paper_q4_own": 0.7, "here_coverage": 0.88, "here_q4_own": 0.6}
                            for s in SPLITS for m in ("bridge", "std-cp") for k in HORIZONS])
    fig = plots.reported_figure(compare, 0.1, "reported vs here")
    left, right = fig.axes
    assert len(left.patches) == 2 * len(compare) and len(right.patches) == 2 * len(compare)
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert labels == ["paper (EPIC-Fields)", "here, bridge", "here, std-cp"]
    assert len(left.get_xticks()) == len(compare) and right.get_title() == "Q4 by own score"


# ----------------------------------------------------------------------------- analyses and text

def test_focus_cell_prefers_the_papers_cell_and_refuses_an_empty_one():
    assert summary.focus_cell(SPLITS, ["lightglue", "const-vel"], [10, 20]) == ("cal-P06", "const-vel", 10)
    assert summary.focus_cell(["cal-P10"], ["lightglue"], [20]) == ("cal-P10", "lightglue", 20)
    a = adaptive_rows()
    assert summary.focus_cell(SPLITS, ["const-vel"], HORIZONS, a) == ("cal-P06", "const-vel", 10)
    # a note that is not about missing anchors (an unbounded weighted region) does not refuse the cell
    a.loc[(a.split == "cal-P06") & (a.predictor == "const-vel") & (a.k == 10), "note"] = \
        "weighted: unbounded region for 2 of 300 test frames"
    assert summary.focus_cell(SPLITS, ["const-vel"], HORIZONS, a) == ("cal-P06", "const-vel", 10)
    a.loc[(a.split == "cal-P06") & (a.predictor == "const-vel") & (a.k == 10), "note"] = "no calibration anchors"
    with pytest.raises(ValueError, match="const-vel at k=10 has no anchors on one side of cal-P06"):
        summary.focus_cell(SPLITS, ["const-vel"], HORIZONS, a)


def test_the_data_and_backbone_notes():
    assert notes.backbone_text("image-stats") == "handcrafted image statistics, image-stats (not DINOv2)"
    assert notes.backbone_text("dinov2-vits14") == "DINOv2 ViT-S/14 embeddings"
    assert notes.backbone_report("image-stats", "no weights").startswith("note: no weights; ")
    assert notes.backbone_report("x") == "Stage 1 backbone: x (x)"
    note = notes.data_note("/d", {"P01": 10, "P06": 12}, "COLMAP units", False)
    assert note == "2 participant(s) from /d; registered frames: P01 10, P06 12\nlengths, scores and radii in COLMAP units"


def test_the_undertrained_warning_and_the_training_note():
    rows = [model_row("Stage 1", 60), model_row("Bridge", 20)]
    # the stored table (CSV) gives the same warnings as the in-memory one
    stored = pd.read_csv(io.StringIO(training_table(rows).to_csv(index=False)))
    late = notes.undertrained(stored)
    assert list(late) == ["Stage 1"]                                 # only the one that ran max_epochs
    assert "about 780 gradient steps on 1000 rows, batch 64" in late["Stage 1"]   # 60 * ceil(800 / 64)
    facts = {"source": "P01", "n_source": 2000, "k": 10, "n_stage1": 1000, "sigma_floor": 1.234, "seconds": 12.3,
             "stage1_batch_size": 64, "bridge_batch_size": 128}
    note = notes.training_note(facts, stored, "scene units").splitlines()
    assert note[0].startswith("source P01: 2000 const-vel anchors at k=10, 1000 with embeddings; sigma floor 1.23")
    assert "Bridge 128" in note[0] and note[1].startswith("warning: Stage 1: validation loss") and len(note) == 2


def test_method_pivots_show_every_split_and_predictor_as_text_cells():
    a = adaptive_rows()
    out = list(table3.method_pivots(a, SPLITS, {"const-vel": "const-vel", "lightglue": "kornia"}, METHODS))
    assert len(out) == 4
    heading, pivot = out[1]
    assert heading == "**cal-P06** (calibration P06, test P07, P08), lightglue [kornia]: coverage / q4_own / q4_sigma"
    assert list(pivot.index) == METHODS and list(pivot.columns) == ["k=10", "k=20"]
    assert pivot.loc["bridge", "k=20"] == "0.900 / 0.610 / 0.700"


def test_table3_caption_names_the_setting():
    cap = table3.table3_caption(0.1, "the synthetic kitchens", 600, {"P06": 590, "P07": 598}, "P01",
                                 "image-stats", {"Const-vel": "const-vel"}, 8, ["lightglue"])
    assert cap.startswith(r"Adaptive CP across participants ($\alpha=0.1$) on the synthetic kitchens, 600 frames")
    assert "(590--598 registered)" in cap and "every 8th frame" in cap and "Const-vel = const-vel" in cap
    assert "upper bound" in cap and "ablation" in cap and cap.endswith("Skipped predictors: lightglue.")
    assert "trained on P01 only" in cap                              # no pooled participants
    epic = table3.table3_caption(0.1, "EPIC", "all", None, "P01", "DINOv2", {}, 8, pooled=["P02", "P03"])
    assert "all frames per participant. Difficulty" in epic and "Skipped" not in epic
    # the pooled, quantile and weighted rows learnt from more than the source: the caption says so
    assert "only" not in epic and "(pooled, quantile and weighted: P01 and P02, P03)" in epic


def test_the_captioner_and_the_note_read_the_stored_stage():
    stored = SimpleNamespace(
        data={"label": "the synthetic kitchens", "synthetic": True, "frames_of": {"P06": 590, "P07": 598},
              "root": "/d", "unit": "scene units of 0.5 mm"},
        labels={"monodepth2": "MonoDepth2 (simulated depth)"}, backends={"monodepth2": "simulated", "const-vel": "cv"},
        skipped={"lightglue": "no weights"}, record={"pooled": ["P02"], "seconds": {"models": 12.4, "regions": 3.0}},
        regions=pd.DataFrame({"x": range(7)}))
    cap = table3.table3_captioner(stored, 0.1, 600, "P01", "DISK", 8)(["monodepth2", "const-vel"])
    assert "MonoDepth2 (simulated depth) = simulated; const-vel = cv" in cap and "(590--598 registered)" in cap
    assert "P01 and P02" in cap and cap.endswith("Skipped predictors: lightglue.")
    assert "whole space" not in cap                       # no stored table: nothing to say about it
    stored.table = pd.DataFrame({"predictor": ["const-vel"] * 3 + ["lightglue"], "method": ["weighted", "weighted",
                                 "std-cp", "weighted"], "unbounded_fraction": [0.005, 0.12, 0.0, 0.6]})
    cap = table3.table3_captioner(stored, 0.1, 600, "P01", "DISK", 8)(["monodepth2", "const-vel"])
    assert ("weighted's region is the whole space for 0.5--12.0% of the test frames (counted as covered, and as "
            "infinite in its median radius).") in cap and "std-cp's" not in cap      # lightglue's 60% is not shown
    note = notes.stored_note(stored).splitlines()
    assert note[0] == "2 participant(s) from /d; registered frames: P06 590, P07 598"
    assert note[-1] == "stored adaptive stage: 7 region rows; computed in models 12 s, regions 3 s"


def _rank_table():
    from egocp.study.uncertainty import sigma_rank_table

    rows = regions_rows(400).assign(split="cal-P06", predictor="const-vel", k=10, score="geodesic", role="test",
                                    video="v", anchor=lambda d: d.groupby("method").cumcount())
    rows["score_value"] = rows["score_geodesic"]
    rng = np.random.default_rng(5)
    speed = rows[rows.method == "oracle"].assign(method="speed")
    speed["sigma"] = speed["score_value"] * rng.uniform(0.2, 5.0, len(speed))
    cal = rows.assign(role="calibration")
    return sigma_rank_table(pd.concat([rows, speed, cal], ignore_index=True))


def test_sigma_ranks_read_the_stored_table_and_the_sentences_follow_its_intervals():
    table = _rank_table()
    ranks = summary.sigma_ranks(table, ("cal-P06", "const-vel", 10))
    assert list(ranks["sigma from"]) == [m for m in summary.RANKED_METHODS if m in set(table.method)]
    rho = ranks.set_index("sigma from")["spearman with test score"]
    assert rho["oracle"] == pytest.approx(1.0) and rho["leaky"] > rho["bridge"]
    assert (ranks.frames == 400).all() and ranks["95% interval"].str.startswith("[").all()
    lines = summary.rank_sentences(table, ("cal-P06", "const-vel", 10))
    # the bridge's sigma (score times a factor in 0.5-2) ranks better than speed's (0.2-5)
    assert "bridge (rho" in lines[0] and "ranks them better than it" in lines[0]
    leak = lines[1]
    assert "recommended causal sigma (picked on the calibration frames: " in leak and "ranks them better, as a model" in leak
    assert summary.rank_sentences(table[table.method != "speed"], ("cal-P06", "const-vel", 10)) == []


def _anchors():
    return pd.DataFrame({"participant": "P07", "video": ["v1"] * 3 + ["v2"] * 2, "predictor": "const-vel",
                         "k": 10, "anchor": [2, 0, 1, 0, 1], "true_cx": [2.0, 0.0, 1.0, 5.0, 6.0],
                         "true_cy": 0.0, "true_cz": 0.0, "pred_cx": 9.0, "pred_cy": 0.0, "pred_cz": 0.0})


def test_the_tube_is_the_furthest_video_with_the_region_of_each_of_its_anchors():
    stream = {"vid": np.array(["v1", "v1", "v1", "v2", "v2"]), "score": np.array([1.0, 2.0, 500.0, 1.0, 1.0]),
              "sigma": np.array([1.0, 2.0, 1.0, 1.0, 1.0]), "pred_c": np.arange(15.0).reshape(5, 3),
              "true_c": -np.arange(15.0).reshape(5, 3)}
    cal = {"score": np.arange(1.0, 101.0), "sigma": np.ones(100)}
    t = summary.tube(_anchors(), cal, stream, "P07", 0.1)
    assert t["video"] == "v1"                                   # 2 units of path against v2's 1
    assert t["path"][:, 0].tolist() == [0.0, 1.0, 2.0] and t["pred"].tolist() == stream["pred_c"][:3].tolist()
    assert t["radius"][1] == pytest.approx(2 * t["radius"][0]) and t["covered"].tolist() == [True, True, False]


def summary_text(rho: dict, rows=()):
    ranks = pd.DataFrame({"sigma from": list(rho), "spearman with test score": list(rho.values()), "frames": 10})
    rng = np.random.default_rng(0)
    on = online_stream(rng.gamma(2, 1, 100), np.ones(100), rng.gamma(2, 1, 50), np.ones(50), 0.1, 0.01, 20)
    return summary.summary_lines(adaptive_rows(), ranks, on, data_label="synthetic", source="P01", splits=SPLITS,
                                 backends={"const-vel": "const-vel"}, horizons=HORIZONS, skipped=["sift"],
                                 backbone="image-stats", backbone_note=None, focus=("cal-P06", "const-vel", 10),
                                 unit="scene units", stream_participant="P07",
                                 training=training_table(list(rows)))


def test_summary_says_what_the_leak_bought_and_whether_the_bridge_ranks():
    leak = summary_text({"stage1": 0.2, "bridge": 0.5, "kinematic": 0.4, "oracle": 1.0, "leaky": 0.8})
    text = "\n".join(leak)
    assert leak[0].startswith("- Data: synthetic; source P01; splits cal-P06 (test P07+P08)")
    assert leak[0].endswith("horizons [10, 20]. Skipped: sift.")
    assert leak[1] == "- Stage 1 backbone: image-stats."
    assert "leakage ablation" not in text            # without the stored rank table no comparison is claimed
    assert "hardly ranks" not in text and "Early stopping" not in text
    assert sum(line.startswith("- cal-") for line in leak) == len(SPLITS) * len(HORIZONS)
    assert "- cal-P10, const-vel, k=20 (coverage/q4_own/q4_sigma, median radius scene units): std-cp " \
           "0.900/0.600/0.700 (r 30)" in text
    assert "Rotation extents of the median regions: 180 deg" in text and "- Online (P07, 50 anchors)" in text

    no_leak = "\n".join(summary_text({"stage1": 0.2, "bridge": 0.1, "kinematic": 0.25, "oracle": 1.0, "leaky": 0.2},
                                     rows=[model_row("Bridge", 60)]))
    assert "The Bridge's sigma hardly ranks the test errors (rho = 0.10)" in no_leak
    assert "Early stopping never triggered (validation loss still improving) for: Bridge" in no_leak


def test_the_rank_figure_shows_every_sigma_with_intervals_and_the_learning_curve():
    table = _rank_table()
    learning = pd.DataFrame({"split": "cal-P06", "predictor": "const-vel", "k": 10,
                             "model": ["speed", "loglinear", "loglinear"], "train_rows": [0, 50, 500],
                             "spearman": [0.6, 0.3, 0.62], "spearman_lo": [0.55, 0.2, 0.58],
                             "spearman_hi": [0.65, 0.4, 0.66], "n_test": 400, "block_frames": 100})
    fig = plots.rank_figure(table, learning, "const-vel", summary.RANKED_METHODS)
    left, right = fig.axes[:2]
    shown = [t.get_text() for t in left.get_yticklabels()]
    assert shown == [plots.method_label(m) for m in summary.RANKED_METHODS if m in set(table.method)]   # top down
    assert right.get_xscale() == "log" and len(right.patches) == 1           # the speed band
    assert len(plots.rank_figure(table, pd.DataFrame(), "const-vel").axes) == 1
    plt.close("all")


def test_the_method_table_is_read_from_the_stored_provenance():
    import json

    prov = {"std-cp": [{"inputs": "none", "trained_on": [], "training_rows": 0}],
            "pooled": [{"inputs": "kin", "trained_on": ["P01", "P01", "P02"], "training_rows": 900},
                       {"inputs": "kin", "trained_on": ["P01", "P02"], "training_rows": 300}],
            "loglinear": [{"inputs": "power law", "trained_on": ["P01"], "training_rows": 532}]}
    regions = pd.DataFrame([{"method": m, "provenance": json.dumps(d)} for m, ds in prov.items() for d in ds for _ in range(2)])
    table = summary.method_table(regions)
    assert list(table.method) == ["std-cp", "loglinear", "pooled"]                  # the table's order
    row = table.set_index("method")
    assert row.loc["pooled", "trained on"] == "P01, P02" and row.loc["pooled", "training rows"] == "300-900"
    assert row.loc["std-cp", "trained on"] == "nothing (no training)" and row.loc["loglinear", "training rows"] == "532"
    assert row.loc["loglinear", "what it is"].startswith("normalized CP, sigma = a power law")
