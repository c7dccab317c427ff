"""The study's protocol: one k-frame guard for every split, and one quartile-coverage function
whose edges come from the test or the calibration frames."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.conformal import stratified_coverage
from egocp.study.protocol import guard_after
from egocp.study.quartiles import quartile_bins, quartile_coverage


def test_the_guard_drops_the_anchors_whose_window_reaches_back_over_the_boundary():
    anchors = np.array([10, 12, 15, 16, 30])
    # the previous part ended at anchor 10, k = 5: its last target is frame 15
    np.testing.assert_array_equal(guard_after(anchors, 10, 5), [True, True, True, False, False])
    # only where the boundary applies (another video starts fresh)
    where = np.array([True, False, True, True, True])
    np.testing.assert_array_equal(guard_after(anchors, 10, 5, where=where), [True, False, True, False, False])
    # a boundary per anchor (a block's first frame)
    np.testing.assert_array_equal(guard_after(anchors, [8, 8, 12, 12, 30], 2), [True, False, False, False, True])


def test_the_four_splits_share_the_guard():
    """The anchor table's roles, the oracle calibration's halves, the real sequences' parts and
    the block resplits leave out exactly the anchors within k frames after a boundary."""
    from egocp.study.methods import first_halves
    from egocp.study.real_sigma import time_parts
    from egocp.study.uncertainty import block_resplits

    anchors = np.arange(0, 400, 2)
    k = 6
    _, cal, test = time_parts(anchors, k, (0.25, 0.5))
    assert anchors[cal[0]] == anchors[len(anchors) // 4 - 1] + k + 2
    rows = pd.DataFrame({"participant": "P", "video": "v", "anchor": anchors})
    first, second = first_halves(rows, k)
    assert anchors[second[0]] == anchors[first[-1]] + k + 2
    cal_mask, test_mask = block_resplits(anchors, np.full(len(anchors), "v"), k, block_frames=100, n_resplits=20)
    neither = ~cal_mask & ~test_mask
    assert ((anchors[neither.any(axis=0)] % 100) <= k).all() and neither.any()


def test_test_edged_quartile_coverage_is_the_papers_q4_and_calibration_edges_are_known_before_the_test():
    rng = np.random.default_rng(0)
    test = pd.DataFrame({"cell": "a", "x": rng.exponential(size=400), "covered": rng.random(400) < 0.9})
    got = quartile_coverage(test, {"x": "x"}, by=("cell",))
    want = stratified_coverage(test["covered"].to_numpy(), test["x"].to_numpy())
    np.testing.assert_array_equal(got["n"], want["n"])
    np.testing.assert_allclose(got["coverage"], want["coverage"])
    # edges from calibration frames twice as large: most test frames fall into the lower quartiles
    cal = pd.DataFrame({"cell": "a", "x": 2 * rng.exponential(size=300)})
    by_cal = quartile_coverage(test, {"x": "x"}, by=("cell",), edges="calibration", calibration=cal)
    bins, bounds = quartile_bins(test["x"], cal["x"])
    np.testing.assert_array_equal(by_cal["n"], np.bincount(bins, minlength=4))
    assert by_cal["n"].iloc[0] > 100 > by_cal["n"].iloc[3] and np.isfinite(bounds[1:4]).all()
    with pytest.raises(ValueError, match="calibration: the calibration rows"):
        quartile_coverage(test, {"x": "x"}, by=("cell",), edges="calibration")
    with pytest.raises(ValueError, match="edges: expected one of"):
        quartile_coverage(test, {"x": "x"}, edges="train")
