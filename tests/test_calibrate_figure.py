"""``egocp calibrate --plot``: a figure that reads at any frame rate."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.data import Trajectory, write_tum
from egocp.geometry import Poses

pytest.importorskip("matplotlib")


def _files(tmp_path, n: int, rate: float = 1000.0):
    """A TUM ground truth and estimate at ``rate`` Hz with a frame offset (so that sim3 has work)."""
    rng = np.random.default_rng(0)
    t = np.arange(n) / rate
    c = np.c_[np.cos(t), np.sin(t), 0.1 * np.sin(3 * t)]
    R = Rotation.from_rotvec(np.c_[0.1 * t, 0.2 * t, 0.3 * t]).as_matrix()
    gt = Poses(R, c)
    noise = Rotation.from_rotvec(rng.normal(scale=0.01, size=(n, 3))).as_matrix()
    est = Poses(R @ noise, c + rng.normal(scale=0.01, size=(n, 3)))
    write_tum(tmp_path / "gt.txt", Trajectory(t, gt))
    write_tum(tmp_path / "est.txt", Trajectory(t, est))
    return tmp_path / "est.txt", tmp_path / "gt.txt"


@pytest.fixture(scope="module")
def dense_figure(tmp_path_factory):
    from egocp.calibrate import CalibrateOptions, calibration_figure, run_calibrate

    est, gt = _files(tmp_path_factory.mktemp("dense"), 6000)
    result = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, alignment="sim3", max_diff=0.0004))
    fig = calibration_figure(result)
    fig.draw_without_rendering()
    return result, fig


def test_covered_and_missed_frames_are_drawn_alike_with_missed_on_top(dense_figure):
    result, fig = dense_figure
    ax = next(a for a in fig.axes if a.get_title() == "ground-truth camera centres")
    by_label = {c.get_label(): c for c in ax.collections}
    covered = next(c for label, c in by_label.items() if label.startswith("test covered"))
    missed = next(c for label, c in by_label.items() if label.startswith("test missed"))
    assert missed.get_zorder() > covered.get_zorder()
    # one marker size for both, shrunk for 6000 frames: each colour's ink is its share of the frames
    assert covered.get_sizes().tolist() == missed.get_sizes().tolist() and covered.get_sizes()[0] <= 2.0
    n_test = result.n_test
    share = 100.0 * len(missed.get_offsets()) / n_test
    assert f"{share:.1f}%" in missed.get_label() and len(covered.get_offsets()) + len(missed.get_offsets()) == n_test


def test_histograms_are_in_degrees_and_metres_with_the_region_bounds(dense_figure):
    result, fig = dense_figure
    labels = [a.get_xlabel() for a in fig.axes]
    assert "rotation error (deg)" in labels and "camera-centre error (metres)" in labels
    rot_ax = fig.axes[labels.index("rotation error (deg)")]
    lines = [ln for ln in rot_ax.get_lines() if ln.get_label().startswith("region")]
    assert len(lines) == 1 and lines[0].get_xdata()[0] == pytest.approx(result.region_rotation_deg)


def test_the_title_names_the_alignment(dense_figure):
    result, fig = dense_figure
    title = fig.get_suptitle()
    assert "aligned sim3" in title and f"{result.alignment['scale']:.4g}" in title


def test_no_legend_covers_its_panel(dense_figure):
    _, fig = dense_figure
    legends = [(a, a.get_legend()) for a in fig.axes if a.get_legend() is not None]
    assert len(legends) == 5
    for ax, legend in legends:
        box, panel = legend.get_window_extent(), ax.get_window_extent()
        assert box.y1 <= panel.y0, ax.get_xlabel()          # below the panel, never over its data


def test_the_conditional_panel_shows_each_quartile_with_its_interval_and_the_target(dense_figure):
    result, fig = dense_figure
    ax = next(a for a in fig.axes if a.get_title().startswith("test coverage by difficulty"))
    (bars,) = ax.containers                                       # one region: standard CP
    y = bars.lines[0].get_ydata()
    rep = result.conditional_coverage["standard"]
    np.testing.assert_allclose(y, rep.coverages)
    assert len(bars.lines[2][0].get_segments()) == 4               # an interval bar per quartile
    assert any(ln.get_ydata()[0] == pytest.approx(1 - result.alpha) for ln in ax.get_lines())
    assert [t.get_text().split(":")[0] for t in ax.get_xticklabels()] == ["Q1", "Q2", "Q3", "Q4"]
    assert "calibration pairs" in ax.get_xlabel() and "rad/s" in ax.get_xlabel()
