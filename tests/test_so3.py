"""SO(3): quaternions, exp/log and the rotation angle against scipy, plus group properties."""

import numpy as np
import pytest
from hypothesis import given
from scipy.spatial.transform import Rotation

from egocp.geometry import (
    canonical_quat_wxyz,
    hat,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
    rotation_angle,
    so3_exp,
    so3_log,
    vee,
)

from strategies import rotations

ANGLE_TOL = 1e-12


def scipy_angle(Ra, Rb):
    return (Rotation.from_matrix(Ra).inv() * Rotation.from_matrix(Rb)).magnitude()


def test_quaternion_roundtrip_matches_scipy_and_is_canonical():
    R = Rotation.random(2000, random_state=0)
    q = matrix_to_quat_wxyz(R.as_matrix())
    ref = R.as_quat(scalar_first=True)
    ref[ref[:, 0] < 0] *= -1
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(q, ref, atol=1e-15)
    np.testing.assert_allclose(quat_wxyz_to_matrix(q), R.as_matrix(), atol=1e-15)


def test_quaternion_is_w_first():
    # 90 degrees about z: w = cos 45, z = sin 45
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(quat_wxyz_to_matrix(q), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_quaternion_normalised_within_tolerance_refused_beyond():
    q = np.array([[1.0005, 0, 0, 0], [1, 0, 0, 0]])
    np.testing.assert_allclose(quat_wxyz_to_matrix(q)[0], np.eye(3))
    with pytest.raises(ValueError, match=r"q: quaternion at index 1 has norm 1\.01"):
        quat_wxyz_to_matrix(np.array([[1, 0, 0, 0], [1.01, 0, 0, 0]]))


def test_canonical_sign_for_half_turns():
    q = canonical_quat_wxyz(np.array([[0.0, -1, 0, 0], [0, 0, -1, 0], [-0.0, 0, 0, 1]]))
    assert np.all(q.max(axis=1) == 1)


def test_hat_vee_inverse_and_cross_product(rng):
    w, x = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", hat(w), x), np.cross(w, x), atol=1e-14)
    np.testing.assert_allclose(vee(hat(w)), w)


def test_exp_log_match_scipy_over_the_whole_range():
    R = Rotation.random(3000, random_state=1)
    np.testing.assert_allclose(so3_log(R.as_matrix()), R.as_rotvec(), atol=1e-13)
    np.testing.assert_allclose(so3_exp(R.as_rotvec()), R.as_matrix(), atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-9, 1e-6, 0.5, np.pi / 2, np.pi - 1e-6,
                                   np.pi - 1e-9, np.pi])
def test_rotation_angle_is_accurate_at_the_extremes(angle):
    axis = np.array([0.36, -0.48, 0.8])
    Ra = Rotation.from_rotvec([0.3, 1.1, -2.0]).as_matrix()
    rel = Rotation.from_rotvec(angle * axis).as_matrix()
    Rb = Ra @ rel
    got = rotation_angle(Ra, Rb)
    assert abs(got - scipy_angle(Ra, Rb)) <= ANGLE_TOL
    assert abs(got - angle) <= ANGLE_TOL
    assert abs(np.linalg.norm(so3_log(rel)) - angle) <= ANGLE_TOL


def test_naive_arccos_would_fail_where_we_do_not():
    rel = Rotation.from_rotvec([1e-9, 0, 0]).as_matrix()
    naive = np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))
    assert naive == 0.0  # the pitfall
    assert abs(rotation_angle(np.eye(3), rel) - 1e-9) < 1e-20


def test_rotation_angle_random_batch_matches_scipy():
    Ra = Rotation.random(5000, random_state=2).as_matrix()
    Rb = Rotation.random(5000, random_state=3).as_matrix()
    np.testing.assert_allclose(rotation_angle(Ra, Rb), scipy_angle(Ra, Rb), atol=ANGLE_TOL, rtol=0)


@given(rotations())
def test_log_angle_in_range_and_exp_inverts_log(R):
    w = so3_log(R)
    theta = np.linalg.norm(w)
    assert 0 <= theta <= np.pi + 1e-15
    np.testing.assert_allclose(so3_exp(w), R, atol=1e-14)
    assert abs(theta - Rotation.from_matrix(R).magnitude()) <= ANGLE_TOL


@given(rotations(), rotations())
def test_angle_symmetric_and_matches_scipy(Ra, Rb):
    ab, ba = rotation_angle(Ra, Rb), rotation_angle(Rb, Ra)
    assert abs(ab - ba) <= ANGLE_TOL
    assert abs(ab - scipy_angle(Ra, Rb)) <= ANGLE_TOL
    assert 0 <= ab <= np.pi


@given(rotations(), rotations(), rotations())
def test_angle_invariant_under_left_and_right_multiplication(Ra, Rb, G):
    base = rotation_angle(Ra, Rb)
    assert abs(rotation_angle(G @ Ra, G @ Rb) - base) <= 1e-11
    assert abs(rotation_angle(Ra @ G, Rb @ G) - base) <= 1e-11


@given(rotations(), rotations(), rotations())
def test_angle_triangle_inequality(Ra, Rb, Rc):
    assert rotation_angle(Ra, Rc) <= rotation_angle(Ra, Rb) + rotation_angle(Rb, Rc) + 1e-11


def test_single_and_batched_shapes():
    R = Rotation.random(4, random_state=5).as_matrix()
    assert so3_log(R[0]).shape == (3,)
    assert so3_log(R).shape == (4, 3)
    assert np.ndim(rotation_angle(R[0], R[1])) == 0
    assert rotation_angle(R).shape == (4,)
    assert matrix_to_quat_wxyz(R[0]).shape == (4,)


def test_rotation_angle_broadcasts_a_single_reference():
    R = Rotation.random(6, random_state=6).as_matrix()
    np.testing.assert_allclose(rotation_angle(R[:1], R), scipy_angle(np.repeat(R[:1], 6, 0), R),
                               atol=ANGLE_TOL)
