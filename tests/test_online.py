"""Adaptive conformal inference on drifting streams, and rolling coverage."""

import math

import numpy as np
import pytest

from egocp.conformal import SplitCP, coverage
from egocp.conformal.online import AdaptiveCI, aci_error_bound, rolling_coverage

ALPHA, T = 0.1, 20000


def drifting_stream(rng, T=T):
    """Scores whose scale grows 1 -> 3 and jumps x2 half way, as a wearer speeding up."""
    t = np.arange(T)
    scale = (1 + 2 * t / T) * np.where(t > T // 2, 2.0, 1.0)
    return scale * np.abs(rng.normal(size=T))


@pytest.mark.slow
@pytest.mark.parametrize("window", [None, 500])
def test_aci_long_run_coverage_on_a_drifting_stream(rng, window):
    cal = np.abs(rng.normal(size=500))
    stream = drifting_stream(rng)
    res = AdaptiveCI(ALPHA, gamma=0.005, window=window).calibrate(cal).run(stream)
    miss = 1 - coverage(res.covered)
    assert abs(miss - ALPHA) <= 0.01
    assert abs(miss - ALPHA) <= aci_error_bound(ALPHA, 0.005, T)
    # a fixed threshold, calibrated before the drift, loses its coverage
    fixed = coverage(SplitCP(ALPHA).calibrate(cal).covers(stream))
    assert fixed < 0.6


def test_aci_normalized_stream_uses_sigma(rng):
    sigma = np.exp(rng.normal(size=5000))
    stream = sigma * np.abs(rng.normal(size=5000))
    res = AdaptiveCI(ALPHA, gamma=0.01).calibrate(np.abs(rng.normal(size=300))).run(stream, sigma=sigma)
    assert abs(coverage(res.covered) - (1 - ALPHA)) <= aci_error_bound(ALPHA, 0.01, 5000)
    ratio = res.threshold / sigma
    assert np.ptp(ratio) < np.ptp(res.threshold)  # radii follow sigma


def test_aci_update_rule_and_extreme_levels():
    aci = AdaptiveCI(0.1, gamma=0.5).calibrate(np.arange(1.0, 20.0))
    assert aci.threshold() == 18.0
    assert aci.update(0.0) is True
    assert aci.alpha_t == pytest.approx(0.1 + 0.5 * 0.1)
    assert aci.update(1e9) is False
    assert aci.alpha_t == pytest.approx(0.15 - 0.5 * 0.9)
    assert aci.threshold() == math.inf  # alpha_t < 0: the whole space
    aci.alpha_t = 1.2
    assert aci.threshold() == -math.inf  # alpha_t >= 1: the empty region
    assert aci.update(0.0) is False


def test_aci_window_keeps_the_latest_scores():
    aci = AdaptiveCI(0.5, gamma=1e-9, window=3).calibrate([1.0, 2.0, 3.0, 4.0])
    assert sorted(aci._fifo) == [2.0, 3.0, 4.0]
    aci.update(10.0)
    assert list(aci._fifo) == [3.0, 4.0, 10.0] and aci._sorted == [3.0, 4.0, 10.0]


@pytest.mark.parametrize("kwargs, message", [({"gamma": 0}, "gamma"), ({"gamma": np.nan}, "gamma"),
                                             ({"window": 0}, "window"), ({"alpha": 1.0}, "alpha")])
def test_aci_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AdaptiveCI(**{"alpha": 0.1, **kwargs})


def test_aci_needs_calibration_and_finite_scores():
    with pytest.raises(RuntimeError, match="calibrate"):
        AdaptiveCI(0.1).threshold()
    aci = AdaptiveCI(0.1).calibrate([1.0, 2.0])
    with pytest.raises(ValueError, match=r"scores: non-finite value nan at index 2"):
        aci.run([1.0, 2.0, np.nan])
    with pytest.raises(ValueError, match=r"sigma: must be finite and > 0"):
        aci.run([1.0, 2.0], sigma=[1.0, 0.0])


def test_rolling_coverage_matches_brute_force(rng):
    c = rng.uniform(size=300) < 0.8
    for w in (1, 7, 50, 1000):
        ref = [c[max(0, t - w + 1): t + 1].mean() for t in range(len(c))]
        np.testing.assert_allclose(rolling_coverage(c, w), ref)
    with pytest.raises(ValueError, match="window"):
        rolling_coverage(c, 0)
