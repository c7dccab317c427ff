"""egocp forecast: const-vel regions from a lone trajectory, online with delayed truths; --fps."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp import OnlinePoseCP
from egocp.calibrate import ReadOptions
from egocp.cli import main
from egocp.conformal.online_delayed import DelayedACI
from egocp.data.trajectories import Trajectory, write_tum
from egocp.forecast import ForecastOptions, frame_rate, run_forecast
from egocp.geometry import Poses

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
TUM = REAL / "tum_fr1_xyz_groundtruth.txt"
KITTI = REAL / "kitti_00_groundtruth.txt"


def _walk(n=600, fps=30.0, seed=0):
    """A smooth head-like walk with turns: timestamps in seconds."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    yaw = np.cumsum(rng.normal(scale=0.02, size=n)) + 0.5 * np.sin(t)
    R = Rotation.from_euler("zyx", np.stack([yaw, 0.1 * np.sin(2 * t), 0.05 * np.cos(t)], axis=1)).as_matrix()
    c = np.stack([np.cos(0.3 * t), np.sin(0.3 * t), 0.01 * np.sin(5 * t)], axis=1)
    return Trajectory(t + 100.0, Poses(R, c))


@pytest.fixture(scope="module")
def walk_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("fc") / "walk.txt"
    write_tum(p, _walk())
    return p


def test_forecast_on_a_synthetic_walk(walk_file):
    r = run_forecast(ForecastOptions(traj=walk_file, horizon=5, online="aci", gamma=0.01))
    assert r.fps == pytest.approx(30.0) and r.fps_source == "median frame interval"
    assert r.n_forecasts == 600 - 5 - 1 and r.n_cal + r.n_test == r.n_forecasts
    assert 0.8 < r.test_coverage <= 1.0
    assert [s.stratum for s in r.conditional.strata] == [1, 2, 3, 4]
    assert sum(s.n for s in r.conditional.strata) + (r.conditional.undefined.n if r.conditional.undefined else 0) \
        == r.n_test
    assert r.online.delay == 4 and r.online.n_stream == r.n_test
    assert abs((1 - r.online.coverage) - r.alpha) <= r.online.bound
    test = r.frames.rows(r.frames["set"] == "test")
    np.testing.assert_allclose(test["target_timestamp"] - test["timestamp"], 5 / 30.0)


def test_online_stream_equals_a_delayed_aci_run_without_gaps(walk_file):
    """No registration holes: the frame-driven reveals are DelayedACI with delay k - 1."""
    o = ForecastOptions(traj=walk_file, horizon=3, online="aci", gamma=0.02, split="time")
    r = run_forecast(o)
    f = r.frames
    cal, test = f.rows(f["set"] == "cal"), f.rows(f["set"] == "test")
    ref = DelayedACI(0.1, 0.02, delay=2).calibrate(cal["score"]).run(test["score"])
    np.testing.assert_array_equal(test["online_radius"], ref.threshold)
    np.testing.assert_array_equal(test["online_covered"].astype(bool), ref.covered)


def test_online_pose_cp_steps():
    walk = _walk(200)
    true, pred = walk.poses[3:], walk.poses[:-3]            # a lagged "forecast"
    cp = OnlinePoseCP(alpha=0.2, delay=1, w_rot="balanced", gamma=0.05).calibrate(true[:80], pred[:80])
    a = cp.predict_region(pred[80:81])
    cp.predict_region(pred[81:82])
    with pytest.raises(RuntimeError, match="due"):
        cp.predict_region(pred[82:83])
    with pytest.raises(ValueError, match="pred: not the forecast"):
        cp.update(true[80:81], pred[81:82])
    assert cp.update(true[80:81], pred[80:81]) in (True, False)
    assert cp.pending == 1 and a.rotation_deg > 0 and a.translation > 0
    assert cp.w_rot_ > 0 and cp.w_rot_ != 1.0


def test_frame_rate_is_the_median_interval():
    assert frame_rate([0.0, 0.01, 0.02, 0.05, 0.06]) == pytest.approx(100.0)


@pytest.mark.parametrize("argv, flag", [
    (["--horizon", "0"], "--horizon"),
    (["--horizon", "10", "--fps", "0"], "--fps"),
    (["--horizon", "10", "--fps", "-3"], "--fps"),
    (["--horizon", "100000"], "--horizon 100000: longer than the trajectory"),
    (["--horizon", "5", "--gamma", "0.1"], "--gamma: only with --online"),
    (["--horizon", "5", "--online", "pid", "--gamma", "0.1"], "--gamma: only with --online aci"),
    (["--horizon", "5", "--format", "kitti"], "--fps: KITTI files have no timestamps"),
])
def test_bad_input_is_refused_in_one_line_naming_the_flag(walk_file, tmp_path, capsys, argv, flag):
    out = tmp_path / "s.json"
    assert main(["forecast", str(walk_file), *argv, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0]
    assert not out.exists()


def test_online_needs_a_horizon(walk_file, capsys):
    with pytest.raises(SystemExit):
        main(["forecast", str(walk_file), "--online", "aci"])
    assert "--horizon" in capsys.readouterr().err


def test_cli_outputs_as_one_set(walk_file, tmp_path, capsys):
    j, c = tmp_path / "f.json", tmp_path / "f.csv"
    assert main(["forecast", str(walk_file), "--horizon", "4", "--online", "pid", "--json", str(j),
                 "--per-frame", str(c)]) == 0
    printed = capsys.readouterr().out
    assert "test coverage" in printed and "online (pid" in printed and "Q4" in printed
    s = json.loads(j.read_text())
    assert s["command"] == "forecast" and s["horizon"] == 4 and s["online"]["method"] == "pid"
    assert s["outputs"]["per_frame"]["path"] == str(c)
    assert len(s["conditional_coverage"]["strata"]) == 4
    header = c.read_text().splitlines()[0].split(",")
    assert header[:3] == ["set", "frame", "timestamp"] and "quartile" in header and "online_covered" in header


@pytest.mark.skipif(not TUM.exists(), reason="the real TUM file is not in ../shared/data/real")
def test_tum_fr1_xyz_ground_truth():
    r = run_forecast(ForecastOptions(traj=TUM, horizon=10, online="aci"))
    assert r.fps == pytest.approx(100.0, rel=0.01) and r.n_forecasts > 2900
    assert 0.88 < r.test_coverage < 0.94 and 1.5 < r.region_rotation_deg < 4.0
    assert abs((1 - r.online.coverage) - 0.1) < 0.03


@pytest.mark.skipif(not KITTI.exists(), reason="the real KITTI file is not in ../shared/data/real")
def test_kitti_needs_fps_and_runs_with_it(capsys):
    assert main(["forecast", str(KITTI), "--horizon", "10"]) == 2
    assert "--fps: KITTI files have no timestamps (their times are frame indices): give --fps" in \
        capsys.readouterr().err
    r = run_forecast(ForecastOptions(traj=KITTI, horizon=10, w_rot="balanced", read=ReadOptions(fps=10.0)))
    assert r.fps == 10.0 and r.fps_source == "fps" and r.n_forecasts == 4541 - 11
    assert 0.85 < r.test_coverage < 0.95


@pytest.mark.skipif(not KITTI.exists(), reason="the real KITTI file is not in ../shared/data/real")
def test_calibrate_fps_times_a_kitti_file(tmp_path, capsys):
    est = tmp_path / "est.txt"
    a = np.loadtxt(KITTI)[:400]
    a[:, [3, 7, 11]] += np.random.default_rng(0).normal(scale=0.05, size=(len(a), 3))
    np.savetxt(est, a)
    gt = tmp_path / "gt.txt"
    np.savetxt(gt, np.loadtxt(KITTI)[:400])
    csv = tmp_path / "p.csv"
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--fps", "10",
                 "--per-frame", str(csv)]) == 0
    times = sorted(float(line.split(",")[1]) for line in csv.read_text().splitlines()[1:])
    assert times[1] - times[0] == pytest.approx(0.1)
    capsys.readouterr()
    tum = tmp_path / "w.txt"
    write_tum(tum, _walk(50))
    assert main(["calibrate", "--cal-est", str(tum), "--cal-gt", str(tum), "--fps", "10"]) == 2
    assert "--fps: only for files without times" in capsys.readouterr().err


def test_forecast_adaptive_region_beside_the_standard_one(walk_file, tmp_path, capsys):
    js, csv = tmp_path / "f.json", tmp_path / "f.csv"
    assert main(["forecast", str(walk_file), "--horizon", "5", "--adaptive", "speed", "--online", "aci",
                 "--json", str(js), "--per-frame", str(csv)]) == 0
    out = capsys.readouterr().out
    head = next(line for line in out.splitlines() if line.strip().startswith("quartile"))
    assert head.split()[-4:] == ["standard", "speed", "online", "aci"]   # one column per region
    s = json.loads(js.read_text())
    assert s["adaptive"]["method"] == "speed" and s["adaptive"]["fitting_part"]["drawn"] == "at random, seed 0"
    assert list(s["conditional_coverage_regions"]) == ["standard", "speed", "online aci"]
    assert s["online"]["conditional_coverage"] == s["conditional_coverage_regions"]["online aci"]
    assert {"adaptive_role", "adaptive_radius", "adaptive_covered"} <= set(csv.read_text().splitlines()[0].split(","))


def test_forecast_fit_fraction_needs_adaptive(walk_file, capsys):
    assert main(["forecast", str(walk_file), "--horizon", "5", "--fit-fraction", "0.3"]) != 0
    assert "--fit-fraction: only with --adaptive speed, model or mondrian" in capsys.readouterr().err
