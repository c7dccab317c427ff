"""Predictor interface and constant-velocity extrapolation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.data import Video
from egocp.geometry import Poses, compose, geodesic_score, se3_exp
from egocp.predictors import get_predictor, valid_anchors


def constant_twist_video(n=60, frames=None):
    step = se3_exp(np.array([[12.0, -3.0, 4.0, 0.01, 0.03, -0.02]]))
    P = [Poses(Rotation.from_rotvec([0.2, -0.1, 0.4]).as_matrix()[None], np.array([[1000.0, 2000, 1500]]))]
    for _ in range(n - 1):
        P.append(compose(P[-1], step))
    poses = Poses.concatenate(P)
    f = np.arange(1, n + 1) if frames is None else frames
    return Video("P01_01", f, poses[np.asarray(f) - 1])


@pytest.mark.parametrize("k", [10, 20, 30])
@pytest.mark.parametrize("window", [1, 3])
def test_const_vel_is_exact_on_a_constant_twist(k, window):
    video = constant_twist_video()
    pred = get_predictor("const-vel", window=window).predict(video, k)
    assert len(pred) == 60 - k - window
    assert pred.backend == "const-vel" and pred.n_fallback == 0
    np.testing.assert_allclose(geodesic_score(pred.true, pred.pred), 0.0, atol=1e-9)
    np.testing.assert_array_equal(pred.anchors, np.arange(1 + window, 61 - k))


def test_anchors_never_bridge_gaps():
    frames = np.r_[1:21, 25:61]  # frames 21..24 unregistered
    video = constant_twist_video(frames=frames)
    idx = valid_anchors(video, 10, history=1)
    anchors = video.frames[idx]
    for a in anchors:
        assert a - 1 in frames and a + 10 in frames and a in frames
    assert 11 not in anchors  # 21 is missing
    assert 25 not in anchors  # its history (24) is missing
    pred = get_predictor("const-vel").predict(video, 10)
    np.testing.assert_array_equal(pred.anchors, anchors)
    np.testing.assert_allclose(geodesic_score(pred.true, pred.pred), 0.0, atol=1e-9)


def test_bad_predictor_arguments():
    with pytest.raises(ValueError, match="unknown name"):
        get_predictor("oracle")
    with pytest.raises(ValueError, match="window"):
        get_predictor("const-vel", window=0)
    with pytest.raises(ValueError, match="horizon"):
        get_predictor("const-vel").predict(constant_twist_video(), 0)


@pytest.mark.parametrize("k", [1.0, 3.5, 10.0, 30.0])
def test_compiled_kernel_matches_the_numpy_screw_route(k):
    from egocp.geometry import relative_pose, se3_power
    from egocp.predictors.const_vel import extrapolate_constant_velocity

    rng = np.random.default_rng(int(k))
    # large random steps and small realistic ones (1e-9 .. 0.05 rad)
    R1 = Rotation.random(2000, random_state=1).as_matrix()
    small = Rotation.from_rotvec(rng.normal(size=(2000, 3)) * 10.0 ** rng.uniform(-9, -1.3, (2000, 1)))
    R2 = np.concatenate([Rotation.random(1000, random_state=2).as_matrix(),
                         R1[1000:] @ small.as_matrix()[1000:]])
    a = Poses(R1, rng.normal(size=(2000, 3)) * 1000)
    b = Poses(R2, a.c + rng.normal(size=(2000, 3)) * 30)
    got = extrapolate_constant_velocity(a, b, k)
    ref = compose(b, se3_power(relative_pose(a, b), k))
    np.testing.assert_allclose(got.R, ref.R, atol=1e-12)
    np.testing.assert_allclose(got.c, ref.c, rtol=0, atol=1e-9 * (1 + np.abs(ref.c).max()))
