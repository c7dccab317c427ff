"""The torch twins in ``egocp.geometry.torch`` agree with the numpy functions.

Every twin is compared with its numpy counterpart in float64 (to 1e-10) on random
rotations and on the edge cases where rotation code usually breaks: the identity, angles
of 1e-9 rad, pi - 1e-9 and exactly pi. Gradients are checked with ``gradcheck`` at
generic points and for finiteness where the score is zero. Every comparison runs on the
CPU and, where available, on CUDA; float32 is checked with a looser tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

import egocp.geometry as G
import egocp.geometry.torch as T

TOL64 = 1e-10
TOL32 = 1e-5

DEVICES = [
    "cpu",
    pytest.param(
        "cuda",
        marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA is not available"),
    ),
]
DTYPES = [pytest.param(torch.float64, id="float64"), pytest.param(torch.float32, id="float32")]


def _unit_axes(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _rotations_with_angle(angle: float, n: int = 16, seed: int = 1) -> np.ndarray:
    return Rotation.from_rotvec(_unit_axes(n, seed) * angle).as_matrix()


#: name -> (N, 3, 3) float64 rotations.
ROTATIONS = {
    "random": Rotation.random(64, random_state=0).as_matrix(),
    "identity": np.tile(np.eye(3), (4, 1, 1)),
    "angle_1e-9": _rotations_with_angle(1e-9),
    "angle_pi_minus_1e-9": _rotations_with_angle(np.pi - 1e-9),
    "angle_pi": np.concatenate(
        [
            _rotations_with_angle(np.pi),
            # half turns about the coordinate axes: w is exactly 0 (canonical-sign case)
            np.stack([np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                      np.diag([-1.0, -1.0, 1.0])]),
        ]
    ),
}
CASES = list(ROTATIONS)
# In float32 a rotation within 1e-7 of a half turn cannot tell its axis from the opposite
# one, so the sign of log/quaternion is arbitrary there; those cases are compared up to
# that ambiguity in dedicated tests.
NEAR_PI = {"angle_pi_minus_1e-9", "angle_pi"}


def every_case_dtype_and_device(test):
    """Parametrise ``test`` over ``case`` in CASES, ``dtype`` in DTYPES and ``device`` in DEVICES.

    The same as stacking the three ``pytest.mark.parametrize`` decorators, ``case`` nearest
    the test: ids read ``case-dtype-device``.
    """
    for name, values in (("case", CASES), ("dtype", DTYPES), ("device", DEVICES)):
        test = pytest.mark.parametrize(name, values)(test)
    return test


def _tol(dtype) -> float:
    return TOL64 if dtype == torch.float64 else TOL32


def _tensor(x: np.ndarray, device: str, dtype) -> torch.Tensor:
    return torch.as_tensor(x, dtype=dtype, device=device)


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().to("cpu", torch.float64).numpy()


def _poses(R: np.ndarray, seed: int = 0) -> G.Poses:
    return G.Poses(R, np.random.default_rng(seed).normal(size=(len(R), 3)))


def _pred_poses(true: G.Poses, rel_R: np.ndarray, seed: int = 7) -> G.Poses:
    """Predictions whose rotation error relative to ``true`` is ``rel_R``."""
    c = true.c + 0.1 * np.random.default_rng(seed).normal(size=true.c.shape)
    return G.Poses(true.R @ rel_R, c)


def _skip_near_pi_in_float32(case: str, dtype) -> None:
    if dtype == torch.float32 and case in NEAR_PI:
        pytest.skip("float32 cannot resolve the axis sign within 1e-7 of pi (tested separately)")


def _assert_close(actual: torch.Tensor, expected: np.ndarray, dtype, device: str) -> None:
    assert actual.device.type == device
    assert actual.dtype == dtype
    assert actual.shape == expected.shape
    np.testing.assert_allclose(_np(actual), expected, rtol=0, atol=_tol(dtype))


# --- rotations --------------------------------------------------------------------------


@every_case_dtype_and_device
def test_quat_wxyz_to_matrix_matches_numpy_for_either_quaternion_sign(case, dtype, device):
    q = G.matrix_to_quat_wxyz(ROTATIONS[case])
    q = np.concatenate([q, -q])  # q and -q are the same rotation
    _assert_close(T.quat_wxyz_to_matrix(_tensor(q, device, dtype)), G.quat_wxyz_to_matrix(q),
                  dtype, device)


@every_case_dtype_and_device
def test_matrix_to_quat_wxyz_matches_numpy(case, dtype, device):
    R = ROTATIONS[case]
    _skip_near_pi_in_float32(case, dtype)
    _assert_close(T.matrix_to_quat_wxyz(_tensor(R, device, dtype)), G.matrix_to_quat_wxyz(R),
                  dtype, device)


@every_case_dtype_and_device
def test_so3_exp_matches_numpy(case, dtype, device):
    omega = Rotation.from_matrix(ROTATIONS[case]).as_rotvec()
    _assert_close(T.so3_exp(_tensor(omega, device, dtype)), G.so3_exp(omega), dtype, device)


@every_case_dtype_and_device
def test_so3_log_matches_numpy(case, dtype, device):
    R = ROTATIONS[case]
    _skip_near_pi_in_float32(case, dtype)
    _assert_close(T.so3_log(_tensor(R, device, dtype)), G.so3_log(R), dtype, device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("case", sorted(NEAR_PI))
def test_float32_near_pi_quaternion_and_log_are_right_up_to_the_axis_sign(case, device):
    R = ROTATIONS[case]
    Rt = _tensor(R, device, torch.float32)
    q = _np(T.matrix_to_quat_wxyz(Rt))
    dots = np.abs(np.einsum("ni,ni->n", q, G.matrix_to_quat_wxyz(R)))
    np.testing.assert_allclose(dots, 1.0, atol=TOL32)
    omega = T.so3_log(Rt)
    np.testing.assert_allclose(np.linalg.norm(_np(omega), axis=1), G.rotation_angle(R), atol=TOL32)
    np.testing.assert_allclose(_np(T.so3_exp(omega)), R, atol=TOL32)


@every_case_dtype_and_device
def test_rotation_angle_of_one_rotation_matches_numpy_and_scipy(case, dtype, device):
    R = ROTATIONS[case]
    angle = T.rotation_angle(_tensor(R, device, dtype))
    _assert_close(angle, G.rotation_angle(R), dtype, device)
    scipy_angle = Rotation.from_matrix(R).magnitude()
    np.testing.assert_allclose(_np(angle), scipy_angle, rtol=0, atol=_tol(dtype))


@every_case_dtype_and_device
def test_rotation_angle_between_two_rotations_matches_numpy(case, dtype, device):
    rel = ROTATIONS[case]
    Ra = Rotation.random(len(rel), random_state=3).as_matrix()
    Rb = Ra @ rel  # the angle of Ra^T Rb is the case's angle
    angle = T.rotation_angle(_tensor(Ra, device, dtype), _tensor(Rb, device, dtype))
    _assert_close(angle, G.rotation_angle(Ra, Rb), dtype, device)
    np.testing.assert_allclose(_np(angle), Rotation.from_matrix(rel).magnitude(), atol=_tol(dtype))


def test_rotation_angle_at_tiny_angle_is_not_rounded_to_zero():
    angle = T.rotation_angle(torch.as_tensor(ROTATIONS["angle_1e-9"]))
    np.testing.assert_allclose(angle.numpy(), 1e-9, rtol=1e-6)


# --- scores -----------------------------------------------------------------------------

WEIGHTS = [pytest.param(1.0, 1.0, id="w1-1"), pytest.param(2.5, 0.3, id="w2.5-0.3")]


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("w_rot,w_trans", WEIGHTS)
@pytest.mark.parametrize("case", CASES)
def test_geodesic_score_matches_numpy(case, w_rot, w_trans, dtype, device):
    true = _poses(Rotation.random(len(ROTATIONS[case]), random_state=5).as_matrix())
    pred = _pred_poses(true, ROTATIONS[case])
    got = T.geodesic_score(T.as_torch_poses(true, device, dtype), T.as_torch_poses(pred, device, dtype),
                           w_rot=w_rot, w_trans=w_trans)
    _assert_close(got, G.geodesic_score(true, pred, w_rot=w_rot, w_trans=w_trans), dtype, device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("kind", ["chordal", "vector"])
@pytest.mark.parametrize("w_rot,w_trans", WEIGHTS)
@pytest.mark.parametrize("case", CASES)
def test_euclidean_score_matches_numpy(case, w_rot, w_trans, kind, dtype, device):
    if kind == "vector":
        _skip_near_pi_in_float32(case, dtype)  # the stored quaternion's sign is ambiguous
    true = _poses(Rotation.random(len(ROTATIONS[case]), random_state=5).as_matrix())
    pred = _pred_poses(true, ROTATIONS[case])
    got = T.euclidean_score(T.as_torch_poses(true, device, dtype),
                            T.as_torch_poses(pred, device, dtype), kind=kind,
                            w_rot=w_rot, w_trans=w_trans)
    want = G.euclidean_score(true, pred, kind=kind, w_rot=w_rot, w_trans=w_trans)
    _assert_close(got, want, dtype, device)


def test_euclidean_score_rejects_an_unknown_kind():
    p = _poses(ROTATIONS["random"][:3])
    with pytest.raises(ValueError, match="kind"):
        T.euclidean_score(p, p, kind="geodesic")


# --- SE(3) group operations -------------------------------------------------------------


def _assert_poses_close(actual: T.TorchPoses, expected: G.Poses, dtype, device) -> None:
    _assert_close(actual.R, expected.R, dtype, device)
    _assert_close(actual.c, expected.c, dtype, device)


@every_case_dtype_and_device
def test_relative_pose_and_compose_match_numpy(case, dtype, device):
    a = _poses(Rotation.random(len(ROTATIONS[case]), random_state=11).as_matrix(), seed=1)
    b = _pred_poses(a, ROTATIONS[case])
    ta, tb = T.as_torch_poses(a, device, dtype), T.as_torch_poses(b, device, dtype)
    rel = T.relative_pose(ta, tb)
    _assert_poses_close(rel, G.relative_pose(a, b), dtype, device)
    rel_np = G.relative_pose(a, b)
    _assert_poses_close(T.compose(ta, T.as_torch_poses(rel_np, device, dtype)),
                        G.compose(a, rel_np), dtype, device)
    # compose undoes relative_pose
    _assert_poses_close(T.compose(ta, rel), b, dtype, device)


@every_case_dtype_and_device
def test_se3_log_matches_numpy(case, dtype, device):
    _skip_near_pi_in_float32(case, dtype)
    rel = _poses(ROTATIONS[case], seed=2)
    _assert_close(T.se3_log(T.as_torch_poses(rel, device, dtype)), G.se3_log(rel), dtype, device)


@every_case_dtype_and_device
def test_se3_exp_matches_numpy(case, dtype, device):
    omega = Rotation.from_matrix(ROTATIONS[case]).as_rotvec()
    rho = np.random.default_rng(4).normal(size=omega.shape)
    xi = np.concatenate([rho, omega], axis=1)
    _assert_poses_close(T.se3_exp(_tensor(xi, device, dtype)), G.se3_exp(xi), dtype, device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("exponent", ["scalar", "per_pose"])
@pytest.mark.parametrize("case", CASES)
def test_se3_power_matches_numpy(case, exponent, dtype, device):
    _skip_near_pi_in_float32(case, dtype)
    rel = _poses(ROTATIONS[case], seed=3)
    k = 2.5 if exponent == "scalar" else np.linspace(-1.0, 3.0, len(rel))
    k_t = k if exponent == "scalar" else _tensor(k, device, dtype)
    got = T.se3_power(T.as_torch_poses(rel, device, dtype), k_t)
    _assert_poses_close(got, G.se3_power(rel, k), dtype, device)


@pytest.mark.parametrize("device", DEVICES)
def test_se3_power_of_one_returns_the_motion_and_of_zero_the_identity(device):
    rel = _poses(ROTATIONS["random"][:8], seed=3)
    t = T.as_torch_poses(rel, device, torch.float64)
    _assert_poses_close(T.se3_power(t, 1.0), rel, torch.float64, device)
    _assert_poses_close(T.se3_power(t, 0.0), G.Poses.identity(8), torch.float64, device)


# --- numpy inputs -----------------------------------------------------------------------


def test_numpy_poses_are_accepted_and_give_cpu_float64_tensors():
    true = _poses(ROTATIONS["random"][:10])
    pred = _pred_poses(true, ROTATIONS["random"][10:20])
    cases = {
        "geodesic": (T.geodesic_score(true, pred), G.geodesic_score(true, pred)),
        "chordal": (T.euclidean_score(true, pred, "chordal"), G.euclidean_score(true, pred, "chordal")),
        "vector": (T.euclidean_score(true, pred, "vector"), G.euclidean_score(true, pred, "vector")),
        "se3_log": (T.se3_log(true), G.se3_log(true)),
        "relative_R": (T.relative_pose(true, pred).R, G.relative_pose(true, pred).R),
        "compose_c": (T.compose(true, pred).c, G.compose(true, pred).c),
        "power_R": (T.se3_power(true, 0.5).R, G.se3_power(true, 0.5).R),
    }
    for name, (got, want) in cases.items():
        assert isinstance(got, torch.Tensor), name
        assert got.dtype == torch.float64 and got.device.type == "cpu", name
        np.testing.assert_allclose(got.numpy(), want, atol=TOL64, err_msg=name)


def test_numpy_poses_mix_with_cpu_float64_torch_poses():
    true = _poses(ROTATIONS["random"][:10])
    pred = _pred_poses(true, ROTATIONS["random"][10:20])
    got = T.geodesic_score(true, T.as_torch_poses(pred))
    np.testing.assert_allclose(got.numpy(), G.geodesic_score(true, pred), atol=TOL64)


def test_numpy_arrays_are_accepted_by_the_rotation_functions():
    R = ROTATIONS["random"]
    np.testing.assert_allclose(T.so3_log(R).numpy(), G.so3_log(R), atol=TOL64)
    np.testing.assert_allclose(T.rotation_angle(R).numpy(), G.rotation_angle(R), atol=TOL64)
    np.testing.assert_allclose(T.matrix_to_quat_wxyz(R).numpy(), G.matrix_to_quat_wxyz(R), atol=TOL64)


# --- gradients --------------------------------------------------------------------------


def _generic_pair(n: int = 4, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Rotation pairs whose relative angle is well inside (0, pi)."""
    Ra = Rotation.random(n, random_state=seed).as_matrix()
    angles = np.linspace(0.3, 2.5, n)
    rel = Rotation.from_rotvec(_unit_axes(n, seed + 1) * angles[:, None]).as_matrix()
    return Ra, Ra @ rel


def test_gradcheck_rotation_angle_at_generic_points():
    Ra, Rb = _generic_pair()
    Ra = torch.tensor(Ra, requires_grad=True)
    Rb = torch.tensor(Rb, requires_grad=True)
    assert torch.autograd.gradcheck(T.rotation_angle, (Ra, Rb))
    assert torch.autograd.gradcheck(lambda R: T.rotation_angle(R), (Ra,))


@pytest.mark.parametrize("w_rot,w_trans", WEIGHTS)
def test_gradcheck_geodesic_score_at_generic_points(w_rot, w_trans):
    Ra, Rb = _generic_pair()
    rng = np.random.default_rng(0)
    args = tuple(torch.tensor(x, requires_grad=True)
                 for x in (Ra, rng.normal(size=(4, 3)), Rb, rng.normal(size=(4, 3))))

    def f(Ra, ca, Rb, cb):
        return T.geodesic_score(T.TorchPoses(Ra, ca), T.TorchPoses(Rb, cb), w_rot=w_rot, w_trans=w_trans)

    assert torch.autograd.gradcheck(f, args)


def test_gradcheck_geodesic_score_through_rotation_vectors():
    """The typical training use: poses parametrised by rotation vectors."""
    rng = np.random.default_rng(1)
    omega = torch.tensor(rng.uniform(-1.0, 1.0, size=(4, 3)), requires_grad=True)
    c = torch.tensor(rng.normal(size=(4, 3)), requires_grad=True)
    true = _poses(Rotation.random(4, random_state=2).as_matrix())

    def f(omega, c):
        return T.geodesic_score(true, T.TorchPoses(T.so3_exp(omega), c))

    assert torch.autograd.gradcheck(f, (omega, c))


def test_gradients_are_finite_at_zero_error():
    R = torch.tensor(ROTATIONS["random"][:5], requires_grad=True)
    c = torch.tensor(np.random.default_rng(0).normal(size=(5, 3)), requires_grad=True)
    Rb = R.detach().clone().requires_grad_(True)
    cb = c.detach().clone().requires_grad_(True)

    score = T.geodesic_score(T.TorchPoses(R, c), T.TorchPoses(Rb, cb))
    np.testing.assert_allclose(score.detach().numpy(), 0.0, atol=1e-12)
    gR, gc, gRb, gcb = torch.autograd.grad(score.sum(), (R, c, Rb, cb))
    for g in (gR, gc, gRb, gcb):
        assert torch.isfinite(g).all()
    # no centre error: no pull on the centres
    assert torch.count_nonzero(gc) == 0 and torch.count_nonzero(gcb) == 0
    # at the cone's apex the documented (sub)gradient is 0: nothing pulls on the rotations
    for g in (gR, gRb):
        assert (torch.linalg.matrix_norm(g) <= 1e-100).all()

    R2 = R.detach().clone().requires_grad_(True)
    Rb2 = R.detach().clone().requires_grad_(True)
    angle = T.rotation_angle(R2, Rb2)
    np.testing.assert_allclose(angle.detach().numpy(), 0.0, atol=1e-12)
    for g in torch.autograd.grad(angle.sum(), (R2, Rb2)):
        assert torch.isfinite(g).all()
        assert (torch.linalg.matrix_norm(g) <= 1e-100).all()

    eye = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1).requires_grad_(True)
    (g,) = torch.autograd.grad(T.rotation_angle(eye).sum(), (eye,))
    assert torch.isfinite(g).all()


@pytest.mark.parametrize("case", ["angle_1e-9", "angle_pi_minus_1e-9"])
def test_gradients_are_finite_near_the_ends_of_the_angle_range(case):
    Ra = torch.tensor(Rotation.random(len(ROTATIONS[case]), random_state=3).as_matrix(),
                      requires_grad=True)
    Rb = (Ra.detach() @ torch.as_tensor(ROTATIONS[case])).requires_grad_(True)
    c = torch.zeros(len(Ra), 3, dtype=torch.float64)
    for out in (T.rotation_angle(Ra, Rb), T.geodesic_score(T.TorchPoses(Ra, c), T.TorchPoses(Rb, c))):
        for g in torch.autograd.grad(out.sum(), (Ra, Rb)):
            assert torch.isfinite(g).all()


def test_so3_exp_at_zero_has_the_generators_as_its_jacobian():
    zero = torch.zeros(3, dtype=torch.float64)
    J = torch.autograd.functional.jacobian(lambda w: T.so3_exp(w[None])[0], zero)  # (3, 3, 3)
    assert torch.isfinite(J).all()
    for k in range(3):
        np.testing.assert_allclose(J[..., k].numpy(), G.hat(np.eye(3)[k]), atol=1e-12)


def test_so3_log_at_identity_has_a_finite_jacobian_that_inverts_exp():
    eye = torch.eye(3, dtype=torch.float64)
    J = torch.autograd.functional.jacobian(lambda R: T.so3_log(R[None])[0], eye)  # (3, 3, 3)
    assert torch.isfinite(J).all()
    # along the tangent directions hat(e_k) the derivative of log at I is e_k
    for k in range(3):
        direction = torch.as_tensor(G.hat(np.eye(3)[k]))
        np.testing.assert_allclose((J * direction).sum(dim=(-2, -1)).numpy(), np.eye(3)[k], atol=1e-12)


def test_so3_log_of_exact_identity_batch_has_finite_gradient():
    eye = torch.eye(3, dtype=torch.float64).repeat(3, 1, 1).requires_grad_(True)
    (g,) = torch.autograd.grad(T.so3_log(eye).sum(), (eye,))
    assert torch.isfinite(g).all()
    zero = torch.zeros(3, 3, dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(T.so3_exp(zero).sum(), (zero,))
    assert torch.isfinite(g).all()
