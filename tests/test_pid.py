"""Conformal PID control: long-run coverage on a drifting stream without unbounded regions,
radii set before each score, the integrator's saturation, and bad input named."""

import numpy as np
import pytest

from egocp.conformal.online import AdaptiveCI, ConformalPID, rolling_coverage


def _drift(seed=0, T=3000):
    rng = np.random.default_rng(seed)
    scale = np.r_[np.ones(T // 3), np.linspace(1, 4, T // 3), 4 * np.ones(T - 2 * (T // 3))]
    return rng.gamma(2, 1, 500), rng.gamma(2, 1, T) * scale


def test_long_run_coverage_follows_a_drifting_stream_with_bounded_regions():
    cal, s = _drift()
    fixed_miss = float((s > np.quantile(cal, 0.9)).mean())
    out = ConformalPID(0.1).calibrate(cal).run(s)
    assert fixed_miss > 0.3                                  # one threshold misses most of the late frames
    assert abs((1 - out.covered.mean()) - 0.1) < 0.01
    assert np.isfinite(out.threshold).all()
    # the worst 500 frames (during the drift) still cover 0.75; a fixed threshold covers far less there
    assert rolling_coverage(out.covered, 500).min() > 0.7
    # ACI without a window keeps the calibration scores: its radius becomes the whole space
    aci = AdaptiveCI(0.1, gamma=0.01).calibrate(cal).run(s)
    assert np.isinf(aci.threshold).sum() > 100


def test_each_radius_is_set_before_its_score_and_the_parts_add_up():
    cal, s = _drift(1, 600)
    pid = ConformalPID(0.1).calibrate(cal)
    out = pid.run(s)
    np.testing.assert_allclose(out.threshold, out.tracked + out.integral)
    assert np.array_equal(out.covered, s <= out.threshold)
    changed = s.copy()
    changed[300:] *= 100                                     # later scores cannot move earlier radii
    again = ConformalPID(0.1).calibrate(cal).run(changed)
    assert np.array_equal(again.threshold[:301], out.threshold[:301])
    tracker = ConformalPID(0.1, integrate=False).calibrate(cal).run(s)
    assert (tracker.integral == 0).all()
    scaled = ConformalPID(0.1).calibrate(cal).run(s * 2.0, sigma=np.full(len(s), 2.0))
    np.testing.assert_allclose(scaled.threshold, 2.0 * out.threshold)


def test_the_integrator_saturates_to_the_whole_space_after_a_long_run_of_misses():
    cal = np.ones(50)
    out = ConformalPID(0.1, lr=1e-6, c_sat=0.5).calibrate(cal).run(np.full(400, 50.0))
    # the tracker barely moves (lr tiny); the integral of the misses grows until it saturates
    first = int(np.argmax(np.isinf(out.threshold)))
    assert first > 1 and not out.covered[:first].any() and np.isinf(out.threshold[first])
    assert out.covered[np.isinf(out.threshold)].all()


@pytest.mark.parametrize("kwargs, match", [({"alpha": 1.5}, "alpha"), ({"lr": 0}, "lr"), ({"window": 1}, "window"),
                                           ({"k_i": -1.0}, "k_i"), ({"c_sat": 0.0}, "c_sat")])
def test_bad_settings_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ConformalPID(**kwargs)


def test_run_before_calibrate_and_bad_scores_are_refused():
    with pytest.raises(RuntimeError, match="calibrate"):
        ConformalPID().run([1.0])
    with pytest.raises(ValueError, match="scores"):
        ConformalPID().calibrate([1.0, 2.0]).run([1.0, np.nan])
    few = ConformalPID(0.1).calibrate([1.0, 2.0]).run([1.5, 3.0])      # too few for a quantile: from the max
    assert few.tracked[0] == 2.0 and np.isfinite(few.threshold).all()
