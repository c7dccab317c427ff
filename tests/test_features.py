"""Causal kinematic features (the Bridge's input): names, causality, exact cases, gaps."""

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.data import Video, load_epic_fields
from egocp.data.synthetic import make_synthetic
from egocp.difficulty import FEATURE_NAMES, FEATURE_UNITS, LEAKY_FEATURE_NAMES, N_FEATURES, kinematic_features, leaky_features
from egocp.difficulty import features as features_module
from egocp.geometry import Poses, compose, geodesic_score, rotation_angle, se3_exp, se3_log, relative_pose, so3_exp
from egocp.predictors.const_vel import extrapolate_constant_velocity

COL = {n: i for i, n in enumerate(FEATURE_NAMES)}
ZERO_ON_CONSTANT_TWIST = ["rot_acc", "trans_acc", "rot_jerk", "trans_jerk", "rot_speed_std5", "rot_speed_std15",
                          "trans_speed_std5", "trans_speed_std15", "cv_resid_rot", "cv_resid_trans",
                          "dir_change", "axis_change"]


@pytest.fixture(scope="module")
def synthetic_videos(tmp_path_factory):
    root = tmp_path_factory.mktemp("features")
    make_synthetic(root, participants=["P07"], frames=1200, seed=3, render=False, progress=False)
    return load_epic_fields(root)["P07"].videos


def random_walk_video(n, rng, gaps=0, video_id="P01_01"):
    """A rough head-motion-like trajectory (random angular and linear velocities)."""
    omega = np.cumsum(rng.normal(scale=0.004, size=(n, 3)), axis=0) * 0.3 + rng.normal(scale=0.01, size=(n, 3))
    vel = np.cumsum(rng.normal(scale=0.8, size=(n, 3)), axis=0) * 0.2
    R, c = [np.eye(3)], [np.zeros(3)]
    Rs = so3_exp(omega)
    for i in range(1, n):
        R.append(R[-1] @ Rs[i])
        c.append(c[-1] + vel[i])
    R, c = np.array(R), np.array(c)
    frames = np.arange(1, n + 1)
    if gaps:
        drop = rng.choice(np.arange(5, n - 5), size=gaps, replace=False)
        frames = np.setdiff1d(frames, frames[drop])
    return Video(video_id, frames, Poses(R[frames - 1], c[frames - 1]))


def constant_twist_video(frames, xi=(12.0, -3.0, 4.0, 0.01, 0.03, -0.02)):
    frames = np.asarray(frames)
    xi = np.asarray(xi, dtype=float)
    start = Poses(Rotation.from_rotvec([0.2, -0.1, 0.4]).as_matrix()[None], np.array([[1000.0, 2000, 1500]]))
    return Video("P01_01", frames, compose(start, se3_exp(frames[:, None] * xi[None]))), xi


def perturb_after(video, frame, rng):
    """A copy of the video whose poses after ``frame`` are replaced by random ones."""
    after = video.frames > frame
    R, c = video.poses.R.copy(), video.poses.c.copy()
    m = int(after.sum())
    R[after] = Rotation.random(m, random_state=int(rng.integers(1 << 31))).as_matrix()
    c[after] = rng.normal(scale=1000.0, size=(m, 3))
    return Video(video.id, video.frames, Poses(R, c))


# --- names and shape ---------------------------------------------------------------------
def test_twenty_named_columns_documented_with_units(synthetic_videos):
    assert N_FEATURES == 20 and len(FEATURE_NAMES) == 20 == len(set(FEATURE_NAMES)) == len(FEATURE_UNITS)
    assert all(isinstance(n, str) for n in FEATURE_NAMES)
    doc = features_module.__doc__
    for name in FEATURE_NAMES:
        assert f"``{name}``" in doc, name
    v = synthetic_videos[0]
    F = kinematic_features(v, v.frames)
    assert F.shape == (len(v), 20) and F.dtype == np.float64
    assert np.isfinite(F).all()
    # default anchors: every registered frame
    np.testing.assert_array_equal(kinematic_features(v), F)


def test_leaky_is_labelled_for_the_ablation_only():
    assert "**The leakage ablation's inputs** (never a method's)" in leaky_features.__doc__
    assert "leaky" not in kinematic_features.__doc__       # the causal features have no leaky mode


# --- causality ----------------------------------------------------------------------------
def anchors_to_probe(video, rng, n_random=25):
    f = video.frames
    after_gap = np.flatnonzero(np.diff(f) > 1) + 1
    near = np.concatenate([after_gap - 1, after_gap, after_gap + 1, after_gap + 2])
    near = near[(near >= 0) & (near < len(f))]
    idx = np.unique(np.concatenate([[0, 1, 2, 3, len(f) - 2], near[:30],
                                    rng.choice(len(f), size=n_random, replace=False)]))
    return f[idx]


def test_features_at_i_ignore_every_pose_after_i_bitwise(synthetic_videos):
    rng = np.random.default_rng(0)
    video = max(synthetic_videos, key=len)
    assert (np.diff(video.frames) > 1).any(), "the test video should have registration gaps"
    base, nh = kinematic_features(video, video.frames, return_mask=True)
    probes = anchors_to_probe(video, rng)
    assert len(probes) >= 30
    for i in probes:
        other = perturb_after(video, i, rng)
        F = kinematic_features(other, video.frames)
        keep = video.frames <= i
        # bitwise: features of every anchor up to i are unchanged
        np.testing.assert_array_equal(F[keep], base[keep], err_msg=f"anchor {i}")
        # and a single anchor gives the same row as the full batch
        np.testing.assert_array_equal(kinematic_features(other, [i])[0], base[video.frames == i][0])
    np.testing.assert_array_equal(nh, np.arange(len(video)))


#: The leakage ablation's inputs, as the study's leaky methods declare them.
LEAKY_INPUTS = ("target_rot_vel", "target_trans_vel", "target_rot_acc", "target_trans_acc", "target_rot_jerk",
                "target_trans_jerk", "target_rot_speed_mean5", "target_rot_speed_std5", "target_rot_speed_mean15",
                "target_rot_speed_std15", "target_rot_speed_max15", "target_trans_speed_mean5",
                "target_trans_speed_std5", "target_trans_speed_mean15", "target_trans_speed_std15",
                "target_trans_speed_max15", "target_dir_change", "target_axis_change")


def test_the_leaky_inputs_are_the_target_frames_motion_and_none_is_a_residual_score_or_miss(synthetic_videos):
    from egocp.study.methods import LeakyCP, LeakyLogLinearCP

    assert LEAKY_FEATURE_NAMES == LEAKY_INPUTS == LeakyCP.input_names == LeakyLogLinearCP.input_names
    forbidden = ("resid", "score", "miss", "pred", "forecast", "extrap", "realised", "error", "cv_")
    assert not [n for n in LEAKY_INPUTS if any(f in n for f in forbidden)]
    # by construction: each column is the causal feature of that name at the target frame j, the last
    # registered frame <= i + k (gaps included)
    video = max(synthetic_videos, key=len)
    frames = video.frames
    for k in (10, 30):
        leak = leaky_features(video, frames, k)
        assert leak.shape == (len(frames), 18) and np.isfinite(leak).all()
        j = frames[np.searchsorted(frames, frames + k, side="right") - 1]
        at_j = kinematic_features(video, j)
        for c, name in enumerate(LEAKY_INPUTS):
            np.testing.assert_array_equal(leak[:, c], at_j[:, COL[name.removeprefix("target_")]], err_msg=name)


def test_the_leaky_inputs_see_the_frames_up_to_i_plus_k_and_nothing_after(synthetic_videos):
    rng = np.random.default_rng(1)
    video = max(synthetic_videos, key=len)
    frames, k = video.frames, 10
    base = leaky_features(video, frames, k)
    for i in rng.choice(frames[5:-12], size=12, replace=False):
        after = perturb_after(video, i + k, rng)             # every pose after the target frame
        np.testing.assert_array_equal(leaky_features(after, frames, k)[frames <= i], base[frames <= i])
        within = perturb_after(video, i, rng)                # ... and those in (i, i + k] too
        other = perturb_after(within, i + k, np.random.default_rng(0))
        assert not np.array_equal(leaky_features(other, [i], k)[0], base[frames == i][0]), i


def test_the_leaky_inputs_do_not_move_when_the_forecast_does():
    """A pose before the anchor changes const-vel's forecast from it, never what the ablation
    reads at a horizon beyond its windows (k = 30 > the 15-frame window + the 3 steps of a
    jerk); and the inputs are read from the poses, never from a prediction or a score."""
    from types import SimpleNamespace

    import pandas as pd

    from egocp.study.anchors import anchor_features

    rng = np.random.default_rng(5)
    video = random_walk_video(200, rng)
    k, i = 30, 100
    R, c = video.poses.R.copy(), video.poses.c.copy()
    c[i - 3: i] += rng.normal(scale=50.0, size=(3, 3))    # the history the forecast extrapolates
    moved = Video(video.id, video.frames, Poses(R, c))
    at = video.index_of(i)
    forecast = [extrapolate_constant_velocity(v.poses[at - 1:at], v.poses[at:at + 1], k) for v in (video, moved)]
    assert not np.allclose(forecast[0].c, forecast[1].c)
    np.testing.assert_array_equal(leaky_features(moved, [i], k), leaky_features(video, [i], k))
    rows = pd.DataFrame({"video": video.id, "anchor": video.frames[:150], "k": k})
    participants = {"P01": SimpleNamespace(videos=[video])}
    plain = anchor_features(participants, rows, leaky=True)
    scored = rows.assign(score_geodesic=rng.random(len(rows)), pred_c=rng.random(len(rows)))
    np.testing.assert_array_equal(anchor_features(participants, scored, leaky=True), plain)
    assert plain.shape == (150, len(LEAKY_INPUTS))


# --- exact cases ---------------------------------------------------------------------------
@pytest.mark.parametrize("frames", [np.arange(1, 81), np.r_[1:21, 25:41, 43:44, 46:81]])
def test_constant_twist_has_no_acceleration_jerk_or_residual(frames):
    video, xi = constant_twist_video(frames)
    F, nh = kinematic_features(video, video.frames, return_mask=True)
    ok = nh >= 1
    np.testing.assert_allclose(F[ok, COL["rot_vel"]], np.linalg.norm(xi[3:]), rtol=1e-10)
    np.testing.assert_allclose(F[ok, COL["trans_vel"]], np.linalg.norm(xi[:3]), rtol=1e-10)
    for w in ("mean5", "mean15", "max15"):
        np.testing.assert_allclose(F[ok, COL[f"rot_speed_{w}"]], np.linalg.norm(xi[3:]), rtol=1e-10)
        np.testing.assert_allclose(F[ok, COL[f"trans_speed_{w}"]], np.linalg.norm(xi[:3]), rtol=1e-10)
    for name in ZERO_ON_CONSTANT_TWIST:
        np.testing.assert_allclose(F[:, COL[name]], 0.0, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(F[0], 0.0)  # the first frame has no history


def test_velocity_is_the_per_frame_twist_across_gaps():
    rng = np.random.default_rng(2)
    video = random_walk_video(300, rng, gaps=40)
    F = kinematic_features(video, video.frames)
    P, f = video.poses, video.frames
    tw = se3_log(relative_pose(P[:-1], P[1:])) / np.diff(f)[:, None]
    np.testing.assert_allclose(F[1:, COL["rot_vel"]], np.linalg.norm(tw[:, 3:], axis=1), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(F[1:, COL["trans_vel"]], np.linalg.norm(tw[:, :3], axis=1), rtol=1e-9)


def test_constant_acceleration_and_gaps_give_the_exact_finite_differences():
    # rotation about one axis with angle a f^2 / 2, translation along u with b f^2 / 2
    frames = np.r_[1:30, 33:50, 52:53, 57:90]
    a, b = 2e-4, 0.05
    axis, u = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), np.array([2.0, -1.0, 2.0]) / 3
    rot = Video("P01_01", frames, Poses(so3_exp(np.outer(a * frames ** 2 / 2, axis)), np.zeros((len(frames), 3))))
    tra = Video("P01_01", frames, Poses(np.tile(np.eye(3), (len(frames), 1, 1)), np.outer(b * frames ** 2 / 2, u)))
    Fr, nh = kinematic_features(rot, frames, return_mask=True)
    Ft = kinematic_features(tra, frames)
    mid = 0.5 * (frames[1:] + frames[:-1])  # velocity = a * midpoint of each step
    np.testing.assert_allclose(Fr[1:, COL["rot_vel"]], a * mid, rtol=1e-9)
    np.testing.assert_allclose(Ft[1:, COL["trans_vel"]], b * mid, rtol=1e-9)
    np.testing.assert_allclose(Fr[nh >= 2, COL["rot_acc"]], a, rtol=1e-7)
    np.testing.assert_allclose(Ft[nh >= 2, COL["trans_acc"]], b, rtol=1e-9)
    np.testing.assert_allclose(Fr[:, COL["rot_jerk"]], 0.0, atol=1e-9)
    np.testing.assert_allclose(Ft[:, COL["trans_jerk"]], 0.0, atol=1e-9)
    assert np.all(Fr[:2, COL["rot_acc"]] == 0) and np.all(Fr[:3, COL["rot_jerk"]] == 0)
    np.testing.assert_allclose(Fr[nh >= 2, COL["axis_change"]], 0.0, atol=1e-7)
    np.testing.assert_allclose(Ft[nh >= 2, COL["dir_change"]], 0.0, atol=1e-7)


def test_residual_windows_and_direction_changes_match_a_direct_computation():
    rng = np.random.default_rng(3)
    video = random_walk_video(200, rng, gaps=25)
    F = kinematic_features(video, video.frames)
    P, f = video.poses, video.frames
    tw = np.vstack([np.zeros(6), se3_log(relative_pose(P[:-1], P[1:])) / np.diff(f)[:, None]])
    speed_r, speed_t = np.linalg.norm(tw[:, 3:], axis=1), np.linalg.norm(tw[:, :3], axis=1)
    for p in [2, 3, 10, 57, 100, 150, len(f) - 1]:
        k = (f[p] - f[p - 1]) / (f[p - 1] - f[p - 2])
        pred = extrapolate_constant_velocity(P[p - 2], P[p - 1], k)
        np.testing.assert_allclose(F[p, COL["cv_resid_rot"]], rotation_angle(pred.R, P[p].R)[0], atol=1e-12)
        np.testing.assert_allclose(F[p, COL["cv_resid_trans"]], np.linalg.norm(pred.c - P[p].c), rtol=1e-9)
        for w in (5, 15):
            q = [s for s in range(1, p + 1) if f[s] > f[p] - w]
            np.testing.assert_allclose(F[p, COL[f"rot_speed_mean{w}"]], speed_r[q].mean(), rtol=1e-9)
            np.testing.assert_allclose(F[p, COL[f"trans_speed_std{w}"]], speed_t[q].std(), rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(F[p, COL["rot_speed_max15"]], speed_r[[s for s in range(1, p + 1)
                                                                          if f[s] > f[p] - 15]].max(), rtol=1e-9)
        cos = tw[p, :3] @ tw[p - 1, :3] / np.linalg.norm(tw[p, :3]) / np.linalg.norm(tw[p - 1, :3])
        np.testing.assert_allclose(F[p, COL["dir_change"]], np.arccos(np.clip(cos, -1, 1)), atol=1e-7)
    # the residual is the const-vel geodesic score at k = 1 where there is no gap
    pairs = np.flatnonzero((np.diff(f[:-1]) == 1) & (np.diff(f[1:]) == 1)) + 2
    pred = extrapolate_constant_velocity(P[pairs - 2], P[pairs - 1], 1)
    np.testing.assert_allclose(np.hypot(F[pairs, COL["cv_resid_rot"]], F[pairs, COL["cv_resid_trans"]]),
                               geodesic_score(P[pairs], pred), rtol=1e-9, atol=1e-12)


# --- gaps, degenerate inputs ----------------------------------------------------------------
def test_gaps_short_history_and_stillness_never_give_nan(synthetic_videos):
    for v in synthetic_videos:
        F, nh = kinematic_features(v, v.frames, return_mask=True)
        assert np.isfinite(F).all() and (F >= 0).all()
        np.testing.assert_array_equal(F[0], 0.0)
        assert (F[1, :2] > 0).all() and nh[0] == 0 and nh[1] == 1
        Fl = leaky_features(v, v.frames, 30)
        assert np.isfinite(Fl).all() and (Fl >= 0).all()
    # a still camera: zero vectors have no direction -> 0, not NaN
    still = Video("P01_01", np.r_[1:10, 15:20], Poses.identity(14))
    F = kinematic_features(still, still.frames)
    np.testing.assert_array_equal(F, 0.0)
    # one, two and three frames
    for n in (1, 2, 3):
        v = random_walk_video(30, np.random.default_rng(n))
        short = Video(v.id, v.frames[:n], v.poses[:n])
        F = kinematic_features(short, short.frames)
        assert F.shape == (n, 20) and np.isfinite(F).all()
        Fl = leaky_features(short, short.frames, 10)
        assert Fl.shape == (n, 18) and np.isfinite(Fl).all()


def test_anchor_checks():
    v = random_walk_video(40, np.random.default_rng(4), gaps=3)
    missing = int(np.setdiff1d(np.arange(1, 41), v.frames)[0])
    with pytest.raises(KeyError, match=f"frame {missing}"):
        kinematic_features(v, [v.frames[5], missing])
    with pytest.raises(ValueError, match="anchors"):
        kinematic_features(v, np.array([1.5]))
    with pytest.raises(ValueError, match="k"):
        leaky_features(v, v.frames, k=0)
    F, nh = kinematic_features(v, np.zeros(0, dtype=int), return_mask=True)
    assert F.shape == (0, 20) and nh.shape == (0,)
    # repeated and unordered anchors are rows of the full result
    full = kinematic_features(v, v.frames)
    sel = v.frames[[7, 3, 7, 20]]
    np.testing.assert_array_equal(kinematic_features(v, sel), full[[7, 3, 7, 20]])


def test_vectorised_over_many_anchors(record_property):
    # a functional check of the vectorised path on a long video (the rate is recorded, not asserted)
    video = random_walk_video(200_000, np.random.default_rng(5), gaps=3000)
    kinematic_features(video, video.frames[:50])  # warm the compiled kernels
    t = time.perf_counter()
    F = kinematic_features(video, video.frames)
    rate = len(video) / (time.perf_counter() - t)
    record_property("kinematic_anchors_per_s", rate)
    assert F.shape == (len(video), 20) and np.isfinite(F).all()
    np.testing.assert_array_equal(F[1234:1240], kinematic_features(video, video.frames[1234:1240]))
