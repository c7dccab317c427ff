"""Motion statistics in physical units (egocp.data.motion_stats) on known motions and real files."""

import numpy as np
import pytest

from egocp.data import Trajectory, Video
from egocp.data.motion_stats import displacement_coverage, motion_statistics, resample_trajectory
from egocp.geometry import Poses, so3_exp

from helpers import REAL, TUM_GT, need


def constant_twist_video(n=300, deg_per_frame=1.0, mm_per_frame=5.0, gaps=()):
    """A camera turning at a constant rate about z while moving along x: a constant SE(3) twist."""
    t = np.arange(n)
    R = so3_exp(np.column_stack([np.zeros(n), np.zeros(n), np.radians(deg_per_frame) * t]))
    c = np.column_stack([mm_per_frame * t, np.zeros(n), np.zeros(n)])
    keep = np.setdiff1d(t, np.asarray(gaps, dtype=int))
    return Video("V_01", keep + 1, Poses(R[keep], c[keep]))


def test_speeds_are_exact_in_physical_units_and_constant_velocity_is_exact_on_a_screw():
    # a constant twist in the world frame (rotation about z, translation along x) is not a
    # constant body twist, so build one: T_{i+1} = T_i D with a fixed D
    from egocp.geometry import compose, se3_exp

    D = se3_exp(np.array([[4.0, 0.0, 1.0, 0.0, 0.0, np.radians(1.5)]]))  # [rho (mm), omega (rad)]
    R, c = [np.eye(3)], [np.zeros(3)]
    for _ in range(299):
        nxt = compose(Poses(R[-1][None], c[-1][None]), D)
        R.append(nxt.R[0])
        c.append(nxt.c[0])
    v = Video("V_01", np.arange(1, 301), Poses(np.array(R), np.array(c)))
    s = motion_statistics(v, fps=30.0, horizons=(10, 30))
    assert s["angular_median"] == pytest.approx(45.0, rel=1e-9)       # 1.5 deg/frame at 30 fps
    assert s["linear_median"] == pytest.approx(s["linear_p99"], rel=1e-9)
    assert s["cv_rot_median_10"] < 1e-9 and s["cv_centre_median_30"] < 1e-6
    assert s["n_anchors_10"] == 300 - 1 - 10


def test_no_statistic_spans_a_registration_gap():
    gappy = constant_twist_video(gaps=range(100, 140))
    full = constant_twist_video()
    s, f = motion_statistics(gappy), motion_statistics(full)
    assert s["n_steps"] == f["n_steps"] - 41                # 40 missing frames break 41 steps
    assert s["n_anchors_10"] < f["n_anchors_10"] - 40
    assert s["angular_median"] == pytest.approx(30.0)


@pytest.mark.parametrize("t0", [0.0, 1311868164.36])                  # TUM stamps are Unix time
def test_resampling_interpolates_and_leaves_long_holes_unregistered(t0):
    t = np.concatenate([np.arange(0, 2, 0.01), np.arange(3, 4, 0.01)])   # a 1 s hole of the mocap
    angle = np.radians(20.0) * t
    R = so3_exp(np.column_stack([np.zeros_like(t), np.zeros_like(t), angle]))
    traj = Trajectory(t + t0, Poses(R, np.column_stack([t, 2 * t, np.zeros_like(t)])))
    v = resample_trajectory(traj, fps=30.0, max_gap=0.1)
    times = (v.frames - 1) / 30.0
    assert not np.any((times > 2.0) & (times < 3.0))
    np.testing.assert_allclose(v.poses.c[:, 0], times, atol=1e-9)
    s = motion_statistics(v, length_unit_mm=1000.0)
    assert s["angular_median"] == pytest.approx(20.0, rel=1e-6)
    assert s["linear_median"] == pytest.approx(np.sqrt(5) * 1000.0, rel=1e-6)
    with pytest.raises(ValueError, match="fps"):
        resample_trajectory(traj, fps=0)


def test_a_tum_file_gives_the_published_handheld_numbers():
    # TUM fr1/xyz: median 15 deg/s; const-vel at k=10 errs 4.5 deg and 27 mm (docs/data.md)
    s = motion_statistics(need(TUM_GT))
    assert 14.0 < s["angular_median"] < 17.0 and 25.0 < s["angular_p90"] < 36.0
    assert 4.0 < s["cv_rot_median_10"] < 5.0 and 24.0 < s["cv_centre_median_10"] < 30.0


def test_displacement_coverage_is_marginally_valid_and_shows_the_slow_quartile_on_tum():
    cov = displacement_coverage(need(TUM_GT), k=10, n_splits=20, seed=0)
    assert list(cov.bin) == [1, 2, 3, 4]
    assert 0.88 <= cov.marginal.iloc[0] <= 0.93
    # handheld sweeps: starts and stops (the slowest quartile) are the under-covered frames
    assert cov.coverage.iloc[0] == cov.coverage.min() and cov.coverage.iloc[0] < 0.85


def test_unsupported_sources_are_refused():
    with pytest.raises(TypeError, match="source"):
        motion_statistics([1, 2, 3])
    with pytest.raises(ValueError, match="too few"):
        displacement_coverage(constant_twist_video(n=20))
    assert REAL.name == "real"
