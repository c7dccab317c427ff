"""Adaptive regions: the difficulty objects, PoseCP(difficulty=), and egocp calibrate --adaptive."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest

from egocp import PoseCP
from egocp.difficulty.adaptive import AffineSpeedSigma, KinematicModelSigma, MondrianBins, fitting_split
from egocp.geometry import Poses, so3_exp

from helpers import REAL, need

QUEST_EST, QUEST_GT = REAL / "quest2_traj1_estimate.txt", REAL / "quest_traj1_groundtruth.txt"
HAS_SKLEARN = importlib.util.find_spec("sklearn") is not None


def pose_pairs(angles):
    """(true, pred) pose pairs whose geodesic score is exactly ``angles`` (rad): equal centres."""
    a = np.asarray(angles, dtype=np.float64)
    n = len(a)
    true = Poses(np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3)))
    pred = Poses(so3_exp(np.outer(a, [0.0, 0.0, 1.0])), np.zeros((n, 3)))
    return true, pred


def test_affine_fit_is_exact_on_a_linear_relation():
    speed = np.linspace(0.1, 3.0, 40)
    d = AffineSpeedSigma().fit(speed, 0.02 + 0.05 * speed)
    assert d.intercept_ == pytest.approx(0.02, abs=1e-12) and d.slope_ == pytest.approx(0.05, abs=1e-12)
    np.testing.assert_allclose(d.sigma([0.0, 2.0]), [0.02, 0.12], atol=1e-12)
    assert d.sigma([np.nan])[0] == pytest.approx(0.02 + 0.05 * np.median(speed))   # undefined: the median speed


def test_the_floor_keeps_sigma_positive():
    speed = np.linspace(0.0, 1.0, 20)
    scores = 1.0 - speed                                # a falling line: sigma would reach 0 and below
    d = AffineSpeedSigma(floor=0.1).fit(speed, scores)
    assert d.floor_ == pytest.approx(0.1 * np.median(scores))
    s = d.sigma([0.0, 1.0, 5.0])
    assert s[0] == pytest.approx(1.0) and s[1] == s[2] == pytest.approx(d.floor_) and (s > 0).all()


def test_fitting_split_takes_the_first_fraction_in_time():
    times = np.array([5.0, 1.0, 4.0, 2.0, 3.0, 0.0])
    fit, cal = fitting_split(6, 0.5, times)
    assert sorted(times[fit]) == [0.0, 1.0, 2.0] and sorted(times[cal]) == [3.0, 4.0, 5.0]
    with pytest.raises(ValueError, match="^fit_fraction"):
        fitting_split(6, 1.0)


def test_a_random_fitting_part_is_seeded_disjoint_and_spans_the_time_range():
    times = np.arange(100.0)
    fit, cal = fitting_split(100, 0.5, times, random_seed=3)
    again, _ = fitting_split(100, 0.5, times, random_seed=3)
    np.testing.assert_array_equal(fit, again)
    assert len(fit) == len(cal) == 50 and not set(fit) & set(cal) and set(fit) | set(cal) == set(range(100))
    assert times[cal].min() < 10 and times[cal].max() > 90          # not the later half in time
    assert list(fit) == sorted(fit) and list(cal) == sorted(cal)


def test_a_random_split_draws_the_fitting_part_at_random(capsys, tmp_path):
    """With a random split the test pairs span the whole trajectory: the calibrating part must too."""
    from egocp.cli import main

    js = tmp_path / "r.json"
    assert main(["calibrate", "--cal-est", str(need(QUEST_EST)), "--cal-gt", str(need(QUEST_GT)), "--align", "se3",
                 "--adaptive", "mondrian", "--json", str(js)]) == 0
    assert "drawn at random, seed 0 (the split is random)" in capsys.readouterr().out
    a = json.loads(js.read_text())["adaptive"]
    assert a["fitting_part"]["drawn"] == "at random, seed 0"
    assert a["calibrating_part"]["first_time"] < a["fitting_part"]["last_time"]


def test_mondrian_covers_every_bin_of_a_heteroscedastic_exchangeable_set():
    rng = np.random.default_rng(0)
    n_cal, n_test = 4000, 8000
    speed = rng.uniform(0.0, 2.0, n_cal + n_test)
    angles = (0.005 + 0.05 * speed ** 2) * np.abs(rng.normal(size=len(speed)))     # error grows with speed
    true, pred = pose_pairs(angles)
    pcp = PoseCP(0.1, difficulty=MondrianBins(n_bins=4)).calibrate(true[:n_cal], pred[:n_cal],
                                                                     difficulty_inputs=speed[:n_cal])
    covered = pcp.covers(true[n_cal:], pred[n_cal:], difficulty_inputs=speed[n_cal:])
    bins = pcp.difficulty_.bins(speed[n_cal:])
    per_bin = [covered[bins == b].mean() for b in range(1, 5)]
    assert min(per_bin) >= 0.9 - 0.03, per_bin
    standard = PoseCP(0.1).calibrate(true[:n_cal], pred[:n_cal]).covers(true[n_cal:], pred[n_cal:])
    assert standard[bins == 4].mean() < 0.85            # the standard region under-covers the fast bin


@pytest.mark.parametrize("make", [lambda: AffineSpeedSigma(), lambda: MondrianBins()])
def test_the_fitting_part_never_calibrates(make):
    rng = np.random.default_rng(1)
    n = 400
    speed = rng.uniform(0.0, 2.0, n)
    angles = (0.01 + 0.02 * speed) * np.abs(rng.normal(size=n))
    true, pred = pose_pairs(angles)
    pcp = PoseCP(0.1, difficulty=make()).calibrate(true, pred, difficulty_inputs=speed)
    assert pcp.n_fit_ == 200 and pcp.n_cal_ == 200
    np.testing.assert_array_equal(pcp.fit_index_, np.arange(200))
    np.testing.assert_allclose(pcp.calibration_scores_, angles[200:])
    # three times the fitting pairs' errors: sigma scales, q_hat with it, and the radii do not move
    worse = angles.copy()
    worse[:200] *= 3.0
    t2, p2 = pose_pairs(worse)
    again = PoseCP(0.1, difficulty=make()).calibrate(t2, p2, difficulty_inputs=speed)
    query = np.linspace(0.0, 2.0, 9)
    np.testing.assert_allclose(again.threshold(difficulty_inputs=query), pcp.threshold(difficulty_inputs=query),
                               rtol=1e-9)
    # a calibrating pair's error does move it
    worse = angles.copy()
    worse[200:] *= 3.0
    t3, p3 = pose_pairs(worse)
    moved = PoseCP(0.1, difficulty=make()).calibrate(t3, p3, difficulty_inputs=speed)
    assert not np.allclose(moved.threshold(difficulty_inputs=query), pcp.threshold(difficulty_inputs=query))


def test_pose_cp_difficulty_refusals():
    true, pred = pose_pairs(np.linspace(0.01, 0.1, 100))
    speed = np.linspace(0.0, 1.0, 100)
    with pytest.raises(ValueError, match="^fit_fraction"):
        PoseCP(0.1, difficulty=AffineSpeedSigma(), fit_fraction=1.0)
    with pytest.raises(ValueError, match="^difficulty:"):
        PoseCP(0.1, difficulty="speed")
    with pytest.raises(ValueError, match="^fit_fraction: the fitting part has 1 pairs"):
        PoseCP(0.1, difficulty=AffineSpeedSigma(), fit_fraction=0.01).calibrate(true, pred, difficulty_inputs=speed)
    pcp = PoseCP(0.1, difficulty=AffineSpeedSigma())
    with pytest.raises(ValueError, match="^difficulty_inputs: required"):
        pcp.calibrate(true, pred)
    pcp.calibrate(true, pred, difficulty_inputs=speed)
    with pytest.raises(ValueError, match="^sigma, bins"):
        pcp.covers(true, pred, sigma=np.ones(100))
    with pytest.raises(ValueError, match="^difficulty_inputs: given"):
        PoseCP(0.1).calibrate(true, pred).covers(true, pred, difficulty_inputs=speed)


def test_model_without_sklearn_names_the_extra(monkeypatch):
    from egocp.calibrate import CalibrateOptions

    monkeypatch.setitem(sys.modules, "sklearn", None)
    with pytest.raises(ImportError, match=r"--adaptive model needs scikit-learn.*pip install 'egocp\[learn\]'"):
        CalibrateOptions(cal_est="e.txt", cal_gt="g.txt", adaptive="model")
    with pytest.raises(ImportError, match=r"egocp\[learn\]"):
        KinematicModelSigma().fit(np.ones((40, 7)), np.ones(40))


def test_the_speed_objects_take_the_difficulty_window_and_the_model_keeps_its_horizons():
    from egocp.difficulty.adaptive import KINEMATIC_WINDOW_S, make_difficulty
    from egocp.difficulty.causal import DEFAULT_WINDOW_S, CausalSpeed

    speed = CausalSpeed("angular", 0.2)
    assert make_difficulty("speed", speed).speed == speed and make_difficulty("mondrian", speed).speed == speed
    assert AffineSpeedSigma().speed.window == DEFAULT_WINDOW_S == MondrianBins().speed.window
    assert make_difficulty("model", speed).window == KINEMATIC_WINDOW_S == KinematicModelSigma().window == 0.5
    t = np.arange(40) / 40.0
    _, pred = pose_pairs(t ** 2)                                  # the angle t^2 about z: 2 t rad/s
    x = make_difficulty("model", speed).inputs(t, pred)
    assert x[-1, 3] == pytest.approx(t[-1])                       # over 2 s: the whole path, t^2 / t


@pytest.mark.parametrize("fields, match", [
    ({"adaptive": "speed", "fit_fraction": 0.0}, "^fit_fraction: must be in the open interval"),
    ({"adaptive": "mondrian", "fit_fraction": 1.5}, "^fit_fraction: must be in the open interval"),
    ({"fit_fraction": 0.3}, "^fit_fraction: only with adaptive"),
    ({"adaptive": "sigma"}, "^adaptive: expected one of"),
])
def test_options_refuse_bad_adaptive_fields(fields, match):
    from egocp.calibrate import CalibrateOptions

    with pytest.raises(ValueError, match=match):
        CalibrateOptions(cal_est="e.txt", cal_gt="g.txt", **fields)


def _cli(capsys, *extra):
    from egocp.cli import main

    code = main(["calibrate", "--cal-est", str(need(QUEST_EST)), "--cal-gt", str(need(QUEST_GT)), "--align", "se3",
                 "--split", "time", *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("method", ["speed", "mondrian", "model"])
def test_cli_adaptive_on_the_quest2_pair(method, capsys, tmp_path):
    if method == "model" and not HAS_SKLEARN:
        pytest.skip("scikit-learn (egocp[learn]) is not installed")
    js, csv = tmp_path / "r.json", tmp_path / "r.csv"
    code, out, _ = _cli(capsys, "--adaptive", method, "--json", str(js), "--per-frame", str(csv))
    assert code == 0
    assert f"adaptive region ({method}): fitted on the first 889 calibration pairs in time" in out
    assert "x the standard region's" in out
    head = next(line for line in out.splitlines() if line.startswith("quartile"))
    assert head.split()[-2:] == ["standard", method]                  # side by side
    summary = json.loads(js.read_text())
    a = summary["adaptive"]
    assert a["method"] == method and a["fitting_part"]["n"] == 889 and a["calibrating_part"]["n"] == 889
    assert a["fitting_part"]["last_time"] < a["calibrating_part"]["first_time"]
    assert 0.5 < a["radius"]["mean_relative_to_standard"] < 2.0
    regions = summary["conditional_coverage"]["regions"]
    assert list(regions) == ["standard", method]
    assert all(s["coverage"] is not None for s in regions[method]["strata"])
    header = csv.read_text().splitlines()[0].split(",")
    assert {"adaptive_role", "adaptive_radius", "radius_rotation_deg", "radius_translation"} <= set(header)


@pytest.mark.parametrize("extra, flag", [
    (("--adaptive", "speed", "--fit-fraction", "1.5"), "--fit-fraction: must be in the open interval"),
    (("--fit-fraction", "0.3"), "--fit-fraction: only with --adaptive"),
    (("--adaptive", "speed", "--fit-fraction", "0.001"), "--fit-fraction: the fitting part has 2 pairs"),
])
def test_cli_refuses_bad_adaptive_flags_in_one_line(extra, flag, capsys):
    code, _, err = _cli(capsys, *extra)
    assert code != 0
    lines = [x for x in err.splitlines() if "error" in x]
    assert len(lines) == 1 and flag in lines[0]
