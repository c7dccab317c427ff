"""Trajectory alignment (``egocp.geometry.align``): Umeyama SE(3)/Sim(3), origin, the hint."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.conformal import conformal_quantile
from egocp.data import read_tum
from egocp.data.trajectories import associate
from egocp.geometry import Alignment, Poses, align, alignment_hint, geodesic_score, radius_to_extent

from helpers import TUM_FR2_EST, TUM_FR2_GT, need


def _random_poses(n: int = 40, seed: int = 0) -> Poses:
    rng = np.random.default_rng(seed)
    return Poses(Rotation.random(n, random_state=seed).as_matrix(), rng.normal(scale=2.0, size=(n, 3)))


def _random_sim3(seed: int = 1):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(scale=10.0, size=3)
    s = float(rng.uniform(0.2, 5.0))
    return R, t, s


def _transform(poses: Poses, R, t, s) -> Poses:
    """Apply ``x -> s R x + t`` to camera-to-world poses (the frame change a fit must undo)."""
    return Poses(np.einsum("ij,njk->nik", R, poses.R), s * poses.c @ R.T + t)


def _estimate_and_truth(seed: int = 0, n: int = 40):
    """An estimate in its own frame and the truth it maps onto by a known Sim(3)."""
    est = _random_poses(n, seed)
    R, t, s = _random_sim3(seed + 1)
    return est, _transform(est, R, t, s), (R, t, s)


# --- exact recovery ---------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_sim3_recovers_a_known_similarity_exactly(seed):
    est, gt, (R, t, s) = _estimate_and_truth(seed)
    a = align(est, gt, "sim3")
    assert isinstance(a, Alignment) and a.method == "sim3" and a.n_pairs == len(est)
    np.testing.assert_allclose(a.R, R, atol=1e-9)
    np.testing.assert_allclose(a.t, t, atol=1e-9)
    assert abs(a.s - s) < 1e-9
    out = a.apply(est)
    np.testing.assert_allclose(out.R, gt.R, atol=1e-9)
    np.testing.assert_allclose(out.c, gt.c, atol=1e-9)


def test_sim3_is_a_rotation_not_a_reflection_for_mirrored_clouds():
    est = _random_poses(30, 5)
    mirrored = Poses(est.R, est.c * np.array([1.0, 1.0, -1.0]))
    a = align(est, mirrored, "sim3")
    assert np.linalg.det(a.R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(a.R.T @ a.R, np.eye(3), atol=1e-12)


def test_se3_recovers_a_rigid_transform_with_scale_one():
    est = _random_poses(25, 3)
    R, t, _ = _random_sim3(4)
    gt = _transform(est, R, t, 1.0)
    a = align(est, gt, "se3")
    assert a.s == 1.0 and a.method == "se3"
    np.testing.assert_allclose(a.R, R, atol=1e-9)
    np.testing.assert_allclose(a.t, t, atol=1e-9)


def test_se3_keeps_scale_one_where_the_truth_is_scaled():
    est, gt, (_, _, s) = _estimate_and_truth(6)
    assert abs(s - 1.0) > 0.1
    se3, sim3 = align(est, gt, "se3"), align(est, gt, "sim3")
    assert se3.s == 1.0
    res = [np.linalg.norm(a.apply(est).c - gt.c) for a in (se3, sim3)]
    assert res[1] < 1e-9 < res[0]


def test_umeyama_agrees_with_a_general_least_squares_optimum():
    """With noise no transform fits exactly; the closed form must beat nearby ones."""
    est, gt, _ = _estimate_and_truth(7)
    rng = np.random.default_rng(0)
    noisy = Poses(gt.R, gt.c + rng.normal(scale=0.3, size=gt.c.shape))
    a = align(est, noisy, "sim3")
    best = np.sum((a.apply(est).c - noisy.c) ** 2)
    for _ in range(50):
        dR = Rotation.from_rotvec(rng.normal(scale=1e-3, size=3)).as_matrix()
        other = Alignment("sim3", dR @ a.R, a.t + rng.normal(scale=1e-3, size=3),
                          a.s * (1 + rng.normal(scale=1e-3)), a.n_pairs)
        assert np.sum((other.apply(est).c - noisy.c) ** 2) > best


def test_origin_maps_the_first_pose_onto_the_first_truth():
    est = _random_poses(10, 8)
    gt = _random_poses(10, 9)
    a = align(est, gt, "origin")
    assert a.method == "origin" and a.s == 1.0 and a.n_pairs == 1
    first = a.apply(est[0])
    np.testing.assert_allclose(first.R, gt.R[:1], atol=1e-12)
    np.testing.assert_allclose(first.c, gt.c[:1], atol=1e-12)


def test_origin_recovers_a_rigid_transform_from_one_pair():
    est = _random_poses(10, 10)
    R, t, _ = _random_sim3(11)
    gt = _transform(est, R, t, 1.0)
    a = align(est, gt, "origin")
    assert a.apply(est).allclose(gt, atol=1e-9)


def test_none_is_the_identity():
    est = _random_poses(5, 12)
    a = align(est, _random_poses(5, 13), "none")
    assert a.n_pairs == 0 and a.s == 1.0
    np.testing.assert_array_equal(a.R, np.eye(3))
    np.testing.assert_array_equal(a.t, np.zeros(3))
    assert a.apply(est).allclose(est, atol=0)


def test_default_method_is_se3():
    est, gt, _ = _estimate_and_truth(14)
    assert align(est, gt).method == "se3"


@pytest.mark.parametrize("method", ["se3", "sim3"])
def test_n_uses_only_the_first_n_pairs(method):
    est, gt, _ = _estimate_and_truth(15, n=30)
    rng = np.random.default_rng(1)
    c = gt.c.copy()
    c[10:] += rng.normal(scale=50.0, size=(20, 3))          # later pairs disagree wildly
    perturbed = Poses(gt.R, c)
    a = align(est, gt, method, n=10)
    b = align(est, perturbed, method, n=10)
    assert a.n_pairs == b.n_pairs == 10
    np.testing.assert_array_equal(a.R, b.R)
    np.testing.assert_array_equal(a.t, b.t)
    assert a.s == b.s
    assert not np.allclose(align(est, perturbed, method).t, a.t)   # and all pairs differ


def test_alignment_as_dict_is_json():
    est, gt, (R, t, s) = _estimate_and_truth(16)
    d = json.loads(json.dumps(align(est, gt, "sim3", n=12).as_dict()))
    assert set(d) == {"method", "scale", "rotation", "translation", "n_pairs"}
    assert d["method"] == "sim3" and d["n_pairs"] == 12
    np.testing.assert_allclose(d["rotation"], R, atol=1e-9)
    np.testing.assert_allclose(d["translation"], t, atol=1e-9)
    assert d["scale"] == pytest.approx(s, abs=1e-9)


def test_alignment_is_immutable():
    a = align(*_estimate_and_truth(17)[:2], "sim3")
    with pytest.raises(ValueError):
        a.R[0, 0] = 2.0
    with pytest.raises(AttributeError):
        a.s = 2.0


# --- errors -----------------------------------------------------------------------------


def _line(n: int) -> Poses:
    return Poses(np.tile(np.eye(3), (n, 1, 1)), np.outer(np.arange(n, dtype=float), [1.0, 2.0, 3.0]))


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda e, g: align(e, g, "affine"), r"method: expected one of none, origin, se3, sim3, got 'affine'"),
        (lambda e, g: align(e, g[:5]), r"est, gt: mismatched lengths \(10 and 5 poses\)"),
        (lambda e, g: align(e.c, g), r"est: expected egocp.geometry.Poses"),
        (lambda e, g: align(e, g, n=2), r"n: method='se3' needs at least 3 pairs, got 2"),
        (lambda e, g: align(e[:2], g[:2], "sim3"), r"est, gt: method='sim3' needs at least 3 pairs, got 2"),
        (lambda e, g: align(e, g, n=0), r"n: must be a positive number of pairs, got 0"),
        (lambda e, g: align(e, g, n=-3), r"n: must be a positive number of pairs, got -3"),
        (lambda e, g: align(e, g, n=4.0), r"n: expected a positive integer or None, got 4.0"),
        (lambda e, g: align(e, g, n="5"), r"n: expected a positive integer or None, got '5'"),
        (lambda e, g: align(e, g, n=True), r"n: expected a positive integer or None, got True"),
        (lambda e, g: align(e, g, n=11), r"n: asks for the first 11 pairs but est and gt hold only 10"),
        (lambda e, g: align(_line(10), g, "se3"), r"est: the 10 camera centres used for the fit are collinear"),
        (lambda e, g: align(e, _line(10), "sim3"), r"gt: the 10 camera centres used for the fit are collinear"),
        (lambda e, g: align(Poses.identity(10), g, "sim3"), r"est: .* are all identical"),
        (lambda e, g: align(e[:0], g[:0], "origin"), r"method='origin' needs at least 1 pair, got 0"),
        (lambda e, g: alignment_hint(e, g, threshold=0), r"threshold: expected a finite number > 0"),
    ],
)
def test_bad_input_names_the_argument(call, message):
    est, gt, _ = _estimate_and_truth(20, n=10)
    with pytest.raises(ValueError, match=message):
        call(est, gt)


def _scaled(p: Poses, factor: float) -> Poses:
    return Poses(p.R, p.c * factor)


@pytest.mark.parametrize("method", ["se3", "sim3"])
@pytest.mark.parametrize("which, factor, message", [
    ("est", 1e-300, r"^est: the 10 camera centres used for the fit spread over [0-9.e+-]+ units, too small"),
    ("gt", 1e-300, r"^gt: the 10 camera centres used for the fit spread over [0-9.e+-]+ units, too small"),
    ("both", 1e-300, r"^est: .* too small for an se3/sim3 fit in float64"),
    ("est", 1e299, r"^est: .* too large for an se3/sim3 fit in float64"),
    ("both", 1e-200, r"^est: .* too small"),
])
def test_centres_whose_squares_leave_float64_are_refused_in_one_line(method, which, factor, message):
    # centres near 1e-300 made the sim3 scale a ZeroDivisionError (their variance underflows to 0)
    est, gt, _ = _estimate_and_truth(24, n=10)
    est = _scaled(est, factor) if which in ("est", "both") else est
    gt = _scaled(gt, factor) if which in ("gt", "both") else gt
    with pytest.raises(ValueError, match=message) as err:
        align(est, gt, method)
    assert "\n" not in str(err.value) and "rescale" in str(err.value)
    assert alignment_hint(est, gt) is None          # no hint possible, and no traceback either


def test_centres_at_the_edge_of_the_allowed_spread_still_align_exactly():
    est, gt, _ = _estimate_and_truth(25, n=10)
    for factor in (1e-140, 1e140):
        a = align(_scaled(est, factor), _scaled(gt, factor), "sim3")
        np.testing.assert_allclose(a.apply(_scaled(est, factor)).c / factor, gt.c, atol=1e-9)


def test_n_is_ignored_by_none_and_origin_but_still_checked():
    est, gt, _ = _estimate_and_truth(21, n=10)
    assert align(est, gt, "origin", n=1).n_pairs == 1
    assert align(est, gt, "none", n=2).n_pairs == 0
    with pytest.raises(ValueError, match="n: "):
        align(est, gt, "none", n=0)


def test_collinear_first_pairs_are_refused_even_where_all_pairs_span_a_plane():
    line = _line(5)
    est = Poses.concatenate([line, _random_poses(5, 22)])
    gt = _transform(est, *_random_sim3(23))
    align(est, gt, "sim3")                                   # fine on all ten
    with pytest.raises(ValueError, match="collinear"):
        align(est, gt, "sim3", n=5)


# --- the hint ---------------------------------------------------------------------------


def test_hint_names_sim3_for_a_scaled_frame_and_quotes_both_rms():
    est, gt, (_, _, s) = _estimate_and_truth(24)
    rng = np.random.default_rng(2)
    gt = Poses(gt.R, gt.c + rng.normal(scale=1e-3, size=gt.c.shape))
    msg = alignment_hint(est, gt)
    assert msg is not None and "\n" not in msg
    assert "--align sim3" in msg and "different frames" in msg
    before = np.sqrt(np.mean(np.sum((est.c - gt.c) ** 2, axis=1)))
    assert f"{before:.6g}" in msg


def test_hint_names_se3_where_the_scale_is_one():
    est = _random_poses(30, 25)
    R, t, _ = _random_sim3(26)
    gt = _transform(est, R, t, 1.0)
    msg = alignment_hint(est, gt)
    assert msg is not None and "--align se3" in msg


def test_hint_is_none_for_poses_already_in_one_frame():
    est = _random_poses(30, 27)
    rng = np.random.default_rng(3)
    gt = Poses(est.R, est.c + rng.normal(scale=0.1, size=est.c.shape))
    assert alignment_hint(est, gt) is None
    assert alignment_hint(est, est) is None
    assert alignment_hint(est[:2], gt[:2]) is None           # no fit possible: no hint


def test_hint_threshold_is_the_ratio_of_rms_values():
    est, gt, _ = _estimate_and_truth(28)
    rng = np.random.default_rng(4)
    gt = Poses(gt.R, gt.c + rng.normal(scale=0.05, size=gt.c.shape))
    fit = align(est, gt, "sim3")
    before = np.sqrt(np.mean(np.sum((est.c - gt.c) ** 2, axis=1)))
    after = np.sqrt(np.mean(np.sum((fit.apply(est).c - gt.c) ** 2, axis=1)))
    ratio = before / after
    assert alignment_hint(est, gt, threshold=ratio * 0.99) is not None
    assert alignment_hint(est, gt, threshold=ratio * 1.01) is None


# --- the real fr2/desk ORB-SLAM estimate ------------------------------------------------


@pytest.fixture(scope="module")
def fr2_pairs():
    gt = read_tum(need(TUM_FR2_GT))
    est = read_tum(need(TUM_FR2_EST))
    ia, ib = associate(est.timestamps, gt.timestamps, 0.02)
    return est.poses[ia], gt.poses[ib]


def _ape_rmse(est: Poses, gt: Poses) -> float:
    return float(np.sqrt(np.mean(np.sum((est.c - gt.c) ** 2, axis=1))))


def test_real_fr2_desk_sim3_ape_matches_evo(fr2_pairs):
    est, gt = fr2_pairs
    a = align(est, gt, "sim3")
    # evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt -as: RMSE about 6.1 mm
    assert _ape_rmse(a.apply(est), gt) == pytest.approx(0.0061, rel=0.1)
    assert a.s == pytest.approx(1.0, abs=0.01)
    assert _ape_rmse(est, gt) > 1.0                           # unaligned: metres off


def test_real_fr2_desk_se3_is_worse_than_sim3_but_close(fr2_pairs):
    est, gt = fr2_pairs
    se3 = _ape_rmse(align(est, gt, "se3").apply(est), gt)
    sim3 = _ape_rmse(align(est, gt, "sim3").apply(est), gt)
    assert sim3 <= se3 < 0.02


def test_real_fr2_desk_hint_asks_for_alignment(fr2_pairs):
    msg = alignment_hint(*fr2_pairs)
    assert msg is not None and "--align" in msg


def test_real_fr2_desk_conformal_radius_after_sim3(fr2_pairs):
    """The issue: "After a Sim(3) alignment the radius is 0.023 (1.4 deg, 23 mm)"."""
    est, gt = fr2_pairs
    scores = geodesic_score(gt, align(est, gt, "sim3").apply(est))
    q = conformal_quantile(scores, 0.1)
    assert q == pytest.approx(0.023, rel=0.05)
    rot_deg, trans = radius_to_extent(q)
    assert rot_deg == pytest.approx(np.degrees(q))
    assert trans == pytest.approx(q)
