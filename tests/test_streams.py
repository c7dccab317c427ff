"""egocp.study.streams: the online methods as objects, one interface, registered by name; page 03's
stored streams and every method over one of them."""

import numpy as np
import pandas as pd
import pytest

from egocp.conformal import SplitCP
from egocp.conformal.online import AdaptiveCI, ConformalPID
from egocp.study.streams import (STREAM_METHODS, StreamMethod, StreamRun, get_stream_method, online_stream,
                                 register_stream, stored_streams)

SPLITS = {"cal-P06": ("P06", ("P07", "P08"))}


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


def test_online_stream_runs_every_method_and_caps_the_window():
    rng = np.random.default_rng(0)
    cal, stream = rng.gamma(2, 1, 300), rng.gamma(2, 1.5, 200)
    on = online_stream(cal, np.ones(300), stream, np.ones(200), 0.1, 0.01, 500)
    assert on.T == 200 and on.window == 200
    assert list(on.covered) == ["fixed split CP", "fixed normalized CP (Bridge)", "ACI (gamma=0.01)",
                                "ACI normalized (Bridge, gamma=0.01)", "conformal PID (lr=0.1)"]
    assert np.array_equal(on.covered["fixed split CP"], on.covered["fixed normalized CP (Bridge)"])  # sigma = 1
    assert np.array_equal(on.covered["fixed split CP"], stream <= on.fixed_threshold)
    assert on.bound == pytest.approx((0.9 + 0.01) / (0.01 * 200))
    table = on.table()
    assert list(table.columns) == ["method", "long-run coverage", "min rolling coverage (200 frames)", "mean radius",
                                   "unbounded frames"]
    pid = table.set_index("method").loc["conformal PID (lr=0.1)"]
    assert pid["unbounded frames"] == 0 and pid["mean radius"] > 0
    report = on.report("P07, 200 anchors").splitlines()
    assert report[0].startswith("stream: P07, 200 anchors; Gibbs-Candes bound") and len(report) == 3
    assert report[1].endswith(": True") or report[1].endswith(": False")


def test_stored_streams_read_the_spine_and_the_regions():
    anchors = pd.DataFrame({"participant": "P07", "video": ["v1"] * 3 + ["v2"] * 2, "predictor": "const-vel",
                            "k": 10, "anchor": [2, 0, 1, 0, 1], "true_cx": [2.0, 0.0, 1.0, 5.0, 6.0],
                            "true_cy": 0.0, "true_cz": 0.0, "pred_cx": 9.0, "pred_cy": 0.0, "pred_cz": 0.0})
    cal = anchors.assign(participant="P06")
    both = pd.concat([anchors, cal], ignore_index=True)
    regions = pd.DataFrame({"split": "cal-P06", "predictor": "const-vel", "k": 10, "score": "geodesic",
                            "method": "bridge", "role": ["test"] * 5 + ["calibration"] * 5,
                            "participant": ["P07"] * 5 + ["P06"] * 5, "video": list(both.video),
                            "anchor": list(both.anchor), "score_geodesic": np.arange(10.0), "sigma": 1.0 + np.arange(10)})
    c, st = stored_streams(regions, both, SPLITS, ("cal-P06", "const-vel", 10), "P07")
    assert c["score"].tolist() == [5.0, 6.0, 7.0, 8.0, 9.0] and st["sigma"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert st["true_c"][:, 0].tolist() == [2.0, 0.0, 1.0, 5.0, 6.0] and (st["pred_c"][:, 0] == 9.0).all()
    with pytest.raises(ValueError, match="P10 is not a test participant of cal-P06"):
        stored_streams(regions, both, SPLITS, ("cal-P06", "const-vel", 10), "P10")
