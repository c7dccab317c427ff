"""Split CP: the exact quantile rank, the three variants, coverage metrics, region sizes."""

import math
import warnings
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pandas as pd
import pytest

from egocp.conformal import (
    SplitCP,
    assign_bins,
    conformal_quantile,
    conformal_rank,
    coverage,
    expected_coverage,
    fit_bin_edges,
    q4_identity,
    quantile_bins,
    region_size,
    stratified_coverage,
)

ALPHAS = [0.01, 0.05, 0.1, 0.2, 0.5]


def brute_force_rank(n, alpha):
    """Smallest integer k with k >= (n + 1)(1 - alpha), in exact decimal arithmetic."""
    target = (n + 1) * (1 - Decimal(str(alpha)))
    k = 0
    while k < target:
        k += 1
    return k


@pytest.mark.parametrize("alpha", ALPHAS)
def test_rank_matches_the_definition_for_every_n_up_to_2000(alpha):
    for n in range(1, 2001):
        assert conformal_rank(n, alpha) == brute_force_rank(n, alpha), (n, alpha)


def test_exact_where_float_arithmetic_is_off_by_one():
    # the pitfall: in floats 1 - 0.7 = 0.30000000000000004, so ceil(10 * (1 - 0.7)) = 4
    wrong = [n for n in range(1, 2001) if math.ceil((n + 1) * (1 - 0.7)) != brute_force_rank(n, 0.7)]
    assert len(wrong) > 100
    for n in wrong:
        assert conformal_rank(n, 0.7) == brute_force_rank(n, 0.7)
    assert conformal_rank(9, 0.7) == 3


def test_documented_examples():
    s = np.arange(1.0, 30.0)  # n = 29
    assert conformal_quantile(s[:9], 0.1) == 9.0  # n = 9: the maximum
    assert conformal_quantile(s, 0.1) == 27.0  # n = 29: the 27th smallest
    with pytest.warns(UserWarning, match="too few"):
        assert conformal_quantile(s[:8], 0.1) == math.inf  # n = 8


def test_quantile_is_the_kth_smallest_of_unsorted_scores_with_ties(rng):
    for n in (1, 2, 10, 57, 1000):
        s = rng.integers(0, 20, size=n).astype(float)
        for alpha in ALPHAS:
            k = conformal_rank(n, alpha)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                q = conformal_quantile(s, alpha)
            assert q == (math.inf if k > n else np.sort(s)[k - 1])


def test_alpha_may_be_given_exactly():
    assert conformal_rank(9, Fraction(1, 10)) == conformal_rank(9, "0.1") == conformal_rank(9, 0.1) == 9
    assert conformal_rank(9, Decimal("0.1")) == 9


@pytest.mark.parametrize("alpha", [0, 1, -0.1, 1.5, float("nan"), "x"])
def test_alpha_outside_open_interval_is_refused(alpha):
    with pytest.raises(ValueError, match="alpha"):
        conformal_quantile([1.0, 2.0], alpha)
    if alpha != "x":
        with pytest.raises(ValueError, match="alpha"):
            SplitCP(alpha)


@pytest.mark.parametrize(
    "scores, message",
    [([], r"scores: is empty"), ([1.0, np.nan, 2.0], r"scores: non-finite value nan at index 1"),
     ([[1.0, 2.0]], r"scores: expected a 1-D array")],
)
def test_bad_scores_are_refused(scores, message):
    with pytest.raises(ValueError, match=message):
        conformal_quantile(scores, 0.1)
    with pytest.raises(ValueError, match=message):
        SplitCP(0.1).calibrate(scores)


def test_expected_coverage_band():
    for n in (10, 19, 100, 1000):
        e = expected_coverage(n, 0.1)
        assert 0.9 <= e < 0.9 + 1 / (n + 1)


def test_standard_cp_threshold_and_covers():
    cp = SplitCP(0.1).calibrate(np.arange(1.0, 20.0))
    assert cp.mode_ == "standard" and cp.n_cal_ == 19 and cp.q_hat_ == 18.0
    assert cp.threshold().shape == ()
    np.testing.assert_array_equal(cp.threshold(n=3), [18.0] * 3)
    np.testing.assert_array_equal(cp.covers([18.0, 18.0001, 0.0]), [True, False, True])


def test_normalized_cp_scales_the_radius_by_sigma():
    s = np.array([1.0, 4.0, 9.0, 16.0, 25.0])
    sigma = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    cp = SplitCP(0.2).calibrate(s, sigma=sigma)
    assert cp.mode_ == "normalized"
    assert cp.q_hat_ == 5.0  # k = ceil(6 * 0.8) = 5th smallest of s / sigma = 1..5
    np.testing.assert_allclose(cp.threshold(sigma=[0.5, 2.0]), [2.5, 10.0])
    np.testing.assert_array_equal(cp.covers([2.5, 10.5], sigma=[0.5, 2.0]), [True, False])


def test_mondrian_cp_has_one_threshold_per_bin_and_refuses_unknown_bins():
    s = np.r_[np.arange(1.0, 20.0), 100 + np.arange(1.0, 20.0)]
    bins = np.r_[np.zeros(19, int), np.ones(19, int)]
    cp = SplitCP(0.1).calibrate(s, bins=bins)
    assert cp.mode_ == "mondrian" and cp.q_by_bin_ == {0: 18.0, 1: 118.0}
    assert cp.n_by_bin_ == {0: 19, 1: 19}
    np.testing.assert_array_equal(cp.threshold(bins=[1, 0, 1]), [118.0, 18.0, 118.0])
    np.testing.assert_array_equal(cp.covers([50.0, 50.0], bins=[0, 1]), [False, True])
    with pytest.raises(ValueError, match=r"bins: label 2 at index 1 was not in the calibration bins"):
        cp.threshold(bins=[0, 2])


def test_mondrian_with_too_small_a_bin_warns_and_covers_everything_there():
    with pytest.warns(UserWarning, match="bin 'b' has only 3"):
        cp = SplitCP(0.1).calibrate(np.arange(23.0), bins=["a"] * 20 + ["b"] * 3)
    assert cp.q_by_bin_["b"] == math.inf


def test_mondrian_normalized_combination():
    cp = SplitCP(0.5).calibrate([1.0, 2.0, 30.0, 40.0], sigma=[1.0, 1.0, 10.0, 10.0], bins=[0, 0, 1, 1])
    assert cp.mode_ == "mondrian-normalized"
    np.testing.assert_allclose(cp.threshold(sigma=[2.0, 2.0], bins=[0, 1]), [4.0, 8.0])


@pytest.mark.parametrize("sigma, message", [([1.0, 0.0, 1.0], r"sigma: must be finite and > 0, got 0.0 at index 1"),
                                            ([1.0, 1.0, -2.0], r"at index 2"),
                                            ([1.0, np.inf, 1.0], r"got inf at index 1"),
                                            ([1.0, 1.0], r"sigma: expected shape \(3,\)")])
def test_bad_sigma_is_refused_never_dropped(sigma, message):
    with pytest.raises(ValueError, match=message):
        SplitCP(0.1).calibrate([1.0, 2.0, 3.0], sigma=sigma)


def test_threshold_needs_the_inputs_it_was_calibrated_with():
    with pytest.raises(RuntimeError, match="calibrate"):
        SplitCP(0.1).threshold()
    cp = SplitCP(0.1).calibrate(np.arange(30.0), sigma=np.ones(30))
    with pytest.raises(ValueError, match="sigma: required"):
        cp.threshold()
    with pytest.raises(ValueError, match="bins: given"):
        cp.threshold(sigma=[1.0], bins=[0])
    with pytest.raises(ValueError, match="sigma: given"):
        SplitCP(0.1).calibrate(np.arange(30.0)).covers([1.0], sigma=[1.0])
    with pytest.raises(ValueError, match=r"bins: expected shape \(3,\)"):
        SplitCP(0.1).calibrate(np.arange(3.0), bins=[0, 1])


def test_coverage_and_errors():
    assert coverage([True, False, True, True]) == 0.75
    assert coverage(np.array([1, 0])) == 0.5
    with pytest.raises(ValueError, match="non-empty"):
        coverage([])
    with pytest.raises(ValueError, match="booleans"):
        coverage([0.5, 1.0])


def test_quantile_bins_have_equal_counts_even_with_ties():
    b = quantile_bins(np.zeros(10), 4)
    assert np.bincount(b).tolist() == [3, 2, 3, 2]            # rank * 4 // 10 for ranks 0..9
    assert b.tolist() == sorted(b.tolist())                    # tied values: broken by frame order
    for n in range(4, 40):                                      # sizes differ by at most one, whatever n
        counts = np.bincount(quantile_bins(np.ones(n), 4), minlength=4)
        assert counts.sum() == n and counts.max() - counts.min() <= 1
    v = np.arange(100.0)[::-1]
    b = quantile_bins(v, 4)
    assert set(np.flatnonzero(b == 3)) == set(range(25))  # the largest 25 values


def test_stratified_coverage_table():
    covered = np.array([True] * 8)
    covered[[6, 7]] = False
    strata = np.arange(8.0)
    t = stratified_coverage(covered, strata, n_bins=4)
    assert isinstance(t, pd.DataFrame)
    assert list(t.columns) == ["bin", "n", "n_covered", "coverage", "lo", "hi"]
    assert t.n.tolist() == [2, 2, 2, 2]
    assert t.coverage.tolist() == [1.0, 1.0, 1.0, 0.0]
    assert t.lo.tolist() == [0, 2, 4, 6] and t.hi.tolist() == [1, 3, 5, 7]
    with pytest.raises(ValueError, match="mismatched lengths"):
        stratified_coverage(covered[:3], strata)


def test_q4_by_own_score_equals_the_identity_for_standard_cp(rng):
    for _ in range(20):
        cal, test = rng.lognormal(size=500), rng.lognormal(size=2000)
        cp = SplitCP(0.1).calibrate(cal)
        cov = cp.covers(test)
        c = coverage(cov)
        top = stratified_coverage(cov, test).coverage.iloc[-1]
        assert top == pytest.approx(q4_identity(c), abs=1 / 500)
    assert q4_identity(0.9) == pytest.approx(0.6)
    assert q4_identity(0.5) == 0.0
    np.testing.assert_allclose(q4_identity(np.array([0.75, 1.0])), [0.0, 1.0])


def test_bins_fitted_on_calibration_apply_to_test():
    edges = fit_bin_edges(np.arange(1.0, 101.0), 4)
    np.testing.assert_allclose(edges, [25.75, 50.5, 75.25])
    np.testing.assert_array_equal(assign_bins([0.0, 25.75, 26.0, 1000.0], edges), [0, 0, 1, 3])


def test_region_size_in_degrees_and_scene_units():
    size = region_size(np.array([np.radians(10.0), 10.0]), "geodesic")
    np.testing.assert_allclose(size.rotation_deg, [10.0, 180.0])
    np.testing.assert_allclose(size.translation, [np.radians(10.0), 10.0])
    cp = SplitCP(0.1).calibrate(np.full(20, 0.5))
    r = cp.region_size(w_rot=4.0, w_trans=0.25)
    assert r.rotation_deg == pytest.approx(np.degrees(0.25)) and r.translation == pytest.approx(1.0)
