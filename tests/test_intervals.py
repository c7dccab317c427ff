"""The circular block bootstrap: resamples that keep blocks inside series, intervals as wide as
autocorrelated frames need, paired differences and the word a sentence is built from."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from egocp.conformal.intervals import (BootstrapInterval, block_bootstrap_indices, bootstrap_interval,
                                       coverage_interval, difference_interval, direction, spearman_interval)


def _runs(rng, n, mean_run, p):
    """0/1 series whose values come in runs (mean length ``mean_run``) with P(1) = p."""
    out = np.empty(n, dtype=bool)
    i = 0
    while i < n:
        length = int(rng.geometric(1 / mean_run))
        out[i:i + length] = rng.random() < p
        i += length
    return out


def test_indices_rebuild_each_series_from_its_own_contiguous_blocks():
    groups = np.repeat(["a", "b", "c"], [250, 7, 130])
    idx = block_bootstrap_indices(len(groups), block=50, n_resamples=40, groups=groups, seed=1)
    assert idx.shape == (40, 387) and idx.dtype == np.int64
    for (a, b) in ((0, 250), (250, 257), (257, 387)):
        part = idx[:, a:b]
        assert part.min() >= a and part.max() < b            # no block leaves its series
    first = idx[:, :250]
    steps = np.diff(first, axis=1)
    # inside a block the rows are consecutive around the series' circle (249 -> 0 is a step):
    # only block starts (every 50th position) jump
    jumps = np.argwhere((steps != 1) & (steps != -249))[:, 1]
    assert set(((jumps + 1) % 50).tolist()) <= {0}
    # the short series (7 rows < block) is one block: itself, read from a random start
    assert (np.sort(idx[:, 250:257], axis=1) == np.arange(250, 257)).all()


def test_every_row_is_drawn_equally_often_so_the_resampled_mean_is_centred():
    """A coverage that drifts along the video (covered at its start, missed at its end): the
    circular blocks keep the resampled mean on the mean, where moving blocks would under-draw
    both ends of the series."""
    covered = np.r_[np.ones(150, bool), np.zeros(150, bool)]
    idx = block_bootstrap_indices(300, 100, 4000, seed=0)
    counts = np.bincount(idx.ravel(), minlength=300) / idx.size
    assert counts.min() > 0.8 / 300 and counts.max() < 1.2 / 300
    iv = coverage_interval(covered, block=100, n_resamples=2000, seed=1)
    assert abs(covered[idx].mean() - 0.5) < 0.005 and iv.lo < 0.5 < iv.hi


def test_same_seed_same_resamples_and_block_one_is_the_ordinary_bootstrap():
    a = block_bootstrap_indices(100, 10, 5, seed=3)
    assert (a == block_bootstrap_indices(100, 10, 5, seed=3)).all()
    ordinary = block_bootstrap_indices(1000, 1, 50, seed=0)
    assert 600 < len(np.unique(ordinary[0])) < 680            # about 1 - 1/e of the rows


def test_independent_frames_get_the_binomial_standard_error():
    rng = np.random.default_rng(0)
    c = rng.random(2000) < 0.9
    iv = coverage_interval(c, block=1, n_resamples=400, seed=1)
    binomial = np.sqrt(0.9 * 0.1 / 2000)
    assert iv.estimate == pytest.approx(c.mean())
    assert 0.8 * binomial < iv.se < 1.2 * binomial
    assert iv.lo < iv.estimate < iv.hi


def test_blocks_widen_the_interval_of_autocorrelated_frames_to_its_true_width():
    """Coverage that comes in runs of about 40 frames: the true spread of the mean over
    independent videos is several times the binomial one; the 100-row blocks find most of it
    (20 blocks a series: the block bootstrap's known downward bias), the ordinary bootstrap
    a ninth of it, and the block interval holds the true mean far more often."""
    rng = np.random.default_rng(7)
    n, p, reps = 2000, 0.9, 120
    series = [_runs(rng, n, 40, p) for _ in range(reps)]
    true_sd = np.std([s.mean() for s in series])
    blocks = [coverage_interval(s, block=100, n_resamples=200, seed=i) for i, s in enumerate(series)]
    iid = [coverage_interval(s, block=1, n_resamples=200, seed=i) for i, s in enumerate(series)]
    assert np.median([b.se for b in blocks]) > 3 * np.median([b.se for b in iid])
    assert 0.6 * true_sd < np.median([b.se for b in blocks]) < 1.4 * true_sd
    held = np.mean([b.lo <= p <= b.hi for b in blocks])
    held_iid = np.mean([b.lo <= p <= b.hi for b in iid])
    assert held > 0.7 and held_iid < 0.3


def test_spearman_interval_estimate_is_scipys():
    rng = np.random.default_rng(2)
    x = rng.normal(size=500)
    y = x + rng.normal(size=500)
    y[::7] = y[0]                                           # ties
    iv = spearman_interval(x, y, block=20, seed=0)
    assert iv.estimate == pytest.approx(spearmanr(x, y).statistic, rel=1e-12)
    assert iv.lo < iv.estimate < iv.hi and iv.n == 500 and iv.n_resamples == 200
    assert np.isnan(spearman_interval(x, np.ones(500)).estimate)        # constant: no correlation


def test_a_paired_difference_is_narrower_than_its_parts_and_says_its_direction():
    rng = np.random.default_rng(4)
    base = _runs(rng, 3000, 30, 0.85)
    better = base | (rng.random(3000) < 0.3)                # covers every frame base covers, and more
    d = difference_interval(better, base, block=100, seed=0)
    assert d.estimate == pytest.approx(better.mean() - base.mean())
    assert d.lo > 0 and direction(d) == "higher"
    assert direction(difference_interval(base, better, block=100, seed=0)) == "lower"
    same = difference_interval(base, base, block=100, seed=0)
    assert same.lo == same.hi == 0 and direction(same) == "no difference"
    parts = coverage_interval(base, block=100, seed=0)
    assert d.hi - d.lo < parts.hi - parts.lo


def test_a_generic_statistic_and_its_text():
    x = np.arange(200.0)
    iv = bootstrap_interval(np.median, x, block=10, n_resamples=50)
    assert iv.estimate == 99.5 and isinstance(iv, BootstrapInterval)
    assert iv.text(1).startswith("99.5 [") and iv.excludes(500) and not iv.excludes(99.5)
    one = coverage_interval([True])
    assert one.estimate == 1.0 and np.isnan(one.lo) and one.text() == "1.000"


@pytest.mark.parametrize("call, match", [
    (lambda: coverage_interval([0.5, 1.0]), "covered"),
    (lambda: bootstrap_interval(np.mean, np.ones(3), np.ones(4)), r"arrays\[1\]"),
    (lambda: coverage_interval([True, False], level=1.0), "level"),
    (lambda: block_bootstrap_indices(4, groups=[1, 2]), "groups"),
    (lambda: block_bootstrap_indices(4, block=0), "block"),
    (lambda: spearman_interval([1.0, np.nan], [1.0, 2.0]), "finite"),
    (lambda: bootstrap_interval(np.mean), "at least one"),
])
def test_bad_input_is_refused_by_name(call, match):
    with pytest.raises(ValueError, match=match):
        call()
