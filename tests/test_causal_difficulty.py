"""The causal speed (egocp.difficulty.causal): exact values on constructed trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from egocp.difficulty.causal import DEFAULT_WINDOW_S, CausalSpeed, causal_speed, path_length
from egocp.geometry import Poses, so3_exp


def _turning(angles, centres=None) -> Poses:
    """Poses rotated by ``angles`` (rad) about z, at ``centres`` (default the origin)."""
    a = np.asarray(angles, dtype=float)
    c = np.zeros((len(a), 3)) if centres is None else np.asarray(centres, dtype=float)
    return Poses(so3_exp(np.outer(a, [0.0, 0.0, 1.0])), c)


def test_constant_angular_and_linear_speed_are_recovered_exactly():
    t = np.arange(20) / 10.0                                            # 10 Hz
    p = _turning(1.5 * t, np.outer(2.0 * t, [1.0, 0.0, 0.0]))           # 1.5 rad/s, 2 units/s
    ang = CausalSpeed("angular", 0.3).values(t, p)
    lin = CausalSpeed("linear", 0.3).values(t, p)
    assert np.isnan(ang[0]) and np.isnan(lin[0])                        # no earlier pose
    np.testing.assert_allclose(ang[1:], 1.5, rtol=1e-9)
    np.testing.assert_allclose(lin[1:], 2.0, rtol=1e-9)


def test_a_gap_averages_over_the_time_that_really_passed():
    t = np.array([0.0, 0.1, 0.2, 1.2, 1.3])
    p = _turning([0.0, 0.1, 0.2, 0.3, 0.4])
    s = causal_speed(t, p, window=0.5)
    # 1.2: the latest pose at or before 0.7 is the one at 0.2 -> 0.1 rad over 1.0 s
    # 1.3: again the pose at 0.2 -> 0.2 rad over 1.1 s
    np.testing.assert_allclose(s[1:], [1.0, 1.0, 0.1, 0.2 / 1.1], rtol=1e-9)


def test_duplicate_timestamps_use_the_last_earlier_time():
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3])
    p = _turning([0.0, 0.1, 0.2, 0.3, 0.4])
    # window under a frame interval: each frame against the latest pose of an earlier time
    s = causal_speed(t, p, window=0.05)
    np.testing.assert_allclose(s, [np.nan, 2.0, 2.0, 1.0, 1.0], rtol=1e-9)
    assert np.isnan(causal_speed(np.zeros(3), _turning([0.0, 0.1, 0.2]))).all()   # one timestamp only


def test_a_query_before_the_second_pose_is_undefined_and_queries_between_poses_use_the_past():
    t = np.arange(5) / 10.0
    p = _turning(t)
    s = causal_speed(t, p, window=0.2, at=[-1.0, 0.0, 0.05, 0.15, 10.0])
    assert np.isnan(s[:3]).all()                                        # before the second pose
    assert s[3] == pytest.approx(1.0)                                   # latest pose at or before 0.15: 0.1
    assert s[4] == pytest.approx(1.0)                                   # far after: the last frame's window


def test_a_window_shorter_than_a_frame_interval_is_the_step_from_the_previous_frame():
    t = np.array([0.0, 0.1, 0.3, 0.4])
    p = _turning([0.0, 0.2, 0.3, 0.7])
    s = causal_speed(t, p, window=1e-3)
    np.testing.assert_allclose(s[1:], [2.0, 0.5, 4.0], rtol=1e-9)


def test_a_window_past_the_start_begins_at_the_first_pose():
    t = np.arange(4) / 10.0
    s = causal_speed(t, _turning([0.0, 0.1, 0.3, 0.6]), window=10.0)
    np.testing.assert_allclose(s[1:], [1.0, 1.5, 2.0], rtol=1e-9)


def test_a_turn_and_back_counts_as_motion():
    t = np.arange(3) / 10.0
    s = causal_speed(t, _turning([0.0, 0.1, 0.0]), window=0.2)
    assert s[2] == pytest.approx(1.0)                                   # 0.2 rad of path in 0.2 s, not 0
    np.testing.assert_allclose(path_length(_turning([0.0, 0.1, 0.0])), [0.0, 0.1, 0.2])


def test_the_speed_does_not_move_under_a_rigid_change_of_world_frame_and_scales_with_sim3():
    rng = np.random.default_rng(0)
    n = 50
    t = np.sort(rng.uniform(0, 5, n))
    p = Poses(so3_exp(np.cumsum(rng.normal(scale=0.1, size=(n, 3)), axis=0)), rng.normal(size=(n, 3)))
    Rw, tw = so3_exp(np.array([0.3, -1.0, 2.0])), np.array([5.0, -2.0, 1.0])
    moved = Poses(Rw @ p.R, p.c @ Rw.T + tw)
    scaled = Poses(Rw @ p.R, 3.0 * p.c @ Rw.T + tw)
    for kind in ("angular", "linear"):
        np.testing.assert_allclose(causal_speed(t, moved, kind), causal_speed(t, p, kind), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(causal_speed(t, scaled, "linear"), 3.0 * causal_speed(t, p, "linear"), rtol=1e-9)


def test_unsorted_times_are_sorted_and_the_answer_follows_the_queries():
    t = np.arange(6) / 10.0
    p = _turning(t ** 2)
    order = np.random.default_rng(1).permutation(6)
    np.testing.assert_allclose(causal_speed(t[order], p[order], window=0.2), causal_speed(t, p, window=0.2)[order])


def test_untimed_files_state_per_frame_units_and_timed_ones_seconds():
    d = CausalSpeed(window=0.5, timed=False).definition()
    assert d["unit"] == "rad/frame" and d["window_unit"] == "frames" and "never the ground truth" in d["description"]
    d = CausalSpeed("linear").definition()
    assert d["unit"] == "length unit/s" and d["window"] == DEFAULT_WINDOW_S == 0.1 and d["name"] == "causal_linear_speed"


@pytest.mark.parametrize("window", [0, -1.0, float("nan"), float("inf"), True, "0.5"])
def test_a_window_that_is_not_a_positive_number_is_refused_naming_it(window):
    with pytest.raises(ValueError, match="^window: "):
        CausalSpeed(window=window)


def test_bad_kinds_and_times_are_refused_naming_them():
    p = _turning([0.0, 0.1])
    with pytest.raises(ValueError, match="^kind: "):
        CausalSpeed("spin")
    with pytest.raises(ValueError, match="^times: 3 timestamps for 2 poses"):
        causal_speed([0.0, 0.1, 0.2], p)
    with pytest.raises(ValueError, match="^times: timestamp 1 is not finite"):
        causal_speed([0.0, np.nan], p)
    with pytest.raises(ValueError, match="^at: "):
        causal_speed([0.0, 0.1], p, at=[np.inf])
