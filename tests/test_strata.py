"""Coverage by calibration-edged strata (egocp.conformal.strata) and the block length
(egocp.conformal.block_length)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egocp.conformal.block_length import automatic_block_length
from egocp.conformal.strata import calibration_edges, conditional_coverage, coverage_table


def _ar1(phi: float, n: int = 2000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    x = np.zeros(n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    return x


def test_the_edges_are_the_calibration_quartiles_and_ignore_undefined_frames():
    cal = np.array([np.nan, 1.0, 2.0, 3.0, 4.0, 5.0, np.nan])
    np.testing.assert_allclose(calibration_edges(cal), np.quantile([1, 2, 3, 4, 5.0], [0.25, 0.5, 0.75]))
    assert len(calibration_edges(cal, n_bins=10)) == 9
    with pytest.raises(ValueError, match="^cal_difficulty: no calibration frame"):
        calibration_edges([np.nan, np.nan])


def test_exact_coverage_per_stratum_with_the_edge_rule_lo_below_d_at_most_hi():
    cal = np.arange(1.0, 9.0)                                  # quartile edges 2.75, 4.5, 6.25
    d = np.array([1.0, 2.75, 3.0, 4.5, 5.0, 6.25, 7.0, 9.0, np.nan, np.nan])
    covered = np.array([1, 0, 1, 1, 0, 0, 1, 1, 1, 0], dtype=bool)
    r = conditional_coverage(covered, d, cal, block=1, n_resamples=50)
    np.testing.assert_allclose(r.edges, [2.75, 4.5, 6.25])
    assert [s.n for s in r.strata] == [2, 2, 2, 2]             # an edge value falls in the lower stratum
    assert [s.n_covered for s in r.strata] == [1, 2, 0, 2]
    np.testing.assert_allclose(r.coverages, [0.5, 1.0, 0.0, 1.0])
    assert r.undefined.n == 2 and r.undefined.n_covered == 1 and r.undefined.stratum == 0
    assert sum(s.n for s in r.strata) + r.undefined.n == len(d)
    assert r.coverage == pytest.approx(0.6) and r.worst.stratum == 3


def test_changing_the_test_difficulties_never_moves_the_edges():
    rng = np.random.default_rng(0)
    cal = rng.gamma(2.0, size=500)
    covered = rng.random(300) < 0.9
    a = conditional_coverage(covered, rng.gamma(2.0, size=300), cal, n_resamples=20)
    b = conditional_coverage(covered, 10.0 * rng.gamma(2.0, size=300), cal, n_resamples=20)
    np.testing.assert_array_equal(a.edges, b.edges)
    np.testing.assert_array_equal(a.edges, calibration_edges(cal))
    assert [s.n for s in b.strata][-1] > [s.n for s in a.strata][-1]   # the strata's test counts move instead


def test_intervals_contain_the_estimate_and_widen_with_dependence():
    rng = np.random.default_rng(3)
    n = 2000
    d = rng.random(n)
    iid = rng.random(n) < 0.85
    runs = np.repeat(rng.random(n // 40) < 0.85, 40)            # misses in runs of 40 frames, same rate
    r_iid = conditional_coverage(iid, d, edges=[0.25, 0.5, 0.75], seed=0)
    r_runs = conditional_coverage(runs, d, edges=[0.25, 0.5, 0.75], seed=0)
    assert r_iid.block == 1 and r_runs.block > 10              # the miss series' own dependence length
    for r in (r_iid, r_runs):
        for s in r.strata:
            assert s.interval[0] <= s.coverage <= s.interval[1]
    width = lambda r: np.mean([s.interval[1] - s.interval[0] for s in r.strata])   # noqa: E731
    assert width(r_runs) > 2.5 * width(r_iid)
    # the same series with blocks of 1 (an iid bootstrap) comes out as narrow as the iid one
    assert width(conditional_coverage(runs, d, edges=[0.25, 0.5, 0.75], block=1, seed=0)) < 1.5 * width(r_iid)


def test_bad_arguments_are_refused_naming_them():
    with pytest.raises(ValueError, match="^difficulty: 2 values for 3"):
        conditional_coverage([True, False, True], [1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="^cal_difficulty, edges: give exactly one"):
        conditional_coverage([True], [1.0], [1.0], edges=[1.0])
    with pytest.raises(ValueError, match="^edges: must be finite and sorted"):
        conditional_coverage([True], [1.0], edges=[2.0, 1.0])
    with pytest.raises(ValueError, match="^covered: no test frame"):
        conditional_coverage([], [], [1.0])
    with pytest.raises(ValueError, match="^covered: expected booleans"):
        conditional_coverage([0.5], [1.0], [1.0])


def test_the_json_block_is_strict_json_with_n_coverage_and_interval_per_stratum():
    rng = np.random.default_rng(1)
    d = np.r_[np.nan, rng.random(199)]
    r = conditional_coverage(rng.random(200) < 0.9, d, edges=[0.25, 0.5, 2.0], n_resamples=30,
                             definition={"kind": "angular", "unit": "rad/s"})
    j = json.loads(json.dumps(r.to_json(), allow_nan=False))
    assert j["difficulty"]["unit"] == "rad/s" and j["edges"] == [0.25, 0.5, 2.0]
    assert len(j["strata"]) == 4 and j["strata"][0]["lo"] == "-inf" and j["strata"][3]["hi"] == "inf"
    empty = j["strata"][3]                                        # nothing above 2.0
    assert empty["n"] == 0 and empty["coverage"] is None and empty["interval"] == [None, None]
    assert j["undefined"]["n"] == 1 and j["interval"]["n_resamples"] == 30


def test_the_side_by_side_table_has_a_column_per_region_and_refuses_other_frames():
    rng = np.random.default_rng(2)
    d, cal = rng.random(400), rng.random(400)
    a = conditional_coverage(rng.random(400) < 0.9, d, cal, n_resamples=20, definition={"unit": "rad/s"})
    b = conditional_coverage(rng.random(400) < 0.8, d, edges=a.edges, block=a.block, n_resamples=20)
    lines = coverage_table({"standard": a, "speed": b})
    assert "standard" in lines[0] and "speed" in lines[0] and "rad/s" in lines[0]
    q4 = next(line for line in lines if line.startswith("Q4"))
    assert f"{a.strata[3].coverage:.3f} [{a.strata[3].interval[0]:.3f}" in q4 and f"{b.strata[3].coverage:.3f}" in q4
    assert lines[-1].startswith("all") and f"{b.coverage:.3f}" in lines[-1]
    other = conditional_coverage(rng.random(400) < 0.9, rng.random(400), cal, n_resamples=20)
    with pytest.raises(ValueError, match="^reports: region 'other'"):
        coverage_table({"standard": a, "other": other})


def test_the_block_length_is_1_on_white_noise():
    for seed in range(10):
        rng = np.random.default_rng(seed)
        assert automatic_block_length(rng.normal(size=1500)) == 1
        assert automatic_block_length((rng.random(1500) < 0.1).astype(float)) == 1


def test_the_block_length_grows_with_ar1_persistence():
    blocks = [automatic_block_length(_ar1(phi)) for phi in (0.3, 0.6, 0.9)]
    assert 1 < blocks[0] < blocks[1] < blocks[2]
    # Politis-White for AR(1): (1.5 (2 phi / (1 - phi^2))^2)^(1/3) n^(1/3), 10.9 at phi 0.3, n 2000
    assert 7 <= blocks[0] <= 16


def test_the_block_length_is_capped():
    x = _ar1(0.95)
    assert automatic_block_length(x, max_block=5) == 5
    assert automatic_block_length(x, max_block=1) == 1 < automatic_block_length(x)
    walk = np.cumsum(np.random.default_rng(12).normal(size=12))
    assert automatic_block_length(walk, max_block=1000) > 4 == automatic_block_length(walk)  # default: ceil(n / 3)
    assert automatic_block_length(np.ones(100)) == 1 and automatic_block_length([1.0, 0.0, 1.0]) == 1
