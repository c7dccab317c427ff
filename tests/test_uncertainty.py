"""The study's intervals: blocks in frames whatever the anchor spacing, top quartiles of
resamples as the paper ranks them, shared resamples, and the sigma rank table."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from egocp.conformal import quantile_bins
from egocp.study.uncertainty import (SIGMA_RANK_COLUMNS, CellResamples, block_rows, cell_resamples,
                                     sigma_rank_table, top_quartile_coverage)


def test_a_block_is_100_frames_whatever_the_anchor_spacing():
    every = np.arange(0, 3000)
    tenth = np.arange(0, 3000, 10)
    assert block_rows(every) == 100 and block_rows(tenth) == 10
    two_videos = np.concatenate([tenth, tenth])            # the jump back between videos is not a step
    assert block_rows(two_videos, np.repeat(["a", "b"], len(tenth))) == 10
    assert block_rows(np.arange(0, 3000, 500)) == 1 and block_rows([7]) == 1


def test_top_quartile_of_a_resample_is_the_papers_q4_of_that_resample():
    rng = np.random.default_rng(0)
    n = 403
    covered = rng.random(n) < 0.85
    strata = np.round(rng.random(n), 2)                     # many ties
    idx, rows = cell_resamples(np.arange(n), np.zeros(n), n_resamples=30)
    got = top_quartile_coverage(covered[idx], strata[idx])
    for r in range(30):
        top = quantile_bins(strata[idx[r]]) == 3
        assert got[r] == pytest.approx(covered[idx[r]][top].mean())
    shared = CellResamples(np.arange(n), np.zeros(n), {"s": strata}, n_resamples=30)
    assert shared.block_rows == rows == 100
    assert (shared.idx == idx).all()                          # same rows, same seed: same resamples
    iv = shared.intervals(covered)
    reps = top_quartile_coverage(covered[idx], strata[idx])
    assert iv["q4_s_lo"] == pytest.approx(np.quantile(reps, 0.025))


def test_the_calibration_edge_counts_test_frames_above_the_calibration_quartile():
    rng = np.random.default_rng(1)
    disp = rng.random(1000)
    covered = disp < 0.8
    out = CellResamples(np.arange(1000), np.zeros(1000), {"displacement": disp}, {"displacement": 0.5}).intervals(covered)
    above = disp > 0.5
    assert out["q4c_displacement"] == pytest.approx(covered[above].mean())
    assert out["q4c_displacement_lo"] < out["q4c_displacement"] < out["q4c_displacement_hi"]
    # the test-edged Q4 (top 250 frames) is lower: it holds only the highest displacements
    assert out["q4_displacement_hi"] < out["q4c_displacement"]
    with pytest.raises(ValueError, match="covered"):
        CellResamples(np.arange(10), np.zeros(10), {}).intervals(np.ones(9, bool))


def _regions(rng, n_per_video=600):
    rows = []
    for split in ("cal-A", "cal-B"):
        for video in ("v1", "v2"):
            score = rng.gamma(2.0, size=n_per_video)
            for method, sigma in (("std-cp", np.full(n_per_video, np.nan)), ("speed", score + rng.gamma(2.0, size=n_per_video)),
                                  ("good", score * rng.uniform(0.8, 1.2, n_per_video)),
                                  ("noise", rng.random(n_per_video))):
                rows.append(pd.DataFrame({"split": split, "predictor": "const-vel", "k": 10, "score": "geodesic",
                                          "method": method, "role": "test", "video": video,
                                          "anchor": np.arange(n_per_video), "sigma": sigma, "score_value": score}))
    return pd.concat(rows, ignore_index=True)


def test_sigma_ranks_are_a_group_by_with_intervals():
    regions = _regions(np.random.default_rng(2))
    cal_rows = regions.assign(role="calibration", sigma=99.0)            # never ranked
    table = sigma_rank_table(pd.concat([regions, cal_rows]))
    assert list(table.columns) == SIGMA_RANK_COLUMNS
    assert set(table.method) == {"speed", "good", "noise"} and len(table) == 6     # no sigma, no row
    for _, row in table.iterrows():
        cell = regions[(regions.split == row.split) & (regions.method == row.method)]
        assert row.spearman == pytest.approx(spearmanr(cell.sigma, cell.score_value).statistic)
        assert row.spearman_lo <= row.spearman <= row.spearman_hi and row.n == 1200 and row.block_rows == 100
    good = table[table.method == "good"]
    noise = table[table.method == "noise"]
    assert (good.spearman_lo.to_numpy() > 0.8).all() and (noise.spearman_lo.to_numpy() < 0).all()
    # against the untrained baseline, on the same resamples: better, worse, or itself
    speed = table[table.method == "speed"]
    assert (good.vs_baseline_lo > 0).all() and (noise.vs_baseline_hi < 0).all()
    assert (speed.vs_baseline == 0).all() and (speed.vs_baseline_lo == 0).all() and (speed.vs_baseline_hi == 0).all()
    np.testing.assert_allclose(good.vs_baseline.to_numpy(), good.spearman.to_numpy() - speed.spearman.to_numpy())
    assert table.spearman_cal.isna().all()                  # calibration rows here have a constant sigma


def test_block_resplits_give_disjoint_halves_of_whole_blocks_with_a_guard_at_each_boundary():
    from egocp.study.uncertainty import block_resplits

    anchors = np.r_[np.arange(0, 1000, 2), np.arange(0, 600, 2)]
    videos = np.r_[np.full(500, "a"), np.full(300, "b")]
    cal, test = block_resplits(anchors, videos, k=10, block_frames=100, n_resplits=50, seed=3)
    assert cal.shape == test.shape == (50, 800) and not (cal & test).any()
    blocks = [f"{v}{a // 100}" for v, a in zip(videos, anchors)]
    for c, t in zip(cal, test):
        # each block is on one side; only its first k frames after a change of side are left out
        for b in set(blocks):
            rows = np.array(blocks) == b
            assert not (c[rows].any() and t[rows].any())
        out = ~c & ~t
        assert ((anchors[out] % 100) <= 10).all()
        assert len({b for b, ci in zip(blocks, c) if ci}) == 8      # half of the 16 blocks
    again, _ = block_resplits(anchors, videos, k=10, block_frames=100, n_resplits=50, seed=3)
    assert (again == cal).all()


def test_resplit_spread_of_exchangeable_scores_is_centred_on_the_guarantee():
    from egocp.study.uncertainty import resplit_spread

    rng = np.random.default_rng(0)
    n = 6000
    out = resplit_spread(rng.exponential(size=n), rng.exponential(size=n), np.arange(n) * 2, np.repeat(["a", "b"], n // 2),
                         k=10, alpha=0.1, n_resplits=200)
    assert 0.895 <= out["coverage_resplit_mean"] <= 0.91
    assert out["coverage_resplit_lo"] < 0.9 < out["coverage_resplit_hi"] and out["n_resplits"] == 200
    assert out["coverage_resplit_hi"] - out["coverage_resplit_lo"] < 0.04
