"""Intervals that resample the calibration part with the test part: SplitCP's thresholds in every
replicate, honest coverage of the method's stratum coverage on i.i.d. data, wider with blocks
on autocorrelated data; the block chosen on the calibration part."""

import warnings

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from egocp.conformal.calibration_block import (autocorrelation, calibration_block_length,
                                               leave_block_out_misses)
from egocp.conformal.intervals import coverage_interval
from egocp.conformal.resampled import (_row_quantiles, block_sensitivity, paired_difference,
                                       recalibrated_coverage_interval, resample_part)
from egocp.conformal.split import SplitCP, conformal_rank
from egocp.conformal.strata import calibration_edges, conditional_coverage


def _ar1(rng, n, phi):
    """A stationary AR(1) series with unit variance."""
    e = rng.normal(size=n) * np.sqrt(1 - phi ** 2)
    z = np.empty(n)
    z[0] = rng.normal()
    for i in range(1, n):
        z[i] = phi * z[i - 1] + e[i]
    return z


def _draw(rng, size):
    """Difficulty d ~ U(0, 1) and score d * Exp(1): the top quartile of d is under-covered."""
    d = rng.random(size)
    return d, d * rng.exponential(size=size)


def _split_cp_replicate(cal, test, cal_sigma, test_sigma, cal_bins, test_bins, ci, ti, alpha):
    """One replicate's coverage by SplitCP itself (a test bin absent from the resample: inf)."""
    cp = SplitCP(alpha)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cp.calibrate(cal[ci], sigma=None if cal_sigma is None else cal_sigma[ci],
                     bins=None if cal_bins is None else cal_bins[ci])
    if cal_bins is None:
        return cp.covers(test[ti], sigma=None if test_sigma is None else test_sigma[ti]).mean()
    tb = test_bins[ti]
    seen = np.isin(tb, list(cp.q_by_bin_))
    cov = np.ones(len(ti), dtype=bool)
    cov[seen] = cp.covers(test[ti][seen], sigma=None if test_sigma is None else test_sigma[ti][seen], bins=tb[seen])
    return cov.mean()


@pytest.mark.filterwarnings("ignore:SplitCP. bin 'c' has only")
@pytest.mark.parametrize("mode", ["standard", "normalized", "mondrian", "mondrian-normalized"])
@pytest.mark.parametrize("groups", [False, True])
def test_every_replicate_is_split_cp_recalibrated_on_the_resampled_calibration(mode, groups):
    rng = np.random.default_rng(3)
    n_cal, n_test, alpha = 90, 70, 0.1
    cal, test = rng.exponential(size=n_cal), rng.exponential(size=n_test)
    sig = ("normalized" in mode)
    cal_sigma, test_sigma = (rng.uniform(0.5, 2, n_cal), rng.uniform(0.5, 2, n_test)) if sig else (None, None)
    mondrian = mode.startswith("mondrian")
    cal_bins = rng.choice(["a", "b", "c"], n_cal, p=[0.6, 0.35, 0.05]) if mondrian else None
    test_bins = rng.choice(["a", "b", "c"], n_test) if mondrian else None
    cal_groups = np.repeat(np.arange(9), 10) if groups else None       # 9 units: whole units drawn
    test_groups = np.repeat(np.arange(2), 35) if groups else None      # 2 series: blocks within each
    res = recalibrated_coverage_interval(cal, test, alpha, cal_sigma=cal_sigma, test_sigma=test_sigma,
                                         cal_bins=cal_bins, test_bins=test_bins, block=(7, 5), cal_groups=cal_groups,
                                         test_groups=test_groups, n_resamples=40, seed=11)
    assert res.mode == mode
    assert res.cal.scheme == ("units" if groups else "blocks") and res.test.scheme == "blocks"
    assert res.cal.block == (None if groups else 7) and res.test.block == 5
    rng2 = np.random.default_rng(11)
    _, cal_rows = resample_part(n_cal, 40, block=7, groups=cal_groups, seed=rng2)
    _, test_rows = resample_part(n_test, 40, block=5, groups=test_groups, seed=rng2)
    expected = [_split_cp_replicate(cal, test, cal_sigma, test_sigma, cal_bins, test_bins, ci, ti, alpha)
                for ci, ti in zip(cal_rows, test_rows)]
    np.testing.assert_array_equal(res.replicates, expected)
    whole = _split_cp_replicate(cal, test, cal_sigma, test_sigma, cal_bins, test_bins,
                                np.arange(n_cal), np.arange(n_test), alpha)
    assert res.estimate == whole


def test_resampled_edges_are_the_calibration_edges_and_units_need_eight():
    rng = np.random.default_rng(0)
    d = rng.random((5, 57))
    d[1, :9] = np.nan
    d[2, 3] = d[2, 4]                                                  # a tie
    probs = np.arange(1, 4) / 4
    got = _row_quantiles(d, probs)
    for row, g in zip(d, got):
        np.testing.assert_array_equal(g, calibration_edges(row, 4))
    assert np.isnan(_row_quantiles(np.full((1, 4), np.nan), probs)).all()
    part, rows = resample_part(80, 6, block=4, groups=np.repeat(np.arange(8), 10), seed=0)
    assert part.scheme == "units" and part.n_units == 8 and len(rows) == 6
    assert all(len(r) % 10 == 0 and (np.diff(r.reshape(-1, 10), axis=1) == 1).all() for r in rows)
    part, rows = resample_part(70, 6, block=4, groups=np.repeat(np.arange(7), 10), seed=0)
    assert part.scheme == "blocks" and part.block == 4 and rows.shape == (6, 70)


def test_on_iid_data_the_interval_covers_the_methods_stratum_coverage_where_the_fixed_one_does_not():
    """200 simulated calibration/test pairs of 200 rows each. The target is what the method
    covers on such data, E over calibration sets of P(covered | stratum): k/(n+1) overall and,
    for the top quartile of the calibration-edged difficulty, a Monte Carlo of the exact
    conditional coverage F(q_hat, edge) over 4000 calibration sets."""
    rng = np.random.default_rng(123)
    alpha, n, reps, boot = 0.1, 200, 200, 100
    d, s = _draw(rng, (4000, n))
    k = conformal_rank(n, alpha)
    q = np.partition(s, k - 1, axis=1)[:, k - 1]
    e3 = np.quantile(d, 0.75, axis=1)
    x, w = leggauss(32)
    xs = (x[None, :] + 1) / 2 * (1 - e3[:, None]) + e3[:, None]     # P(d E <= q | d > e3), d ~ U(e3, 1)
    truth_q4 = float(((1 - np.exp(-q[:, None] / xs)) * w).sum(axis=1).mean() / 2)
    truth_all = k / (n + 1)
    hits = np.zeros((2, 2))
    widths = np.zeros((2, 2))
    for rep in range(reps):
        cd, cs = _draw(rng, n)
        td, ts = _draw(rng, n)
        res = recalibrated_coverage_interval(cs, ts, alpha, cal_difficulty=cd, test_difficulty=td, block=1,
                                             n_resamples=boot, seed=rep)
        covered = SplitCP(alpha).calibrate(cs).covers(ts)
        fixed_all = coverage_interval(covered, block=1, n_resamples=boot, seed=rep)
        fixed_q4 = conditional_coverage(covered, td, cd, block=1, n_resamples=boot, seed=rep).strata[3].interval
        q4 = res.strata[3]
        hits[0] += (res.lo <= truth_all <= res.hi, q4.lo <= truth_q4 <= q4.hi)
        hits[1] += (fixed_all.lo <= truth_all <= fixed_all.hi, fixed_q4[0] <= truth_q4 <= fixed_q4[1])
        widths[0] += (res.hi - res.lo, q4.hi - q4.lo)
        widths[1] += (fixed_all.hi - fixed_all.lo, fixed_q4[1] - fixed_q4[0])
    cover = hits / reps
    assert 0.90 <= cover[0, 0] <= 0.99 and 0.90 <= cover[0, 1] <= 0.99      # nominal 0.95
    assert cover[1, 0] < 0.90 and cover[1, 0] < cover[0, 0]                  # the calibration's share missing
    ratio = widths[0] / widths[1]
    assert ratio[0] > 1.25 and ratio[1] > 1.1                                # about sqrt(2) overall


def test_on_ar1_data_the_calibration_chosen_blocks_widen_it_further():
    """Four AR(1) sets (phi = 0.9 in the log-scale of the score) of 2000 + 2000 rows: the
    calibration-chosen blocks widen the recalibrated interval over i.i.d. resampling, and
    resampling the calibration widens it over the calibration-fixed interval at the same block
    (bootstrap standard errors, averaged over the sets)."""
    ratios = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        n = 2000
        s = np.exp(_ar1(rng, 2 * n, 0.9)) * rng.exponential(size=2 * n)
        cal, test = s[:n], s[n:]
        auto = recalibrated_coverage_interval(cal, test, 0.1, seed=1)
        iid = recalibrated_coverage_interval(cal, test, 0.1, block=1, seed=1)
        fixed = coverage_interval(SplitCP(0.1).calibrate(cal).covers(test), block=auto.cal.block, seed=1)
        choice = auto.block_choice
        assert choice.source == "miss indicator" and not choice.capped and 5 <= choice.length <= 60
        assert auto.cal.block == auto.test.block == choice.length
        assert auto.lo <= auto.estimate <= auto.hi
        ratios.append((auto.se / iid.se, auto.se / fixed.se))
    blocks_widen, calibration_widens = np.mean(ratios, axis=0)
    assert blocks_widen > 1.3 and calibration_widens > 1.2


def test_the_block_rule_reads_the_leave_block_out_misses_and_caps_at_a_quarter():
    rng = np.random.default_rng(2)
    s = rng.exponential(size=400)
    miss = leave_block_out_misses(s, 0.1, n_folds=4)
    fold = np.arange(100, 200)
    rest = np.setdiff1d(np.arange(400), fold)
    np.testing.assert_array_equal(miss[fold], s[fold] > SplitCP(0.1).calibrate(s[rest]).q_hat_)
    assert calibration_block_length(s, 0.1, n_test=400) == (1, False, "miss indicator", 100, int(
        leave_block_out_misses(s, 0.1).sum()))
    z = _ar1(rng, 400, 0.995)
    slow = np.exp(2 * z)
    capped = calibration_block_length(slow, 0.1, n_test=40)
    assert capped.capped and capped.length == capped.cap == 10
    few = calibration_block_length(slow[:100], 0.1, n_test=100)      # about 10 misses < 20: the score decides
    assert few.source == "score" and few.n_misses < 20
    r = autocorrelation(np.r_[np.zeros(5), np.ones(5), np.zeros(5), np.ones(5)], 3, groups=np.repeat([0, 1], 10))
    d = np.r_[np.zeros(5), np.ones(5)] - 0.5                           # each series' lag pairs only
    assert r[0] == pytest.approx(2 * np.sum(d[:-1] * d[1:]) / (20 * 0.25))


def test_strata_mondrian_refits_its_bins_and_covers_every_stratum():
    rng = np.random.default_rng(4)
    cd, cs = _draw(rng, 1200)
    td, ts = _draw(rng, 1200)
    td[:5] = np.nan
    std = recalibrated_coverage_interval(cs, ts, 0.1, cal_difficulty=cd, test_difficulty=td, block=20,
                                         n_resamples=60, seed=0)
    mon = recalibrated_coverage_interval(cs, ts, 0.1, cal_difficulty=cd, test_difficulty=td, block=20,
                                         n_resamples=60, seed=0, mondrian_strata=True)
    assert mon.mode == "mondrian" and std.undefined.n == 5 and np.isnan(std.edges).sum() == 0
    assert std.strata[3].hi < 0.9 < mon.strata[3].hi                 # Q4: under-covered by one threshold only
    diff = paired_difference(mon, std, stratum=4)
    assert diff.lo > 0 and diff.estimate == pytest.approx(mon.strata[3].estimate - std.strata[3].estimate)
    zero = paired_difference(std, std)
    assert zero.estimate == 0 and zero.se == 0
    with pytest.raises(ValueError, match="^b:"):
        paired_difference(std, recalibrated_coverage_interval(cs, ts, 0.1, block=20, n_resamples=60, seed=1))
    rows = block_sensitivity(cs, ts, 0.1, blocks=(10, 2000), cal_difficulty=cd, test_difficulty=td, n_resamples=30)
    assert [(r["block"], r["stratum"]) for r in rows[:6]] == [(10, "all"), (10, "Q1"), (10, "Q2"), (10, "Q3"),
                                                              (10, "Q4"), (10, "undefined")]
    assert {r["block_source"] for r in rows} == {"given"} and rows[-1]["cal_block"] == 2000


@pytest.mark.parametrize("kwargs, match", [
    (dict(cal_sigma=np.ones(30)), "^test_sigma:"),
    (dict(test_bins=np.zeros(20)), "^cal_bins:"),
    (dict(cal_bins=np.zeros(30), test_bins=np.ones(20)), "^test_bins: label"),
    (dict(mondrian_strata=True), "^mondrian_strata:"),
    (dict(level=1.0), "^level:"),
    (dict(block=(3,)), "^block:"),
    (dict(cal_difficulty=np.full(30, np.nan), test_difficulty=np.zeros(20)), "^cal_difficulty:"),
    (dict(test_groups=np.zeros(3)), "^test_groups:"),
])
def test_bad_input_is_refused_naming_the_argument(kwargs, match):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=match):
        recalibrated_coverage_interval(rng.random(30), rng.random(20), 0.1, **kwargs)
