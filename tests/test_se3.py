"""SE(3): the Poses container, the w2c convention and the group helpers."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.geometry import Poses, compose, relative_pose, se3_exp, se3_log, se3_power


def random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return Poses(Rotation.random(n, random_state=seed).as_matrix(), rng.normal(size=(n, 3)) * 5)


def test_from_w2c_follows_the_colmap_convention():
    q_cw = Rotation.from_euler("xyz", [10, -20, 30], degrees=True)
    c = np.array([1.0, 2.0, 3.0])
    t = -q_cw.as_matrix() @ c  # t_cw = -R_cw c
    p = Poses.from_w2c(q_cw.as_quat(scalar_first=True)[None], t[None])
    np.testing.assert_allclose(p.R[0], q_cw.as_matrix().T, atol=1e-15)
    np.testing.assert_allclose(p.c[0], c, atol=1e-14)


def test_w2c_roundtrip():
    p = random_poses(500)
    q, t = p.to_w2c()
    assert np.all(q[:, 0] >= 0)
    assert Poses.from_w2c(q, t).allclose(p, atol=1e-12)


def test_slicing_and_len():
    p = random_poses(10)
    assert len(p) == 10 and len(p[2:5]) == 3 and len(p[3]) == 1 and len(p[-1]) == 1
    np.testing.assert_array_equal(p[np.array([1, 4])].c, p.c[[1, 4]])
    np.testing.assert_array_equal(p[p.c[:, 0] > 0].c, p.c[p.c[:, 0] > 0])
    with pytest.raises(IndexError):
        p[10]


def test_matrix_roundtrip_and_inverse():
    p = random_poses(20, seed=3)
    assert Poses.from_matrix(p.as_matrix()).allclose(p)
    ident = compose(p, relative_pose(p, Poses.identity(20)))
    assert ident.allclose(Poses.identity(20))
    np.testing.assert_allclose(p.inverse().as_matrix() @ p.as_matrix(), np.tile(np.eye(4), (20, 1, 1)),
                               atol=1e-12)


def test_relative_pose_is_in_the_first_frame_and_compose_inverts_it():
    a, b = random_poses(50, 1), random_poses(50, 2)
    rel = relative_pose(a, b)
    np.testing.assert_allclose(rel.as_matrix(), np.linalg.inv(a.as_matrix()) @ b.as_matrix(), atol=1e-12)
    assert compose(a, rel).allclose(b, atol=1e-12)


def test_se3_log_exp_roundtrip_including_small_and_half_turn_rotations():
    rng = np.random.default_rng(4)
    omega = Rotation.random(300, random_state=4).as_rotvec()
    omega[:50] *= 1e-9 / np.linalg.norm(omega[:50], axis=1, keepdims=True)
    omega[50:60] *= (np.pi - 1e-7) / np.linalg.norm(omega[50:60], axis=1, keepdims=True)
    xi = np.concatenate([rng.normal(size=(300, 3)), omega], axis=1)
    T = se3_exp(xi)
    np.testing.assert_allclose(se3_log(T), xi, atol=1e-8)
    assert se3_exp(se3_log(T)).allclose(T, atol=1e-12)


def test_power_extrapolates_a_constant_twist_exactly():
    # a camera moving with a constant screw motion: T_{i+1} = T_i exp(xi)
    xi = np.array([[0.03, -0.01, 0.05, 0.02, 0.04, -0.01]])
    step = se3_exp(xi)
    T = [Poses(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()[None], np.array([[1.0, 2, 3]]))]
    for _ in range(30):
        T.append(compose(T[-1], step))
    last_step = relative_pose(T[9], T[10])
    for k in (10, 20):
        pred = compose(T[10], se3_power(last_step, k))
        assert pred.allclose(T[10 + k], atol=1e-12)


def test_power_with_per_pose_exponents():
    T = se3_exp(np.tile([0.1, 0, 0, 0, 0, 0.2], (3, 1)))
    P = se3_power(T, np.array([0.0, 1.0, 2.0]))
    assert P[0].allclose(Poses.identity(1))
    assert P[1].allclose(T[1])
    assert P[2].allclose(compose(T[2], T[2]))


@pytest.mark.parametrize(
    "R, c, message",
    [
        (np.tile(np.eye(3), (3, 1, 1)), np.array([[0, 0, 0], [0, np.nan, 0], [0, 0, 0]]), r"c: non-finite value .* at index 1"),
        (np.stack([np.eye(3), np.eye(3) * 1.01, np.eye(3)]), np.zeros((3, 3)), r"R: matrix at index 1 is not a rotation"),
        (np.stack([np.eye(3), np.eye(3), np.diag([1.0, 1, -1])]), np.zeros((3, 3)), r"R: matrix at index 2 .*det"),
        (np.tile(np.eye(3), (3, 1, 1)), np.zeros((2, 3)), r"mismatched lengths: R=3, c=2"),
        (np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 2)), r"c: expected shape \(N, 3\)"),
        (np.stack([np.eye(3), np.full((3, 3), np.inf)]), np.zeros((2, 3)), r"R: non-finite value inf at index 1"),
    ],
)
def test_bad_poses_are_refused_with_argument_and_index(R, c, message):
    with pytest.raises(ValueError, match=message):
        Poses(R, c)


def test_rotation_within_tolerance_accepted():
    R = np.eye(3)[None].copy()
    R[0, 0, 1] = 4e-7                                   # |R^T R - I| = 4e-7 <= 1e-6: a rotation
    p = Poses(R, np.zeros((1, 3)))
    np.testing.assert_array_equal(p.R, R)               # kept as given, not re-orthonormalised
    R[0, 0, 1] = 2e-6                                   # beyond the tolerance: refused by index
    with pytest.raises(ValueError, match=r"R: matrix at index 0 is not a rotation"):
        Poses(R, np.zeros((1, 3)))


def test_from_w2c_refuses_bad_quaternion_naming_it():
    q = np.array([[1.0, 0, 0, 0], [0.5, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"w2c quaternion: quaternion at index 1 has norm 0\.5"):
        Poses.from_w2c(q, np.zeros((2, 3)))
