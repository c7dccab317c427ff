"""Delayed-feedback online CP: delay 0 is the existing classes, and the stated bounds hold."""

import math

import numpy as np
import pytest

from egocp.conformal.online import AdaptiveCI, ConformalPID, aci_error_bound
from egocp.conformal.online_delayed import (
    DelayedACI,
    DelayedConformalPID,
    delayed_aci_error_bound,
    delayed_aci_sum_bounds,
    delayed_pid_error_bound,
)


def _drifting(n=3000, seed=0):
    """Scores whose scale drifts and jumps: nothing exchangeable about them."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    scale = 1 + 3 * (t > n // 3) + 2 * np.sin(t / 150.0) ** 2
    return np.abs(rng.normal(size=n)) * scale


def _adversary(alpha, gamma, delay, n, miss):
    """Scores chosen step by step against the region: just outside it whenever it is finite
    (``miss``), or 0, inside it whenever it is not empty. Returns ``covered`` (n,)."""
    aci = DelayedACI(alpha, gamma, delay=delay).calibrate(np.linspace(0, 1, 50))
    covered, pending = [], []
    for _ in range(n):
        r = aci.predict()
        if miss:
            pending.append(r + 1.0 if math.isfinite(r) else (0.0 if r > 0 else 1.0))
        else:
            pending.append(0.0 if r >= 0 else 1.0)
        if len(pending) > delay:
            covered.append(aci.update(pending.pop(0)))
    covered += [aci.update(s) for s in pending]
    return np.asarray(covered)


@pytest.mark.parametrize("window", [None, 40])
def test_delay_zero_is_adaptive_ci_exactly(window):
    cal, stream = _drifting(200, 1), _drifting(600, 2)
    sigma = 0.5 + np.abs(np.sin(np.arange(600) / 30.0))
    a = AdaptiveCI(0.1, 0.02, window).calibrate(cal).run(stream, sigma)
    b = DelayedACI(0.1, 0.02, window, delay=0).calibrate(cal).run(stream, sigma)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("integrate", [True, False])
def test_delay_zero_is_conformal_pid_exactly(integrate):
    cal, stream = _drifting(200, 3), _drifting(600, 4)
    a = ConformalPID(0.1, integrate=integrate).calibrate(cal).run(stream)
    b = DelayedConformalPID(0.1, integrate=integrate, delay=0).calibrate(cal).run(stream)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_delay_changes_the_thresholds():
    cal, stream = _drifting(200, 5), _drifting(400, 6)
    a = DelayedACI(0.1, 0.02, delay=0).calibrate(cal).run(stream)
    b = DelayedACI(0.1, 0.02, delay=10).calibrate(cal).run(stream)
    assert a.threshold[0] == b.threshold[0]
    assert not np.array_equal(a.threshold, b.threshold)
    # with delay 10, the first 11 steps are set before any score is revealed
    assert np.all(b.alpha_t[:11] == 0.1) and np.all(b.threshold[:11] == b.threshold[0])
    assert b.alpha_t[11] != 0.1


def test_bound_reduces_to_gibbs_candes_at_delay_zero():
    assert delayed_aci_error_bound(0.1, 0.01, 500) == aci_error_bound(0.1, 0.01, 500)
    assert delayed_aci_error_bound(0.1, 0.01, 500, delay=9) > aci_error_bound(0.1, 0.01, 500)


@pytest.mark.parametrize("delay", [0, 4, 29])
def test_aci_adversaries_reach_but_never_pass_the_delayed_bounds(delay):
    alpha, gamma, n = 0.1, 0.02, 2000
    most_misses, fewest_misses = delayed_aci_sum_bounds(alpha, gamma, delay)
    for miss, bound in ((True, most_misses), (False, fewest_misses)):
        covered = _adversary(alpha, gamma, delay, n, miss)
        prefix = np.cumsum(alpha - (~covered))               # sum of (alpha - err) over each prefix
        reach = -prefix.min() if miss else prefix.max()
        assert reach <= bound + 1e-9
        assert reach >= bound - 2.0                          # attained to within two frames
        gap = abs((1 - covered.mean()) - alpha)
        assert gap <= delayed_aci_error_bound(alpha, gamma, n, delay)
    # the delay costs coverage: the miss side's reach grows by (1 - alpha) per frame of delay
    if delay:
        assert most_misses - delayed_aci_sum_bounds(alpha, gamma, 0)[0] == pytest.approx((1 - alpha) * delay)


@pytest.mark.parametrize("delay", [0, 9])
def test_aci_long_run_on_a_drifting_stream(delay):
    alpha, gamma = 0.1, 0.01
    s = _drifting(3000, 7)
    r = DelayedACI(alpha, gamma, window=200, delay=delay).calibrate(s[:100] * 0.2).run(s)
    assert abs((1 - r.covered.mean()) - alpha) <= delayed_aci_error_bound(alpha, gamma, len(s), delay)


@pytest.mark.parametrize("delay", [0, 9])
def test_pid_long_run_within_its_bound(delay):
    alpha, s = 0.1, _drifting(3000, 8)
    pid = DelayedConformalPID(alpha, delay=delay).calibrate(s[:100] * 0.2)
    r = pid.run(s)
    bound = delayed_pid_error_bound(len(s), pid.default_c_sat(len(s)), delay)
    assert abs((1 - r.covered.mean()) - alpha) <= bound
    assert abs((1 - r.covered.mean()) - alpha) < 0.03


def test_stepping_equals_run_and_enforces_the_delay():
    cal, stream = _drifting(100, 9), _drifting(50, 10)
    whole = DelayedACI(0.1, 0.05, delay=3).calibrate(cal).run(stream)
    aci = DelayedACI(0.1, 0.05, delay=3).calibrate(cal)
    radii = []
    for t in range(4):
        radii.append(aci.predict())
    with pytest.raises(RuntimeError, match="delay 3: the score of step 0 is due"):
        aci.predict()
    assert aci.update(stream[0]) == whole.covered[0]
    assert [p.index for p in aci.pending] == [1, 2, 3]
    np.testing.assert_array_equal(radii, whole.threshold[:4])


def test_pid_stepping_needs_a_stream_length():
    pid = DelayedConformalPID(0.1, delay=1).calibrate(np.arange(1.0, 50.0))
    with pytest.raises(RuntimeError, match="n_steps"):
        pid.predict()
    pid = DelayedConformalPID(0.1, delay=1, n_steps=100).calibrate(np.arange(1.0, 50.0))
    assert math.isfinite(pid.predict())


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="delay"):
        DelayedACI(0.1, 0.01, delay=-1)
    with pytest.raises(ValueError, match="delay"):
        DelayedConformalPID(0.1, delay=1.5)
    aci = DelayedACI(0.1, 0.01).calibrate(np.arange(20.0))
    with pytest.raises(RuntimeError, match="no step awaits"):
        aci.update(1.0)
    aci.predict()
    with pytest.raises(ValueError, match="score"):
        aci.update(float("nan"))
    assert len(aci.pending) == 1      # a bad score leaves the step waiting
