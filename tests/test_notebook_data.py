"""notebooks/00_data.ipynb: stored clean, runs under papermill; the summary helpers it plots."""

from pathlib import Path

import nbformat
import numpy as np
import pytest

from egocp.data import Participant, Video
from egocp.study import dataset as summary
from egocp.geometry import Poses, so3_exp

from helpers import stored_parameters_source

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "00_data.ipynb"


def test_stored_notebook_is_clean_and_parametrised():
    source = stored_parameters_source(NOTEBOOK)
    for name in ("data", "synthetic_root", "participants", "frames", "seed", "sample_frames", "results_dir"):
        assert f"{name} =" in source


@pytest.mark.slow
def test_notebook_ran_on_the_quick_synthetic_set(quick_study):
    out = quick_study["pages"] / "00_data.ipynb"
    nb = nbformat.read(out, as_version=4)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]

    table = [c for c in nb.cells if "group-table" in c.metadata.get("tags", [])]
    assert len(table) == 1
    text = "".join(o.data.get("text/plain", "") for o in table[0].outputs if o.output_type == "execute_result")
    found = {f"P{i:02d}" for i in range(1, 13) if f"P{i:02d}" in text}
    assert found == {f"P{i:02d}" for i in range(1, 13)}
    for pid, group in [("P01", "High"), ("P02", "Low"), ("P07", "High")]:
        line = next(ln for ln in text.splitlines() if pid in ln)
        assert line.split()[2] == group and "True" in line  # metadata group, rule agrees

    images = [o for o in outputs if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
    assert len(images) >= 5                     # shown inline; the data page writes no figure file
    for name in ("trajectories", "speeds", "motion_groups", "gaps"):
        assert not (quick_study["figures"] / f"{name}.png").exists(), name


# -- the helpers in egocp.study.dataset ------------------------------------------------------

def _video(frames, angles_deg, step_mm=10.0, vid="P01_01"):
    """Camera turning about z by ``angles_deg`` per frame number and moving along x."""
    frames = np.asarray(frames)
    theta = np.radians(np.asarray(angles_deg, dtype=float))
    R = so3_exp(np.column_stack([np.zeros_like(theta), np.zeros_like(theta), theta]))
    c = np.column_stack([frames * step_mm, np.zeros(len(frames)), np.zeros(len(frames))])
    return Video(vid, frames, Poses(R, c))


def test_speeds_use_adjacent_frames_only():
    frames = np.array([1, 2, 3, 7, 8])           # 3 -> 7 spans a gap
    v = _video(frames, frames * 1.0)             # 1 deg per frame number, 10 mm per frame
    f, dist, ang = summary.adjacent_steps(v)
    assert f.tolist() == [2, 3, 8]
    np.testing.assert_allclose(dist, 10.0)
    np.testing.assert_allclose(np.degrees(ang), 1.0)
    table = summary.step_speeds(Participant("P01", [v]), fps=30.0)
    np.testing.assert_allclose(table.speed_m_s, 0.3)
    np.testing.assert_allclose(table.angular_deg_s, 30.0)
    w = summary.frame_angular_speed(v, fps=30.0)
    np.testing.assert_allclose(w, 30.0)          # frame 1 and 7 use the step to the next frame
    lone = _video([1, 3], [0.0, 5.0])
    assert np.isnan(summary.frame_angular_speed(lone)).all()


def test_gaps_count_leading_and_trailing_frames_with_known_length():
    v = _video([1, 2, 5, 6, 7, 9], np.zeros(6))
    assert summary.missing_frames(v).tolist() == [3, 4, 8]
    assert summary.missing_frames(v, 12).tolist() == [3, 4, 8, 10, 11, 12]
    assert summary.run_lengths(np.array([3, 4, 8, 10, 11, 12])).tolist() == [2, 1, 3]
    assert summary.run_lengths(np.array([], dtype=int)).tolist() == []
    p = Participant("P01", [v])
    g = summary.gap_table(p, {"P01_01": 12}).iloc[0]
    assert (g.n_frames, g.n_missing, g.n_holes) == (12, 6, 3)
    assert g.missing_fraction == pytest.approx(0.5)
    assert summary.gap_table(p).iloc[0].n_frames == 9
    holes = summary.hole_table(p, {"P01_01": 12})
    assert holes[["start", "length"]].values.tolist() == [[3, 2], [8, 1], [10, 3]]
    with pytest.raises(ValueError, match="outside"):
        summary.missing_frames(v, 8)


def test_laplacian_sharpness_ranks_blur_below_texture():
    rng = np.random.default_rng(0)
    sharp = (rng.uniform(size=(64, 64, 3)) * 255).astype(np.uint8)
    flat = np.full((64, 64, 3), 128, dtype=np.uint8)
    assert summary.laplacian_sharpness(flat) == 0.0
    assert summary.laplacian_sharpness(sharp) > 1000.0
