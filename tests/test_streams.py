"""egocp.study.streams: the online methods as objects, one interface, registered by name."""

import numpy as np
import pytest

from egocp.conformal import SplitCP
from egocp.conformal.online import AdaptiveCI, ConformalPID
from egocp.study.streams import STREAM_METHODS, StreamMethod, get_stream_method, register_stream, StreamRun


@pytest.fixture
def stream():
    rng = np.random.default_rng(3)
    cal_sigma, sigma = rng.uniform(0.5, 2.0, 400), rng.uniform(0.5, 2.0, 300)
    return rng.gamma(2, 1, 400) * cal_sigma, cal_sigma, rng.gamma(2, 1, 300) * sigma * 1.3, sigma


def test_the_registry_holds_the_five_methods_of_the_page():
    assert list(STREAM_METHODS) == ["fixed", "fixed-normalized", "aci", "aci-normalized", "pid"]
    labels = [get_stream_method(n, 0.1, 0.01).label for n in STREAM_METHODS]
    assert labels == ["fixed split CP", "fixed normalized CP (Bridge)", "ACI (gamma=0.01)",
                      "ACI normalized (Bridge, gamma=0.01)", "conformal PID (lr=0.1)"]
    with pytest.raises(ValueError, match="unknown method 'nope'.*fixed, fixed-normalized"):
        get_stream_method("nope")


@pytest.mark.parametrize("name", list(STREAM_METHODS))
def test_every_method_sets_each_radius_before_the_score_and_reports_what_it_covered(name, stream):
    cal, cal_sigma, s, sigma = stream
    run = get_stream_method(name, 0.1, 0.01).calibrate(cal, cal_sigma).run(s, sigma)
    assert run.threshold.shape == run.covered.shape == s.shape and run.covered.dtype == bool
    assert np.array_equal(run.covered, s <= run.threshold)
    # the same radii as the library's own calibrations
    if name == "fixed":
        assert np.all(run.threshold == SplitCP(0.1).calibrate(cal).threshold(n=len(s)))
    elif name == "fixed-normalized":
        assert np.allclose(run.threshold, SplitCP(0.1).calibrate(cal, sigma=cal_sigma).threshold(sigma=sigma))
    elif name == "aci":
        assert np.array_equal(run.threshold, AdaptiveCI(0.1, gamma=0.01).calibrate(cal).run(s).threshold)
    elif name == "pid":
        assert np.array_equal(run.threshold, ConformalPID(0.1).calibrate(cal).run(s).threshold)
    else:
        ref = AdaptiveCI(0.1, gamma=0.01).calibrate(cal / cal_sigma).run(s, sigma=sigma).threshold
        assert np.array_equal(run.threshold, ref)


def test_aci_recovers_long_run_coverage_where_the_fixed_threshold_falls_short(stream):
    cal, cal_sigma, s, sigma = stream                      # the stream is 1.3x harder than calibration
    fixed = get_stream_method("fixed", 0.1).calibrate(cal).run(s)
    aci = get_stream_method("aci", 0.1, 0.05).calibrate(cal).run(s)
    assert fixed.covered.mean() < 0.85 and abs(aci.covered.mean() - 0.9) < 0.04


def test_a_new_online_method_is_one_registered_class(stream):
    @register_stream
    class Everything(StreamMethod):
        name = "everything"

        @property
        def label(self):
            return "the whole space"

        def calibrate(self, scores, sigma=None):
            return self

        def run(self, scores, sigma=None):
            return StreamRun(np.full(len(scores), np.inf), np.ones(len(scores), bool))

    try:
        run = get_stream_method("everything").calibrate(*stream[:2]).run(stream[2])
        assert run.covered.all()
    finally:
        del STREAM_METHODS["everything"]
