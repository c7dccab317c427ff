"""The box region (``egocp.BoxCP``, ``egocp calibrate --region box``): one threshold on a
max-normalised score, so "rotation <= X deg and centre <= Y" holds jointly at 1 - alpha."""

from __future__ import annotations

import csv
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp import BoxCP
from egocp.cli import main
from egocp.data import Trajectory, write_tum
from egocp.geometry import Poses


def _pairs(n: int, seed: int, rot_deg: float = 2.0, trans: float = 0.05, scale: float = 1.0):
    """Ground truth and an estimate with rotation (about rot_deg) and centre (about trans) errors."""
    rng = np.random.default_rng(seed)
    true = Poses(Rotation.random(n, random_state=seed).as_matrix(), rng.normal(size=(n, 3)) * scale)
    noise = Rotation.from_rotvec(rng.normal(scale=np.radians(rot_deg), size=(n, 3))).as_matrix()
    pred = Poses(true.R @ noise, true.c + rng.normal(scale=trans * scale, size=(n, 3)))
    return true, pred


def _errors(true: Poses, pred: Poses):
    theta = (Rotation.from_matrix(true.R).inv() * Rotation.from_matrix(pred.R)).magnitude()
    return theta, np.linalg.norm(true.c - pred.c, axis=1)


def test_the_threshold_is_the_exact_order_statistic_of_the_max_normalised_scores():
    true, pred = _pairs(99, seed=3)
    alpha = 0.1
    box = BoxCP(alpha=alpha).calibrate(true, pred)
    theta, centre = _errors(true, pred)                       # scipy's angles, independent of egocp's
    m_rot, m_trans = np.median(theta), np.median(centre)
    s = np.maximum(theta / m_rot, centre / m_trans)
    k = math.ceil((99 + 1) * (1 - Fraction("0.1")))            # 90, in exact arithmetic
    assert k == 90
    assert box.m_rot_ == pytest.approx(m_rot, abs=1e-12) and box.m_trans_ == pytest.approx(m_trans, rel=1e-12)
    assert box.threshold_ == pytest.approx(np.sort(s)[k - 1], rel=1e-12)
    region = box.region_size()
    assert region.rotation_deg == pytest.approx(np.degrees(box.threshold_ * m_rot), rel=1e-12)
    assert region.translation == pytest.approx(box.threshold_ * m_trans, rel=1e-12)
    # covered means both bounds at once, and exactly k of the calibration pairs are inside
    covered = box.covers(true, pred)
    both = (theta <= box.threshold_ * m_rot + 1e-12) & (centre <= box.threshold_ * m_trans + 1e-12)
    np.testing.assert_array_equal(covered, both)
    assert covered.sum() == k


def test_joint_coverage_over_exchangeable_splits_is_one_minus_alpha():
    """300 random halves of 200 exchangeable pairs: both bounds hold together on 1 - alpha of
    the test pairs on average (a per-part 0.9 quantile would cover about 0.81 jointly)."""
    true, pred = _pairs(200, seed=11)
    rng = np.random.default_rng(0)
    cover, per_part = [], []
    for _ in range(300):
        order = rng.permutation(200)
        cal, test = order[:100], order[100:]
        box = BoxCP(alpha=0.1).calibrate(true[cal], pred[cal])
        cover.append(box.covers(true[test], pred[test]).mean())
        theta, centre = _errors(true[test], pred[test])
        region = box.region_size()
        per_part.append(((np.degrees(theta) <= region.rotation_deg) & (centre <= region.translation)).mean())
    mean = float(np.mean(cover))
    assert 0.89 <= mean <= 0.915, mean          # ceil(101 * 0.9) / 101 = 0.901 with fixed medians
    np.testing.assert_allclose(cover, per_part)  # the printed bounds are the region


def test_the_bounds_do_not_depend_on_the_length_unit():
    true, pred = _pairs(300, seed=5)
    true_mm, pred_mm = _pairs(300, seed=5, scale=1000.0)
    a, b = BoxCP().calibrate(true, pred).region_size(), BoxCP().calibrate(true_mm, pred_mm).region_size()
    assert b.rotation_deg == pytest.approx(a.rotation_deg, rel=1e-9)
    assert b.translation == pytest.approx(1000 * a.translation, rel=1e-9)


def test_refuses_a_zero_median_bad_inputs_and_an_uncalibrated_use():
    true, pred = _pairs(20, seed=1)
    exact_rotation = Poses(true.R.copy(), pred.c)
    with pytest.raises(ValueError, match="median rotation angle of the 20 calibration pairs is 0"):
        BoxCP().calibrate(true, exact_rotation)
    exact_centre = Poses(pred.R, true.c.copy())
    with pytest.raises(ValueError, match="median camera-centre error .* is 0"):
        BoxCP().calibrate(true, exact_centre)
    with pytest.raises(ValueError, match="mismatched lengths"):
        BoxCP().calibrate(true, pred[:10])
    with pytest.raises(ValueError, match="Trajectory|timestamped"):
        BoxCP().calibrate(Trajectory(np.arange(20.0), true), pred)
    with pytest.raises(ValueError, match="empty"):
        BoxCP().calibrate(true[:0], pred[:0])
    with pytest.raises(ValueError, match="alpha"):
        BoxCP(alpha=1.5)
    with pytest.raises(RuntimeError, match="not calibrated"):
        BoxCP().covers(true, pred)
    assert "not calibrated" in repr(BoxCP())


def test_too_few_pairs_give_the_whole_space_with_a_warning():
    true, pred = _pairs(5, seed=2)
    with pytest.warns(UserWarning, match="too few .* at least 9 pairs"):
        box = BoxCP(alpha=0.1).calibrate(true, pred)
    assert math.isinf(box.threshold_) and box.region_size() == (180.0, math.inf)
    assert box.covers(true, pred).all()


# --- egocp calibrate --region box --------------------------------------------------------------


def _write_pair(folder, n=400, rot_deg=1.0, trans=0.02, seed=0):
    rng = np.random.default_rng(seed)
    t = 1.0 + np.arange(n) / 30.0
    gt = Poses(Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0)).as_matrix(),
               np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0))
    noise = Rotation.from_rotvec(rng.normal(scale=np.radians(rot_deg), size=(n, 3))).as_matrix()
    est = Poses(gt.R @ noise, gt.c + rng.normal(scale=trans, size=(n, 3)))
    write_tum(folder / "gt.txt", Trajectory(t, gt))
    write_tum(folder / "est.txt", Trajectory(t, est))
    return folder / "est.txt", folder / "gt.txt"


def test_calibrate_region_box_reports_both_regions_in_stdout_json_and_csv(tmp_path, capsys):
    est, gt = _write_pair(tmp_path)
    out, frames = tmp_path / "s.json", tmp_path / "f.csv"
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--region", "box",
                 "--json", str(out), "--per-frame", str(frames)]) == 0
    text = capsys.readouterr().out
    s = json.loads(out.read_text())
    box = s["box"]
    assert s["region"] == "box"
    line = next(x for x in text.splitlines() if x.startswith("box region:"))
    assert (f"rotation <= {box['rotation_deg']:.4g} deg and centre <= {box['translation']:.4g} metres, jointly"
            in line)
    assert "test coverage: " in text and "the geodesic ball's" in text      # the ball beside the box
    assert box["ball"]["threshold"] == s["threshold"] and box["ball"]["test_coverage"] == s["test_coverage"]
    assert box["ball"]["rotation_deg"] == s["region_rotation_deg"]
    assert box["rotation_deg"] == pytest.approx(box["threshold"] * box["m_rot_deg"])
    assert box["translation"] == pytest.approx(box["threshold"] * box["m_trans"])
    assert "covered" in " ".join(box["per_frame_columns"])
    with open(frames, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[-2:] == ["box_score", "box_covered"]
    test = [r for r in rows if r["set"] == "test"]
    assert all((float(r["box_score"]) <= box["threshold"]) == (r["box_covered"] == "1") for r in rows)
    assert np.mean([r["box_covered"] == "1" for r in test]) == pytest.approx(box["test_coverage"])
    assert np.mean([r["covered"] == "1" for r in test]) == pytest.approx(s["test_coverage"])   # still the ball's
    # joint: a covered test row is inside both printed bounds
    for r in test:
        if r["box_covered"] == "1":
            assert float(r["rotation_error_deg"]) <= box["rotation_deg"] * (1 + 1e-9)
            assert float(r["centre_error"]) <= box["translation"] * (1 + 1e-9)


def test_the_default_region_is_the_ball_with_the_columns_it_always_had(tmp_path, capsys):
    est, gt = _write_pair(tmp_path, n=120)
    out, frames = tmp_path / "s.json", tmp_path / "f.csv"
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--json", str(out),
                 "--per-frame", str(frames)]) == 0
    assert "box" not in capsys.readouterr().out
    s = json.loads(out.read_text())
    assert s["region"] == "ball" and "box" not in s
    from egocp.calibrate import PER_FRAME_COLUMNS

    assert frames.read_text().splitlines()[0] == ",".join(PER_FRAME_COLUMNS)
    assert "box_score" not in PER_FRAME_COLUMNS


def test_an_infinite_box_threshold_is_written_as_strict_json(tmp_path, capsys):
    est, gt = _write_pair(tmp_path, n=14)           # 7 calibration pairs < 9 needed at alpha 0.1
    out = tmp_path / "s.json"
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--region", "box",
                 "--json", str(out)]) == 0
    assert "whole space" in capsys.readouterr().out
    box = json.loads(out.read_text())["box"]
    assert box["threshold"] is None and box["threshold_infinite"] is True and box["rotation_deg"] == 180.0
    assert box["translation_infinite"] is True


def test_region_is_validated_before_any_work(tmp_path, capsys):
    from egocp.calibrate import REGIONS, CalibrateOptions
    from egocp.cli import calibrate as cli_calibrate

    assert tuple(cli_calibrate.REGIONS) == tuple(REGIONS)          # spelled out for --help, kept equal

    with pytest.raises(ValueError, match="^region: expected one of ball, box, got 'cube'"):
        CalibrateOptions(cal_est="e.txt", cal_gt="g.txt", region="cube")
    with pytest.raises(SystemExit):
        main(["calibrate", "--cal-est", "missing.txt", "--cal-gt", "missing.txt", "--region", "cube"])
    assert "invalid choice: 'cube'" in capsys.readouterr().err


def test_a_zero_median_is_refused_naming_the_flag(tmp_path, capsys):
    est, gt = _write_pair(tmp_path, n=60, rot_deg=0.0)          # exact rotations
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--region", "box",
                 "--json", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("egocp calibrate: error: --region box: the median rotation angle")
    assert not (tmp_path / "s.json").exists()


def test_a_fixed_w_rot_whose_rotation_bound_dwarfs_the_errors_warns_naming_balanced(tmp_path, capsys):
    """KITTI-like: metres of centre error, a degree of rotation error: w_rot = 1 lets tens of degrees in."""
    est, gt = _write_pair(tmp_path, n=300, rot_deg=0.5, trans=0.3)
    for w_rot, warned in (("1", True), ("balanced", False)):
        out = tmp_path / f"{w_rot}.json"
        assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--w-rot", w_rot,
                     "--json", str(out)]) == 0
        s = json.loads(out.read_text())
        notes = [w for w in s["warnings"] if "--w-rot balanced" in w]
        assert bool(notes) == warned, s["warnings"]
        if warned:
            assert s["region_rotation_deg"] > 10 * 2.0 and f"{s['region_rotation_deg']:.3g} deg" in notes[0]
            assert "--w-rot balanced" in capsys.readouterr().err
    capsys.readouterr()
