"""Geodesic and Euclidean scores, and region extents."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.geometry import Poses, euclidean_score, geodesic_score, radius_to_extent, score, so3_exp


def pair(n, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    a = Poses(Rotation.random(n, random_state=seed).as_matrix(), rng.normal(size=(n, 3)))
    b = Poses(Rotation.random(n, random_state=seed + 1).as_matrix(), rng.normal(size=(n, 3)) * scale)
    return a, b


@pytest.mark.parametrize("n, chunk", [(1, 4096), (1000, 7), (4097, 4096), (10000, 4096)])
def test_geodesic_matches_scipy_route_across_chunk_boundaries(n, chunk):
    a, b = pair(n)
    theta = (Rotation.from_matrix(a.R).inv() * Rotation.from_matrix(b.R)).magnitude()
    ref = np.sqrt(theta**2 + ((a.c - b.c) ** 2).sum(1))
    np.testing.assert_allclose(geodesic_score(a, b, chunk=chunk), ref, atol=1e-12, rtol=0)


def test_geodesic_weights_and_symmetry():
    a, b = pair(100, 3)
    theta = (Rotation.from_matrix(a.R).inv() * Rotation.from_matrix(b.R)).magnitude()
    d2 = ((a.c - b.c) ** 2).sum(1)
    np.testing.assert_allclose(geodesic_score(a, b, w_rot=4.0, w_trans=0.25),
                               np.sqrt(4 * theta**2 + 0.25 * d2), atol=1e-12)
    np.testing.assert_allclose(geodesic_score(a, b), geodesic_score(b, a), atol=1e-12)
    assert np.all(geodesic_score(a, a) < 1e-7)


def test_geodesic_uses_camera_centres_not_w2c_translations():
    # same centre, different rotation: the translation part must be zero
    R = Rotation.from_rotvec([[0, 0, 0], [0, 0, 0.5]]).as_matrix()
    c = np.array([[3.0, 4.0, 5.0], [3.0, 4.0, 5.0]])
    a, b = Poses(R[:1], c[:1]), Poses(R[1:], c[1:])
    assert geodesic_score(a, b)[0] == pytest.approx(0.5, abs=1e-14)
    _, ta = a.to_w2c()
    _, tb = b.to_w2c()
    assert np.linalg.norm(ta - tb) > 1  # the world-to-camera translations do differ


def test_chordal_is_monotone_in_angle_for_rotation_alone():
    angles = np.linspace(0, np.pi, 200)
    R = so3_exp(angles[:, None] * np.array([[0.0, 0.6, 0.8]]))
    a = Poses(np.tile(np.eye(3), (200, 1, 1)), np.zeros((200, 3)))
    b = Poses(R, np.zeros((200, 3)))
    ch = euclidean_score(a, b, "chordal")
    np.testing.assert_allclose(ch, 2 * np.sqrt(2) * np.sin(angles / 2), atol=1e-12)
    assert np.all(np.diff(ch) > 0)


def test_chordal_and_vector_definitions():
    a, b = pair(50, 5)
    d2 = ((a.c - b.c) ** 2).sum(1)
    fro2 = ((a.R - b.R) ** 2).sum((1, 2))
    np.testing.assert_allclose(euclidean_score(a, b, "chordal", 2.0, 3.0), np.sqrt(2 * fro2 + 3 * d2))
    qa, ta = a.to_w2c()
    qb, tb = b.to_w2c()
    np.testing.assert_allclose(euclidean_score(a, b, "vector"),
                               np.linalg.norm(np.hstack([qa, ta]) - np.hstack([qb, tb]), axis=1))
    with pytest.raises(ValueError, match="kind"):
        euclidean_score(a, b, "cosine")


def test_score_dispatch_and_argument_errors():
    a, b = pair(5)
    np.testing.assert_array_equal(score(a, b, "geodesic"), geodesic_score(a, b))
    with pytest.raises(ValueError, match=r"mismatched lengths: true=5, pred=4"):
        geodesic_score(a, b[:4])
    with pytest.raises(ValueError, match="w_rot"):
        geodesic_score(a, b, w_rot=-1)
    with pytest.raises(ValueError, match="pred: expected egocp.geometry.Poses"):
        geodesic_score(a, b.R)
    with pytest.raises(ValueError, match="score kind"):
        score(a, b, "manhattan")


@pytest.mark.parametrize("kind", ["geodesic", "chordal"])
@pytest.mark.parametrize("w_rot, w_trans", [(1.0, 1.0), (4.0, 0.01)])
def test_region_extent_is_exactly_on_the_boundary(kind, w_rot, w_trans):
    radius = 0.7
    rot_deg, trans = radius_to_extent(radius, kind, w_rot, w_trans)
    ident = Poses.identity(1)
    turned = Poses(so3_exp(np.radians(rot_deg) * np.array([[0, 0, 1.0]])), np.zeros((1, 3)))
    shifted = Poses(np.eye(3)[None], np.array([[trans, 0, 0]]))
    s = score(ident, turned, kind, w_rot, w_trans)[0], score(ident, shifted, kind, w_rot, w_trans)[0]
    np.testing.assert_allclose(s, [radius, radius], rtol=1e-12)


def test_region_extent_caps_at_half_turn_and_handles_inf():
    rot, trans = radius_to_extent(np.array([10.0, np.inf]), "geodesic")
    np.testing.assert_array_equal(rot, [180.0, 180.0])
    assert trans[1] == np.inf
    with pytest.raises(ValueError, match="vector"):
        radius_to_extent(1.0, "vector")


def test_the_balanced_weight_makes_median_rotation_and_centre_errors_weigh_the_same():
    from egocp.geometry import balanced_rotation_weight

    rng = np.random.default_rng(3)
    theta = rng.gamma(2.0, 0.01, size=501)          # rad
    dist = rng.gamma(2.0, 40.0, size=501)           # scene units (mm-like)
    w = balanced_rotation_weight(theta, dist)
    assert np.median(np.sqrt(w) * theta) == pytest.approx(np.median(dist))
    # units: centre errors 1000x larger (m -> mm) give a weight 1e6 x larger; the score scales with them
    assert balanced_rotation_weight(theta, 1000 * dist) == pytest.approx(1e6 * w)
    # with the weight, the rotation part is no longer negligible (with w_rot = 1 it is < 0.01% here)
    assert np.median(theta ** 2 / (theta ** 2 + dist ** 2)) < 1e-4
    assert 0.2 < np.median(w * theta ** 2 / (w * theta ** 2 + dist ** 2)) < 0.8
    # the region's rotation bound is then finite: a threshold of 2 median centre errors admits
    # about 2 median rotation errors
    deg, _ = radius_to_extent(2 * np.median(dist), "geodesic", w, 1.0)
    assert float(deg) == pytest.approx(np.degrees(2 * np.median(theta)))


@pytest.mark.parametrize("bad, match", [
    (([], []), "non-empty"), (([0.1, 0.2], [1.0]), "equal"), (([0.1, -0.2], [1.0, 2.0]), "finite and >= 0"),
    (([0.1, np.nan], [1.0, 2.0]), "finite"), (([0.0, 0.0, 0.1], [1.0, 2.0, 3.0]), "median rotation error"),
    (([0.1, 0.2], [0.0, 0.0]), "must both be > 0")])
def test_the_balanced_weight_refuses_what_has_no_scale(bad, match):
    from egocp.geometry import balanced_rotation_weight

    with pytest.raises(ValueError, match=match):
        balanced_rotation_weight(*bad)


@pytest.mark.slow
@pytest.mark.parametrize("n", [50, 1000])
def test_a_weight_fitted_on_the_calibration_pairs_keeps_coverage(n):
    """The weight is fitted on the calibration pairs only; split CP's coverage survives within a point."""
    from egocp.conformal import SplitCP
    from egocp.geometry import balanced_rotation_weight

    rng = np.random.default_rng(n)
    size = n + 400
    theta = rng.gamma(2.0, 0.01, size) * rng.lognormal(0, 0.5, size)
    dist = rng.gamma(2.0, 40.0, size) * rng.lognormal(0, 0.5, size)
    covs = []
    for _ in range(400):
        p = rng.permutation(size)
        cal, test = p[:n], p[n:]
        w = balanced_rotation_weight(theta[cal], dist[cal])
        s = np.sqrt(w * theta ** 2 + dist ** 2)
        covs.append(SplitCP(0.1).calibrate(s[cal]).covers(s[test]).mean())
    assert 0.89 <= np.mean(covs) <= 0.9 + 1 / (n + 1) + 0.01
