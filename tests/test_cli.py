"""The command line: ``egocp calibrate`` on real and written trajectories, errors, script."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp import __version__
from egocp.cli import main
from egocp.conformal import conformal_quantile
from egocp.data import Trajectory, read_kitti, read_tum, write_kitti, write_tum
from egocp.geometry import Poses

from helpers import KITTI_GT, TUM_EST, TUM_GT, need


def _printed_threshold(out: str) -> float:
    m = re.search(r"threshold[^:]*:\s*([0-9.eE+-]+)", out)
    assert m, f"no threshold line in output:\n{out}"
    return float(m.group(1))


# --- TUM on the real RGBD-SLAM estimate ---------------------------------------------------


def test_calibrate_on_real_tum_prints_threshold_and_region_and_writes_json(tmp_path, capsys):
    est, gt = need(TUM_EST), need(TUM_GT)
    out_json = tmp_path / "out.json"
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--json", str(out_json)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "threshold" in out and "region" in out

    summary = json.loads(out_json.read_text())
    for key in ("n_cal", "threshold", "region_rotation_deg", "region_translation"):
        assert key in summary
    assert summary["n_cal"] == 786  # estimate poses within 20 ms of a ground-truth time
    q = summary["threshold"]
    assert math.isfinite(q) and q > 0
    assert _printed_threshold(out) == pytest.approx(q, rel=1e-5)
    # default weights 1, 1: the radius is an angle in radians or a distance in metres
    assert summary["region_rotation_deg"] == pytest.approx(math.degrees(min(q, math.pi)))
    assert summary["region_translation"] == pytest.approx(q)
    assert "test_coverage" not in summary


def test_calibrate_threshold_is_the_conformal_quantile_of_the_paired_scores(tmp_path):
    from egocp.pairing import paired_scores

    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    scores = paired_scores(est, gt, "geodesic").scores
    out_json = tmp_path / "s.json"
    assert main(["calibrate", "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT),
                 "--alpha", "0.2", "--json", str(out_json)]) == 0
    summary = json.loads(out_json.read_text())
    assert summary["alpha"] == 0.2
    assert summary["threshold"] == conformal_quantile(scores, 0.2)


def test_calibrate_with_the_same_files_as_test_covers_at_least_the_target(tmp_path, capsys):
    est, gt = str(need(TUM_EST)), str(need(TUM_GT))
    out_json = tmp_path / "out.json"
    rc = main(["calibrate", "--cal-est", est, "--cal-gt", gt, "--test-est", est, "--test-gt", gt,
               "--json", str(out_json)])
    assert rc == 0
    assert "test coverage" in capsys.readouterr().out
    summary = json.loads(out_json.read_text())
    assert summary["n_test"] == 786
    # the calibration scores themselves: at least ceil((n+1)(1-alpha)) of n are covered
    assert 0.9 <= summary["test_coverage"] <= 1.0


def test_calibrate_on_two_halves_reports_test_coverage(tmp_path):
    est = read_tum(need(TUM_EST))
    half = len(est) // 2
    first, second = tmp_path / "est_first.txt", tmp_path / "est_second.txt"
    write_tum(first, est[:half])
    write_tum(second, est[half:])
    out_json = tmp_path / "out.json"
    rc = main(["calibrate", "--cal-est", str(first), "--cal-gt", str(TUM_GT),
               "--test-est", str(second), "--test-gt", str(TUM_GT), "--json", str(out_json)])
    assert rc == 0
    summary = json.loads(out_json.read_text())
    assert summary["n_cal"] + summary["n_test"] == 786
    assert summary["n_cal_unmatched"] + summary["n_test_unmatched"] == 788 - 786
    assert 0.0 <= summary["test_coverage"] <= 1.0


@pytest.mark.parametrize("score", ["chordal", "vector"])
def test_calibrate_with_other_scores(tmp_path, score):
    out_json = tmp_path / "out.json"
    rc = main(["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)),
               "--score", score, "--json", str(out_json)])
    assert rc == 0
    summary = json.loads(out_json.read_text())
    assert summary["score"] == score
    assert summary["threshold"] > 0
    # the stored-vector score has no separable rotation/translation extent
    assert ("region_rotation_deg" in summary) == (score == "chordal")


# --- KITTI (index pairing) --------------------------------------------------------------


def _kitti_pair(tmp_path, n: int = 400, n_gt: int | None = None):
    """A ground truth and an estimate with known per-frame errors, written as KITTI."""
    full = read_kitti(need(KITTI_GT))
    gt, base = full[: n if n_gt is None else n_gt], full[:n]
    rng = np.random.default_rng(0)
    omega = rng.normal(scale=0.02, size=(n, 3))
    dc = rng.normal(scale=0.5, size=(n, 3))
    est = Poses(base.poses.R @ Rotation.from_rotvec(omega).as_matrix(), base.poses.c + dc)
    gt_path, est_path = tmp_path / "gt_kitti.txt", tmp_path / "est_kitti.txt"
    write_kitti(gt_path, gt)
    write_kitti(est_path, Trajectory(np.arange(n, dtype=float), est))
    expected = np.sqrt((np.linalg.norm(omega, axis=1) ** 2) + (np.linalg.norm(dc, axis=1) ** 2))
    return est_path, gt_path, expected


def test_calibrate_kitti_pairs_by_index(tmp_path, capsys):
    est_path, gt_path, expected = _kitti_pair(tmp_path)
    out_json = tmp_path / "out.json"
    rc = main(["calibrate", "--format", "kitti", "--cal-est", str(est_path), "--cal-gt", str(gt_path),
               "--test-est", str(est_path), "--test-gt", str(gt_path), "--json", str(out_json)])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads(out_json.read_text())
    assert summary["n_cal"] == len(expected) and summary["n_cal_unmatched"] == 0
    # frame i of the estimate was scored against frame i of the ground truth
    assert summary["threshold"] == pytest.approx(conformal_quantile(expected, 0.1), rel=1e-9)
    assert 0.9 <= summary["test_coverage"] <= 1.0


def test_calibrate_kitti_with_unequal_lengths_fails_naming_the_file(tmp_path, capsys):
    est_path, gt_path, _ = _kitti_pair(tmp_path, n=400, n_gt=399)
    rc = main(["calibrate", "--format", "kitti", "--cal-est", str(est_path), "--cal-gt", str(gt_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert str(est_path) in err
    assert "400" in err and "399" in err


# --- errors -----------------------------------------------------------------------------


def test_calibrate_with_a_missing_file_fails_naming_it(tmp_path, capsys):
    missing = tmp_path / "no_such_estimate.txt"
    gt = tmp_path / "gt.txt"
    write_tum(gt, Trajectory([0.0, 1.0], Poses.identity(2)))
    rc = main(["calibrate", "--cal-est", str(missing), "--cal-gt", str(gt)])
    assert rc == 2
    captured = capsys.readouterr()
    assert str(missing) in captured.err
    assert "Traceback" not in captured.err


def test_calibrate_with_a_malformed_file_fails_naming_file_and_line(tmp_path, capsys):
    gt = tmp_path / "gt.txt"
    write_tum(gt, Trajectory([0.0, 1.0], Poses.identity(2)))
    bad = tmp_path / "bad.txt"
    bad.write_text("# header\n0.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 2\n")
    rc = main(["calibrate", "--cal-est", str(bad), "--cal-gt", str(gt)])
    assert rc == 2
    assert f"{bad}:3" in capsys.readouterr().err


def test_calibrate_with_only_one_of_the_test_files_fails(tmp_path, capsys):
    gt = tmp_path / "gt.txt"
    write_tum(gt, Trajectory([0.0, 1.0], Poses.identity(2)))
    rc = main(["calibrate", "--cal-est", str(gt), "--cal-gt", str(gt), "--test-est", str(gt)])
    assert rc == 2
    assert "--test-gt" in capsys.readouterr().err


def test_calibrate_with_no_time_overlap_fails(tmp_path, capsys):
    gt, est = tmp_path / "gt.txt", tmp_path / "est.txt"
    write_tum(gt, Trajectory([0.0, 1.0], Poses.identity(2)))
    write_tum(est, Trajectory([50.0, 51.0], Poses.identity(2)))
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt)])
    assert rc == 2
    assert str(est) in capsys.readouterr().err


# --- installed console script -----------------------------------------------------------


def test_console_script_reports_the_version():
    script = Path(sys.executable).parent / ("egocp.exe" if sys.platform == "win32" else "egocp")
    if not script.exists():
        pytest.skip(f"console script not installed next to {sys.executable} (pip install -e .)")
    res = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"egocp {__version__}"


def test_synth_and_calibrate_on_epic_fields_files(tmp_path, capsys):
    root = tmp_path / "syn"
    assert main(["synth", "--root", str(root), "--participants", "P02", "--frames", "400", "--no-render"]) == 0
    files = sorted(root.glob("P02_*.json"))
    assert len(files) >= 3
    out = tmp_path / "region.json"
    code = main(["calibrate", "--format", "epic", "--cal-est", str(files[0]), "--cal-gt", str(files[0]),
                 "--test-est", str(files[1]), "--test-gt", str(files[1]), "--json", str(out)])
    assert code == 0
    summary = json.loads(out.read_text())
    # an estimate equal to the truth: zero threshold, everything covered, all frames paired
    assert summary["threshold"] == 0.0 and summary["test_coverage"] == 1.0
    assert summary["n_cal_unmatched"] == 0
    assert "test coverage: 1.0000" in capsys.readouterr().out
