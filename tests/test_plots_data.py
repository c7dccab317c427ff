"""egocp.study.pages.data: the figures and sentences of the data page, drawn from small tables."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

from egocp.data import Participant, Video  # noqa: E402
from egocp.data.synthetic import default_kitchen  # noqa: E402
from egocp.geometry import Poses, so3_exp  # noqa: E402
from egocp.study.pages import GROUP_COLOURS  # noqa: E402
from egocp.study.dataset import first_video_paths  # noqa: E402
from egocp.study.pages import data as plots  # noqa: E402
from egocp.study.pages import data_frames as F, data_motion as M  # noqa: E402

GROUPS = {"P01": "High", "P02": "Low", "P03": "High"}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _video(vid, n, step_mm=10.0, first=1):
    frames = np.arange(first, first + n)
    R = so3_exp(np.zeros((n, 3)))
    c = np.column_stack([frames * step_mm, 2.0 * frames * step_mm, np.zeros(n)])
    return Video(vid, frames, Poses(R, c))


def _dataset():
    return {pid: Participant(pid, [_video(f"{pid}_01", 30 * (i + 1)), _video(f"{pid}_02", 10)])
            for i, pid in enumerate(GROUPS)}


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def _legend_labels(legend):
    return [t.get_text() for t in legend.get_texts()]


# -- loading and trajectories ----------------------------------------------------------------

def test_overview_and_source_sentence():
    table = plots.overview_table(_dataset(), GROUPS, {"P01_01": 40})
    assert table.participant.tolist() == ["P01", "P02", "P03"]
    assert table.videos.tolist() == [2, 2, 2]
    assert table["registered frames"].tolist() == [40, 70, 100]
    assert table["video frames"].iloc[0] == 40 + 10                   # the known length, then the last frame
    meta = {"generator_version": "7"}
    assert plots.source_sentence("/d", meta, 1.0) == "synthetic data from /d; generator 7, one scene/score unit = 1 mm"
    assert plots.source_sentence("/d", None).startswith("EPIC-Fields data from /d; lengths in COLMAP units")


def test_trajectories_figure_one_panel_per_participant_over_the_kitchen():
    paths = first_video_paths(_dataset(), length_scale=1e-3)
    fig = M.trajectories_figure(paths, GROUPS, default_kitchen(), "m", fps=30.0)
    panels = [ax for ax in fig.axes if ax.axison]
    assert len(fig.axes) == 3 and len(panels) == 3                   # one row of three, none hidden
    assert [ax.get_title() for ax in panels] == ["P01_01 (High, 1 s)", "P02_01 (Low, 2 s)", "P03_01 (High, 3 s)"]
    assert panels[0].get_xlabel() == "x [m]" and panels[0].get_ylabel() == "y [m]"
    path = panels[1].lines[-2]                                        # the path, then the start dot
    assert to_rgba(path.get_color()) == to_rgba(GROUP_COLOURS["Low"])
    np.testing.assert_allclose(path.get_xydata()[0], [0.01, 0.02])
    assert len(panels[0].patches) == 1 + len(default_kitchen().boxes)  # the room and every box
    assert _legend_labels(fig.legends[0]) == ["High group", "Low group", "start", "station"]


def test_trajectories_figure_without_a_kitchen_hides_unused_panels():
    data = {f"P{i:02d}": Participant(f"P{i:02d}", [_video(f"P{i:02d}_01", 5)]) for i in range(1, 6)}
    fig = M.trajectories_figure(first_video_paths(data), {}, None, "COLMAP units", share=False)
    assert len(fig.axes) == 8 and sum(ax.axison for ax in fig.axes) == 5
    assert not fig.axes[0].patches
    assert _legend_labels(fig.legends[0]) == ["High group", "Low group", "start"]
    assert fig.axes[0].get_xlabel() == "x [COLMAP units]"


# -- speeds, motion, coverage ----------------------------------------------------------------

def test_speeds_figure_boxes_follow_the_participant_order_and_groups():
    speeds = pd.DataFrame({"participant": ["P01"] * 5 + ["P02"] * 5,
                           "speed_m_s": np.r_[np.full(5, 1.0), np.full(5, 0.2)],
                           "angular_deg_s": np.r_[np.arange(5.0) * 100, np.arange(5.0)]})
    fig = M.speeds_figure(speeds, ["P02", "P01"], GROUPS, speed_unit="m/s")
    top, bottom = fig.axes
    assert top.get_ylabel() == "translational speed [m/s]" and bottom.get_ylabel() == "angular speed [deg/s]"
    assert [t.get_text() for t in bottom.get_xticklabels()] == ["P02", "P01"]
    boxes = [p for p in top.patches]
    assert [b.get_facecolor()[:3] for b in boxes] == [to_rgba(GROUP_COLOURS[g])[:3] for g in ("Low", "High")]
    medians = [ln.get_ydata()[0] for ln in top.lines if ln.get_color() == "k"]
    assert medians == [0.2, 1.0]
    assert "300 deg/s" in _texts(fig) and any(list(ln.get_ydata()) == [300, 300] for ln in bottom.lines)


def _motion(real=True):
    rows = [{"source": "P01", "group": "High", "angular_median": 30.0, "angular_p90": 60.0,
             "cv_rot_median_10": 2.0, "cv_rot_median_20": 5.0},
            {"source": "P02", "group": "Low", "angular_median": 8.0, "angular_p90": 20.0,
             "cv_rot_median_10": 0.5, "cv_rot_median_20": 1.0}]
    if real:
        rows.append({"source": "TUM fr1/xyz (handheld)", "group": "real", "angular_median": 20.0, "angular_p90": 40.0,
                     "cv_rot_median_10": 1.0, "cv_rot_median_20": 3.0})
    return pd.DataFrame(rows)


def test_real_motion_figure_bars_and_horizon_lines():
    fig = M.real_motion_figure(_motion(), [10, 20])
    bars, lines = fig.axes
    heights = [p.get_height() for c in bars.containers for p in c]
    assert heights == [60.0, 20.0, 40.0, 30.0, 8.0, 20.0]             # p90 then median, per source
    assert [t.get_text() for t in bars.get_xticklabels()] == ["P01", "P02", "TUM fr1/xyz"]
    assert [ln.get_ydata().tolist() for ln in lines.lines] == [[2.0, 5.0], [0.5, 1.0], [1.0, 3.0]]
    assert [ln.get_linewidth() for ln in lines.lines] == [0.8, 0.8, 1.5]
    assert _legend_labels(lines.get_legend()) == ["TUM fr1/xyz (handheld)"]
    assert M.real_motion_figure(_motion(real=False), [10, 20]).axes[1].get_legend() is None


def test_displacement_coverage_figure_one_panel_per_horizon():
    cov = pd.DataFrame([{"source": s, "k": k, "marginal": 0.9, "n_anchors": 100,
                         "Q1": 0.95, "Q2": 0.93, "Q3": 0.9, "Q4": q4}
                        for s, q4 in [("synthetic High", 0.8), ("fr1/xyz", 0.85)] for k in (10, 30)])
    fig = M.displacement_coverage_figure(cov, horizons=(10, 30))
    assert [ax.get_title() for ax in fig.axes] == ["k = 10", "k = 30"]
    high, real = fig.axes[0].lines[:2]
    assert to_rgba(high.get_color()) == to_rgba(GROUP_COLOURS["High"]) and high.get_linestyle() == "-"
    assert real.get_color() == "k" and real.get_linestyle() == "--"
    assert high.get_ydata()[-1] == 0.8
    assert fig.axes[1].get_legend() is not None and fig.axes[0].get_legend() is None


# -- fallbacks and checks --------------------------------------------------------------------

def test_fallback_causes_figure_stacks_the_visual_predictors_causes_in_percent():
    index = pd.MultiIndex.from_tuples([("const-vel", 10), ("lightglue", 10), ("lightglue", 30)], names=["predictor", "k"])
    by_cause = pd.DataFrame({"fallback": [0.0, 0.3, 0.5], "few_matches": [0.0, 0.1, 0.2],
                             "few_inliers": [0.0, 0.2, 0.3]}, index=index)
    fig = plots.fallback_causes_figure(by_cause)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["lightglue\nk=10", "lightglue\nk=30"]
    assert _legend_labels(ax.get_legend()) == ["few_matches", "few_inliers"]
    tops = [p.get_y() + p.get_height() for p in ax.patches]
    np.testing.assert_allclose(tops, [10, 20, 30, 50])               # second cause sits on the first
    assert ax.get_ylabel() == "fallbacks [% of anchors]"


def _checks(fail=True):
    return pd.DataFrame([{"check": "motion", "subject": "P01", "value": 30.0, "target": "15-45", "ok": True},
                         {"check": "motion", "subject": "P02", "value": 50.0, "target": "4-20", "ok": not fail},
                         {"check": "order", "subject": "all", "value": float("nan"), "target": "-", "ok": None}])


def test_checks_sentence_and_view_count_only_false_as_failed():
    assert plots.checks_sentence(_checks()) == "2 of 3 checks pass; 1 fail:"
    assert plots.checks_view(_checks()).subject.tolist() == ["P02"]
    assert plots.checks_sentence(_checks(fail=False)) == "3 of 3 checks pass"
    view = plots.checks_view(_checks(fail=False))
    assert view.index.tolist() == ["motion", "order"] and view["size"].tolist() == [2, 1]


# -- the motion-group rule -------------------------------------------------------------------

def _rule():
    return pd.DataFrame({"participant": ["P01", "P02", "P03"], "n_scores": [10, 10, 10],
                         "median_calibration_score": [90.0, 20.0, 40.0], "group": ["High", "Low", "Low"]})


def test_motion_group_table_and_figure_mark_disagreement():
    table = plots.motion_group_table(_rule(), GROUPS)
    assert table.agree.tolist() == [True, True, False]
    assert plots.agreement_sentence(table) == ("rule agrees with the metadata for 2 of 3 participants; "
                                               "disagrees for ['P03']")
    assert plots.agreement_sentence(table[table.agree]) == "rule agrees with the metadata for 2 of 2 participants"
    fig = plots.motion_groups_figure(table, threshold=50.0)
    ax = fig.axes[0]
    assert [p.get_height() for p in ax.patches] == [90.0, 20.0, 40.0]
    assert [p.get_hatch() for p in ax.patches] == [None, None, "//"]
    assert ax.patches[2].get_facecolor()[:3] == to_rgba(GROUP_COLOURS["High"])[:3]  # the metadata's group
    assert "rule: High if > 50" in _texts(fig)
    assert ax.get_ylim() == pytest.approx((0, 1.3 * 90.0))
    assert _legend_labels(ax.get_legend()) == ["High (metadata)", "Low (metadata)"]


# -- frames ----------------------------------------------------------------------------------

def _sharp():
    return pd.DataFrame({"video": ["P01_01", "P01_02"], "frame": [5, 9], "angular_deg_s": [12.4, 250.0],
                         "sharpness": [800.0, 20.0]})


def test_frame_grid_figure_titles_each_frame_with_speed_and_sharpness():
    images = [np.zeros((8, 12, 3), np.uint8), np.full((8, 12, 3), 255, np.uint8)]
    fig = F.frame_grid_figure(_sharp(), images, "P01: two frames")
    assert len(fig.axes) == 2
    assert fig.axes[0].get_title() == "P01_01 frame 5\n12 deg/s, sharpness 800"
    assert fig.axes[1].images[0].get_array().shape == (8, 12, 3)
    assert fig._suptitle.get_text() == "P01: two frames"


def test_sharpness_and_depth_figures():
    fig = F.sharpness_figure(_sharp(), "P01", "High")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and ax.get_title() == "P01: image sharpness vs head rotation speed"
    np.testing.assert_allclose(ax.collections[0].get_offsets(), [[12.4, 800.0], [250.0, 20.0]])
    fig = F.depth_figure(np.zeros((4, 6, 3), np.uint8), np.linspace(0.5, 4.0, 24).reshape(4, 6), "P01_01 frame 5")
    rgb, depth, bar = fig.axes
    assert rgb.get_title() == "P01_01 frame 5: RGB" and depth.get_title() == "P01_01 frame 5: z-depth"
    assert bar.get_ylabel() == "depth [m]"
    assert depth.images[0].get_clim() == pytest.approx((0.5, 4.0))


# -- gaps ------------------------------------------------------------------------------------

def test_gaps_per_participant_and_figure():
    gaps = pd.DataFrame({"participant": ["P02", "P02", "P01"], "video": ["P02_01", "P02_02", "P01_01"],
                         "n_frames": [100, 100, 50], "n_missing": [10, 30, 5], "n_holes": [2, 3, 1]})
    per = F.gaps_per_participant(gaps)
    assert per.index.tolist() == ["P02", "P01"]                       # order of appearance
    np.testing.assert_allclose(per.missing_fraction, [0.2, 0.1])
    holes = pd.DataFrame({"participant": ["P02", "P02", "P01"], "length": [3, 7, 5]})
    fig = F.gaps_figure(per, holes, GROUPS, nominal={"P01": 0.05, "P02": 0.15})
    bars, hist = fig.axes
    assert [p.get_height() for p in bars.patches] == pytest.approx([20.0, 10.0])
    assert bars.lines[0].get_ydata().tolist() == pytest.approx([15.0, 5.0])
    assert bars.get_ylim() == pytest.approx((0, 26.0))
    assert _legend_labels(hist.get_legend()) == ["High group", "Low group"]
    assert sum(p.get_height() for p in hist.patches) == 3              # every hole counted once
    assert hist.get_xlabel() == "hole length [frames] (30 frames = 1 s)"
    plain = F.gaps_figure(per, holes.iloc[:0], GROUPS)
    assert not plain.axes[0].lines and plain.axes[1].get_legend() is None


# -- summary ---------------------------------------------------------------------------------

def _accuracy():
    return pd.DataFrame([{"predictor": "const-vel", "backend": "const-vel", "k": 10, "fallback": 0.0,
                          "rot_median_deg": 1.0},
                         {"predictor": "lightglue", "backend": "kornia", "k": 10, "fallback": 0.123,
                          "rot_median_deg": 0.456},
                         {"predictor": "lightglue", "backend": "kornia", "k": 30, "fallback": 0.5,
                          "rot_median_deg": 2.0}])


def _coverage():
    return pd.DataFrame([{"source": "synthetic High", "k": 10, "marginal": 0.901, "n_anchors": 10,
                          "Q1": 0.97, "Q2": 0.95, "Q3": 0.9, "Q4": 0.79},
                         {"source": "synthetic High", "k": 30, "marginal": 0.9, "n_anchors": 10,
                          "Q1": 0.5, "Q2": 0.95, "Q3": 0.9, "Q4": 0.79}])


def test_summary_markdown_says_what_the_numbers_say():
    table = plots.motion_group_table(_rule(), GROUPS)
    text = plots.summary_markdown(table, _motion(), _coverage(), _accuracy(), _checks(), horizon=10)
    lines = text.split("\n")
    assert len(lines) == 5
    assert "disagrees with the generator's groups for 2 of 3 participants" in lines[0]
    assert "High medians span 40.0-90.0, Low 20.0-20.0" in lines[0]
    assert "the hardest three are P01, P03, P02" in lines[0]
    assert lines[1] == ("- **Head motion.** High participants turn at a median 30-30 deg/s, Low ones at 8-8 deg/s; "
                        "the real handheld sequences at 20-20 deg/s.")
    assert "synthetic High: lowest in Q4 (0.79), marginal 0.90" in lines[2]   # k = 10 only
    assert lines[3] == ("- **lightglue** (kornia) fell back on 12.3% of anchors at k = 10 "
                        "(median rotation error 0.46 deg where it did not).")
    assert lines[4] == "- **Checks.** 2 of 3 targets of the world are met: motion for P02 (50, target 4-20)"


def test_summary_markdown_leaves_out_what_is_missing():
    table = plots.motion_group_table(_rule(), GROUPS)
    table = table[table.agree]
    text = plots.summary_markdown(table, _motion(real=False), _coverage().iloc[:0], _accuracy(),
                                  _checks(fail=False), horizon=30)
    lines = text.split("\n")
    assert "agrees with the generator's groups for 2 of 2" in lines[0]
    assert lines[1].endswith("Low ones at 8-8 deg/s.")
    assert not any("Coverage by motion" in ln for ln in lines)
    assert [ln for ln in lines if "fell back" in ln] == [
        "- **lightglue** (kornia) fell back on 50.0% of anchors at k = 30 (median rotation error 2.00 deg where it did not)."]
    assert lines[-1] == "- **Checks.** 3 of 3 targets of the world are met."
    only_low = plots.motion_group_table(_rule().iloc[1:2], GROUPS)
    assert not plots.summary_markdown(only_low, _motion().iloc[1:2], _coverage(), _accuracy().iloc[:1],
                                      _checks(), horizon=10).startswith("- **Motion groups.**")
