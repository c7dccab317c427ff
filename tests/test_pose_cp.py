"""egocp.PoseCP: the pose-level conformal estimator.

Coverage over random exchangeable resplits (as in ``test_coverage_validity``), the
threshold as the exact conformal quantile of the remembered score, the balanced weight
fitted on calibration pairs only, ``contains`` against ``covers``, the region's rotation
bound at its edge, sigma/bins pass-through to :class:`SplitCP`, errors, the
infinite-threshold warning, a real TUM trajectory and the example script.
"""

import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from scipy.stats import norm

from egocp import PoseCP
from egocp.conformal import SplitCP, conformal_quantile, expected_coverage, region_size
from egocp.geometry import SCORE_KINDS, Poses, balanced_rotation_weight, rotation_angle, score
from egocp.conformal import min_calibration_size
from helpers import REAL, TUM_EST, TUM_GT, need
from strategies import rotations

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "pose_cp_tum.py"
ALPHA = 0.1


def noisy_pairs(rng, n, rot_scale=0.05, trans_scale=0.1):
    """``n`` random true poses and predictions with heavy-tailed, heteroscedastic noise.

    Rotation noise: a random axis times ``rot_scale * lognormal`` radians (clipped below pi);
    centre noise: ``trans_scale * lognormal`` times a Gaussian direction (scene units).
    """
    true = Poses(Rotation.random(n, random_state=rng.integers(2**31)).as_matrix(),
                 rng.normal(scale=3.0, size=(n, 3)))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.minimum(rot_scale * rng.lognormal(sigma=0.7, size=n), 3.0)
    noise = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    c = true.c + trans_scale * rng.lognormal(sigma=0.7, size=(n, 1)) * rng.normal(size=(n, 3))
    return true, Poses(true.R @ noise, c)


def rotate_about_centre(p: Poses, rotvec) -> Poses:
    """``p`` with its rotation turned by ``rotvec`` (radians, camera frame), centre kept."""
    return Poses(p.R @ Rotation.from_rotvec(np.atleast_2d(rotvec)).as_matrix(), p.c.copy())


def real_pairs():
    """The fr1/xyz RGBD-SLAM estimate and ground truth, paired by timestamp (<= 20 ms)."""
    from egocp.data import read_tum
    from egocp.data.trajectories import associate

    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    ia, ib = associate(est.timestamps, gt.timestamps, 0.02)
    return gt.poses[ib], est.poses[ia]


# coverage over random exchangeable splits -----------------------------------------------

N_CAL = [19, 50]
N_TEST = 200
RESPLITS = 300
N_CHECKS = len(N_CAL) * (len(SCORE_KINDS) + 1) + 1
Z = norm.ppf(1 - 0.001 / (2 * N_CHECKS))


def mean_coverage_band(covs, n, slack=0.0):
    covs = np.asarray(covs)
    tol = Z * covs.std(ddof=1) / np.sqrt(len(covs)) + slack
    return covs.mean(), 1 - ALPHA - tol, 1 - ALPHA + 1 / (n + 1) + tol, tol


@pytest.mark.slow
@pytest.mark.parametrize("n", N_CAL)
@pytest.mark.parametrize("kind", SCORE_KINDS)
def test_coverage_validity_over_random_splits(kind, n):
    rng = np.random.default_rng(1000 * n + SCORE_KINDS.index(kind))
    true, pred = noisy_pairs(rng, n + N_TEST)
    covs = []
    for _ in range(RESPLITS):
        p = rng.permutation(n + N_TEST)
        cal, test = p[:n], p[n:]
        pcp = PoseCP(ALPHA, score=kind, w_rot=2.0, w_trans=0.5).calibrate(true[cal], pred[cal])
        covs.append(pcp.covers(true[test], pred[test]).mean())
    mean, lo, hi, tol = mean_coverage_band(covs, n)
    assert lo <= mean <= hi, f"{kind} n={n}: mean coverage {mean:.4f} outside [{lo:.4f}, {hi:.4f}]"
    assert abs(mean - expected_coverage(n, ALPHA)) <= tol


@pytest.mark.slow
@pytest.mark.parametrize("n", N_CAL)
def test_balanced_weight_keeps_coverage(n):
    # the weight is a median of the calibration pairs: not exactly exchangeable, so a
    # small slack (0.01) on top of the Monte-Carlo band
    rng = np.random.default_rng(7 + n)
    true, pred = noisy_pairs(rng, n + N_TEST)
    covs = []
    for _ in range(RESPLITS):
        p = rng.permutation(n + N_TEST)
        cal, test = p[:n], p[n:]
        pcp = PoseCP(ALPHA, w_rot="balanced").calibrate(true[cal], pred[cal])
        covs.append(pcp.covers(true[test], pred[test]).mean())
    mean, lo, hi, _ = mean_coverage_band(covs, n, slack=0.01)
    assert lo <= mean <= hi, f"balanced n={n}: mean coverage {mean:.4f} outside [{lo:.4f}, {hi:.4f}]"


# the threshold and the remembered score ----------------------------------------------------

@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 60), kind=st.sampled_from(SCORE_KINDS),
       alpha=st.sampled_from([0.05, 0.1, 0.2, 0.5]),
       w_rot=st.floats(0.0, 100.0), w_trans=st.floats(0.01, 100.0))
def test_threshold_is_the_conformal_quantile_of_the_remembered_score(seed, n, kind, alpha, w_rot, w_trans):
    true, pred = noisy_pairs(np.random.default_rng(seed), n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pcp = PoseCP(alpha, score=kind, w_rot=w_rot, w_trans=w_trans).calibrate(true, pred)
        q = conformal_quantile(score(true, pred, kind, w_rot, w_trans), alpha)
    expected = score(true, pred, kind, w_rot=w_rot, w_trans=w_trans)
    np.testing.assert_array_equal(pcp.scores(true, pred), expected)
    np.testing.assert_array_equal(pcp.calibration_scores_, expected)
    assert float(pcp.threshold()) == q == pcp.threshold_
    assert (pcp.w_rot_, pcp.w_trans_, pcp.n_cal_, pcp.mode_) == (w_rot, w_trans, n, "standard")
    assert pcp.length_scale_ is None
    np.testing.assert_array_equal(pcp.covers(true, pred), expected <= q)


def test_calibrate_returns_self_and_recalibration_replaces_the_fit(rng):
    a, pa = noisy_pairs(rng, 40)
    b, pb = noisy_pairs(rng, 30, rot_scale=0.5, trans_scale=2.0)
    pcp = PoseCP(w_rot="balanced")
    assert pcp.calibrate(a, pa) is pcp
    first = (pcp.w_rot_, pcp.threshold_)
    pcp.calibrate(b, pb)
    assert pcp.n_cal_ == 30 and (pcp.w_rot_, pcp.threshold_) != first
    assert pcp.w_rot_ == pytest.approx(balanced_rotation_weight(rotation_angle(b.R, pb.R),
                                                                np.linalg.norm(b.c - pb.c, axis=1)), rel=0, abs=0)


# the balanced weight: calibration pairs only ---------------------------------------------

def test_balanced_weight_is_fitted_on_calibration_pairs_only(rng):
    cal, pcal = noisy_pairs(rng, 101)
    test, ptest = noisy_pairs(rng, 80, rot_scale=0.5, trans_scale=0.01)  # very different errors
    expected = balanced_rotation_weight(rotation_angle(cal.R, pcal.R), np.linalg.norm(cal.c - pcal.c, axis=1))
    pcp = PoseCP(ALPHA, w_rot="balanced").calibrate(cal, pcal)
    assert pcp.w_rot_ == expected
    assert pcp.length_scale_ == pytest.approx(math.sqrt(expected), rel=1e-15)
    before = (pcp.w_rot_, pcp.threshold_)
    covered = pcp.covers(test, ptest)
    pcp.contains(ptest, test)
    pcp.region_size()
    assert (pcp.w_rot_, pcp.threshold_) == before  # using test data changes nothing
    np.testing.assert_array_equal(covered, score(test, ptest, "geodesic", expected, 1.0) <= pcp.threshold_)
    pooled = Poses.concatenate([cal, test]), Poses.concatenate([pcal, ptest])
    pooled_w = balanced_rotation_weight(rotation_angle(pooled[0].R, pooled[1].R),
                                        np.linalg.norm(pooled[0].c - pooled[1].c, axis=1))
    assert abs(pooled_w - expected) > 0.1 * expected  # the check above would see a leak
    # the same calibration pairs give the same weight whatever the test set
    other = PoseCP(ALPHA, w_rot="balanced").calibrate(cal, pcal)
    other.covers(*noisy_pairs(rng, 50))
    assert other.w_rot_ == expected


def test_balanced_weight_scales_with_w_trans_and_balances_each_scores_own_parts(rng):
    true, pred = noisy_pairs(rng, 60)
    l2 = balanced_rotation_weight(rotation_angle(true.R, pred.R), np.linalg.norm(true.c - pred.c, axis=1))
    assert PoseCP(w_rot="balanced", w_trans=4.0).calibrate(true, pred).w_rot_ == pytest.approx(4.0 * l2, rel=1e-15)
    for kind in ("chordal", "vector"):
        pcp = PoseCP(score=kind, w_rot="balanced").calibrate(true, pred)
        rot = score(true, pred, kind, 1.0, 0.0)
        trans = score(true, pred, kind, 0.0, 1.0)
        assert pcp.w_rot_ == pytest.approx(balanced_rotation_weight(rot, trans), rel=1e-15)
        # a median rotation part then weighs as much as a median translation part
        assert pcp.w_rot_ * np.median(rot) ** 2 == pytest.approx(np.median(trans) ** 2, rel=1e-12)


# contains against covers ----------------------------------------------------------------

@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(9, 40), kind=st.sampled_from(SCORE_KINDS),
       w_rot=st.one_of(st.just("balanced"), st.floats(0.1, 10.0)))
def test_contains_agrees_with_covers(seed, n, kind, w_rot):
    rng = np.random.default_rng(seed)
    cal, pcal = noisy_pairs(rng, n)
    true, pred = noisy_pairs(rng, 12)
    pcp = PoseCP(ALPHA, score=kind, w_rot=w_rot).calibrate(cal, pcal)
    covered = pcp.covers(true, pred)
    for i in range(len(true)):
        single = pcp.contains(pred[i:i + 1], true[i:i + 1])
        assert single.shape == (1,) and single[0] == covered[i]
    np.testing.assert_array_equal(pcp.contains(pred, true), covered)  # paired
    # one region, many candidates
    j = int(rng.integers(len(pred)))
    many = pcp.contains(pred[j:j + 1], true)
    centre = Poses(np.repeat(pred.R[j:j + 1], len(true), 0), np.repeat(pred.c[j:j + 1], len(true), 0))
    np.testing.assert_array_equal(many, pcp.scores(true, centre) <= pcp.threshold_)
    assert pcp.contains(pred[j:j + 1], true[:0]).shape == (0,)


@settings(max_examples=60)
@given(R=rotations(), seed=st.integers(0, 2**32 - 1), w_trans=st.one_of(st.just(0.0), st.floats(1e-6, 1e3)),
       w_rot=st.one_of(st.just("balanced"), st.floats(0.5, 50.0)))
def test_rotation_just_beyond_the_bound_is_outside_and_just_within_is_inside(R, seed, w_trans, w_rot):
    rng = np.random.default_rng(seed)
    cal, pcal = noisy_pairs(rng, 40, rot_scale=0.02, trans_scale=0.05)
    if w_rot == "balanced" and w_trans == 0:
        w_trans = 1.0
    pcp = PoseCP(ALPHA, "geodesic", w_rot=w_rot, w_trans=w_trans).calibrate(cal, pcal)
    bound = float(pcp.region_size().rotation_deg)
    centre = Poses(R[None], rng.normal(size=(1, 3)))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    assert 0 < bound <= 180
    event("whole rotation range" if bound > 180 * (1 - 1e-8) else "edge")
    if bound > 180 * (1 - 1e-8):  # translation dominates the radius: every rotation is inside
        assert math.sqrt(pcp.w_rot_) * np.pi <= pcp.threshold_ * (1 + 1e-8)
        assert pcp.contains(centre, rotate_about_centre(centre, axis * np.pi))[0]
        return
    theta = np.radians(bound)
    inside = rotate_about_centre(centre, axis * theta * (1 - 1e-9))
    outside = rotate_about_centre(centre, axis * theta * (1 + 1e-9))
    assert pcp.contains(centre, inside)[0]
    assert not pcp.contains(centre, outside)[0]
    assert pcp.covers(inside, centre)[0] and not pcp.covers(outside, centre)[0]


def test_centre_just_beyond_the_translation_bound_is_outside(rng):
    cal, pcal = noisy_pairs(rng, 40)
    pcp = PoseCP(ALPHA, "chordal", w_rot=3.0, w_trans=2.0).calibrate(cal, pcal)
    r = pcp.region_size()
    assert float(r.translation) == pytest.approx(pcp.threshold_ / math.sqrt(2.0), rel=1e-15)
    centre = Poses(np.eye(3)[None], np.zeros((1, 3)))
    d = np.array([[0.6, 0.0, 0.8]]) * float(r.translation)
    cands = Poses(np.repeat(np.eye(3)[None], 2, 0), np.vstack([d * (1 - 1e-9), d * (1 + 1e-9)]))
    assert pcp.contains(centre, cands).tolist() == [True, False]


# sigma and bins go through to SplitCP ---------------------------------------------------------

def test_normalized_and_mondrian_pass_through(rng):
    cal, pcal = noisy_pairs(rng, 120)
    test, ptest = noisy_pairs(rng, 50)
    s_cal = rng.uniform(0.5, 2.0, 120)
    s_test = rng.uniform(0.5, 2.0, 50)
    b_cal, b_test = rng.integers(0, 3, 120), rng.integers(0, 3, 50)
    scores = score(cal, pcal, "geodesic", 2.0, 1.0)
    t_scores = score(test, ptest, "geodesic", 2.0, 1.0)

    pcp = PoseCP(ALPHA, w_rot=2.0).calibrate(cal, pcal, sigma=s_cal)
    ref = SplitCP(ALPHA).calibrate(scores, sigma=s_cal)
    assert pcp.mode_ == "normalized" and pcp.threshold_ == ref.q_hat_
    np.testing.assert_array_equal(pcp.threshold(sigma=s_test), ref.threshold(sigma=s_test))
    np.testing.assert_array_equal(pcp.covers(test, ptest, sigma=s_test), ref.covers(t_scores, sigma=s_test))
    np.testing.assert_array_equal(pcp.contains(ptest, test, sigma=s_test), ref.covers(t_scores, sigma=s_test))
    rs, expect = pcp.region_size(sigma=s_test), region_size(ref.threshold(sigma=s_test), "geodesic", 2.0, 1.0)
    np.testing.assert_array_equal(rs.rotation_deg, expect.rotation_deg)
    np.testing.assert_array_equal(rs.translation, expect.translation)
    one = pcp.contains(ptest[:1], test, sigma=s_test[0])  # one prediction, its one sigma
    centre = Poses(np.repeat(ptest.R[:1], 50, 0), np.repeat(ptest.c[:1], 50, 0))
    np.testing.assert_array_equal(one, score(test, centre, "geodesic", 2.0, 1.0) <= ref.q_hat_ * s_test[0])
    with pytest.raises(ValueError, match="sigma: required"):
        pcp.covers(test, ptest)

    pcp = PoseCP(ALPHA, w_rot=2.0).calibrate(cal, pcal, bins=b_cal)
    ref = SplitCP(ALPHA).calibrate(scores, bins=b_cal)
    assert pcp.mode_ == "mondrian" and pcp.threshold_ == ref.q_by_bin_
    np.testing.assert_array_equal(pcp.threshold(bins=b_test), ref.threshold(bins=b_test))
    np.testing.assert_array_equal(pcp.covers(test, ptest, bins=b_test), ref.covers(t_scores, bins=b_test))
    np.testing.assert_array_equal(pcp.contains(ptest[:1], test, bins=[b_test[0]]),
                                  pcp.contains(ptest[:1], test, bins=b_test[0]))
    assert "3 bins" in repr(pcp)
    with pytest.raises(ValueError, match="bins: given, but"):
        PoseCP(ALPHA).calibrate(cal, pcal).covers(test, ptest, bins=b_test)

    pcp = PoseCP(ALPHA, w_rot=2.0).calibrate(cal, pcal, sigma=s_cal, bins=b_cal)
    ref = SplitCP(ALPHA).calibrate(scores, sigma=s_cal, bins=b_cal)
    assert pcp.mode_ == "mondrian-normalized"
    np.testing.assert_array_equal(pcp.covers(test, ptest, sigma=s_test, bins=b_test),
                                  ref.covers(t_scores, sigma=s_test, bins=b_test))


# errors ----------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, message", [
    ({"alpha": 0}, r"^alpha: "), ({"alpha": 1.0}, r"^alpha: "), ({"alpha": -0.1}, r"^alpha: "),
    ({"alpha": "x"}, r"^alpha: "),
    ({"score": "euclidean"}, r"^score: expected one of \('geodesic', 'chordal', 'vector'\)"),
    ({"w_rot": -1.0}, r"^w_rot: must be finite and >= 0"), ({"w_rot": math.nan}, r"^w_rot: "),
    ({"w_rot": math.inf}, r"^w_rot: "), ({"w_rot": "balance"}, r"^w_rot: .*'balanced'"),
    ({"w_rot": None}, r"^w_rot: "), ({"w_rot": True}, r"^w_rot: "),
    ({"w_trans": -2}, r"^w_trans: must be finite"), ({"w_trans": "balanced"}, r"^w_trans: "),
    ({"w_rot": 0, "w_trans": 0.0}, r"^w_rot, w_trans: need a positive weight \(both are 0"),
    ({"w_rot": "balanced", "w_trans": 0}, r"^w_rot, w_trans: .*balanced"),
])
def test_bad_arguments_name_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PoseCP(**kwargs)


def test_parameters_changed_after_construction_are_checked_at_calibrate(rng):
    pcp = PoseCP()
    pcp.score = "nope"
    with pytest.raises(ValueError, match="^score: "):
        pcp.calibrate(*noisy_pairs(rng, 10))


@pytest.mark.parametrize("method", ["scores", "covers", "contains", "threshold", "region_size"])
def test_methods_before_calibrate_say_call_calibrate_first(method, rng):
    true, pred = noisy_pairs(rng, 3)
    args = {"scores": (true, pred), "covers": (true, pred), "contains": (pred, true)}.get(method, ())
    with pytest.raises(RuntimeError, match=rf"PoseCP.{method}: .*call calibrate\(true, pred\) first"):
        getattr(PoseCP(), method)(*args)


def test_bad_pose_inputs(rng):
    from egocp.data import Trajectory

    true, pred = noisy_pairs(rng, 10)
    with pytest.raises(ValueError, match=r"true: got a Trajectory .*associate"):
        PoseCP().calibrate(Trajectory(np.arange(10.0), true), pred)
    with pytest.raises(ValueError, match=r"pred: expected egocp.geometry.Poses .*got ndarray"):
        PoseCP().calibrate(true, pred.R)
    with pytest.raises(ValueError, match=r"true, pred: mismatched lengths: true=10, pred=9"):
        PoseCP().calibrate(true, pred[:9])
    with pytest.raises(ValueError, match=r"true, pred: empty"):
        PoseCP().calibrate(true[:0], pred[:0])
    with pytest.raises(ValueError, match=r"w_rot='balanced': cannot fit .*median"):
        PoseCP(w_rot="balanced").calibrate(true, true)  # exact predictions: no scale
    pcp = PoseCP().calibrate(true, pred)
    with pytest.raises(ValueError, match=r"true, pred: mismatched lengths"):
        pcp.covers(true, pred[:3])
    with pytest.raises(ValueError, match=r"pred, candidates: expected one predicted pose .*len\(pred\)=2, len\(candidates\)=3"):
        pcp.contains(pred[:2], true[:3])
    with pytest.raises(ValueError, match=r"candidates: expected egocp.geometry.Poses"):
        pcp.contains(pred[:1], true.c)
    sig = PoseCP().calibrate(true, pred, sigma=np.ones(10))
    with pytest.raises(ValueError, match=r"sigma: one predicted pose takes one sigma .*\(2,\)"):
        sig.contains(pred[:1], true[:4], sigma=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"sigma: must be finite and > 0"):
        sig.contains(pred[:1], true[:4], sigma=-1.0)


def test_vector_score_has_no_region_size_but_covers(rng):
    true, pred = noisy_pairs(rng, 30)
    pcp = PoseCP(score="vector").calibrate(true, pred)
    with pytest.raises(ValueError, match=r"score='vector': the region has no rotation or translation extent"):
        pcp.region_size()
    assert pcp.covers(true, pred).mean() >= 0.9


# too few calibration pairs ---------------------------------------------------------------

def test_infinite_threshold_is_reported_honestly(rng):
    true, pred = noisy_pairs(rng, 8)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pcp = PoseCP(0.1).calibrate(true, pred)
    assert len(caught) == 1, [str(w.message) for w in caught]
    msg = str(caught[0].message)
    assert "n_cal=8" in msg and "alpha=0.1" in msg and "at least 9 pairs" in msg
    assert caught[0].filename == __file__  # points at the caller's line
    assert math.isinf(float(pcp.threshold())) and math.isinf(pcp.threshold_)
    r = pcp.region_size()
    assert float(r.rotation_deg) == 180.0 and math.isinf(float(r.translation))
    assert pcp.covers(*noisy_pairs(rng, 5, rot_scale=1.0)).all()
    assert "threshold_=inf" in repr(pcp)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isfinite(PoseCP(0.1).calibrate(*noisy_pairs(rng, 9)).threshold_)
    with pytest.warns(UserWarning, match=r"n_cal=18 .* at least 19 pairs \(ceil\(1/alpha\) - 1\)"):
        PoseCP(0.05, score="chordal").calibrate(*noisy_pairs(rng, 18))


def test_small_mondrian_bin_warns_with_the_count_needed(rng):
    true, pred = noisy_pairs(rng, 25)
    bins = np.array([0] * 20 + [1] * 5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pcp = PoseCP(0.1).calibrate(true, pred, bins=bins)
    assert len(caught) == 1
    msg = str(caught[0].message)
    assert "1 Mondrian bin(s)" in msg and "1 (5)" in msg and "at least 9 pairs" in msg
    assert math.isinf(pcp.threshold_[1]) and math.isfinite(pcp.threshold_[0])
    r = pcp.region_size(bins=np.array([0, 1]))
    assert r.rotation_deg[1] == 180.0 and math.isinf(r.translation[1]) and math.isfinite(r.translation[0])


@pytest.mark.parametrize("alpha, n", [(0.1, 9), (0.05, 19), (0.3, 3), (0.2, 4), (0.5, 1), (0.15, 6), (0.01, 99)])
def test_min_calibration_size_is_the_smallest_finite_n(alpha, n):
    assert min_calibration_size(alpha) == n
    scores = np.arange(1.0, n + 1.0)
    assert math.isfinite(conformal_quantile(scores, alpha))
    if n > 1:
        with pytest.warns(UserWarning):
            assert math.isinf(conformal_quantile(scores[:-1], alpha))


def test_repr_shows_parameters_and_state(rng):
    pcp = PoseCP(0.2, "chordal", w_rot="balanced", w_trans=2.0)
    assert repr(pcp) == "PoseCP(alpha=0.2, score='chordal', w_rot='balanced', w_trans=2.0; not calibrated)"
    pcp.calibrate(*noisy_pairs(rng, 30))
    assert re.fullmatch(r"PoseCP\(alpha=0\.2, score='chordal', w_rot='balanced', w_trans=2\.0; "
                        r"standard, n_cal=30, w_rot_=\S+, threshold_=\S+\)", repr(pcp))


def test_exported_from_the_package_with_docstrings():
    import inspect

    import egocp
    import egocp.pose_cp

    assert egocp.PoseCP is egocp.pose_cp.PoseCP and "PoseCP" in egocp.__all__
    for name in ("calibrate", "scores", "covers", "contains", "threshold", "region_size"):
        doc = inspect.getdoc(getattr(PoseCP, name))
        assert "Returns" in doc and "shape" in doc, name
    with pytest.raises(AttributeError):
        egocp.NoSuchThing


# a real trajectory --------------------------------------------------------------------------

def test_real_fr1_xyz_random_split_covers_near_nominal():
    true, pred = real_pairs()
    n = len(true)
    assert n > 700
    order = np.random.default_rng(0).permutation(n)
    cal, test = order[: n // 2], order[n // 2:]
    pcp = PoseCP(ALPHA, w_rot="balanced").calibrate(true[cal], pred[cal])
    cov = pcp.covers(true[test], pred[test]).mean()
    assert abs(cov - 0.9) <= 0.05, cov
    r = pcp.region_size()
    assert 0.1 < float(r.rotation_deg) < 10 and 0.005 < float(r.translation) < 0.2  # degrees, metres
    # the mean over random splits is k / (n + 1) (fixed weights: exact)
    covs = []
    for seed in range(100):
        order = np.random.default_rng(seed).permutation(n)
        cal, test = order[: n // 2], order[n // 2:]
        covs.append(PoseCP(ALPHA).calibrate(true[cal], pred[cal]).covers(true[test], pred[test]).mean())
    covs = np.asarray(covs)
    tol = 4 * covs.std(ddof=1) / np.sqrt(len(covs))
    assert abs(covs.mean() - expected_coverage(n // 2, ALPHA)) <= tol


# the example script -------------------------------------------------------------------------

def _run_example(*args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, str(EXAMPLE), *args], capture_output=True, text=True,
                          timeout=120, env=env, cwd=ROOT)


def test_example_script_prints_region_and_coverage():
    need(TUM_EST), need(TUM_GT)
    proc = _run_example(str(REAL), "--seed", "0")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    assert "786 estimate/ground-truth pairs" in out and "393 calibration, 393 test" in out
    m = re.search(r"region: rotation ([\d.]+) deg .*translation ([\d.]+) m", out)
    assert m, out
    true, pred = real_pairs()
    order = np.random.default_rng(0).permutation(len(true))
    pcp = PoseCP(ALPHA, w_rot="balanced").calibrate(true[order[:393]], pred[order[:393]])
    r = pcp.region_size()
    assert float(m.group(1)) == pytest.approx(float(r.rotation_deg), abs=1e-3)
    assert float(m.group(2)) == pytest.approx(float(r.translation), abs=1e-4)
    cov = float(re.search(r"test coverage: ([\d.]+)", out).group(1))
    assert cov == pytest.approx(pcp.covers(true[order[393:]], pred[order[393:]]).mean(), abs=1e-3)


def test_example_script_without_the_data_exits_with_a_clear_message(tmp_path):
    proc = _run_example(str(tmp_path))
    assert proc.returncode != 0
    assert "tum_fr1_xyz_rgbdslam_estimate.txt" in proc.stderr and str(tmp_path) in proc.stderr
    assert "Traceback" not in proc.stderr
