"""``egocp calibrate --relation relative``: evo_rpe's relative pose error, checked against an
independent numpy computation on TUM fr1/xyz, and how the relative pairs meet the splits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egocp.calibrate import CalibrateOptions, run_calibrate
from egocp.calibrate.relative import chain_pairs, drift_warning
from egocp.cli import main
from egocp.data import associate

from helpers import TUM_EST, TUM_GT, need


def _matrices(traj) -> np.ndarray:
    """4x4 camera-to-world matrices from the TUM file's own numbers (quaternion x y z w read
    from the text again, not from egocp's poses)."""
    rows = np.array([[float(v) for v in line.split()] for line in traj.read_text().splitlines()
                     if line.strip() and not line.startswith("#")])
    x, y, z, w = (rows[:, 4 + k] for k in range(4))
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    T = np.zeros((len(rows), 4, 4))
    T[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), rows[:, 1]], axis=1)
    T[:, 1] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), rows[:, 2]], axis=1)
    T[:, 2] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), rows[:, 3]], axis=1)
    T[:, 3, 3] = 1.0
    return rows[:, 0], T


def _evo_rpe(delta: int, max_diff: float = 0.01):
    """evo_rpe's translation_part and rotation_angle_deg errors (consecutive pairs, delta in
    frames), computed here as evo's ``RPE.rpe_base`` does: E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)."""
    t_est, P = _matrices(need(TUM_EST))
    t_gt, Q = _matrices(need(TUM_GT))
    ia, ib = associate(t_est, t_gt, max_diff, one_to_one=True)
    P, Q, t = P[ia], Q[ib], t_est[ia]
    ids = np.arange(0, len(P), delta)
    i, j = ids[:-1], ids[1:]
    E = np.linalg.inv(np.linalg.inv(Q[i]) @ Q[j]) @ (np.linalg.inv(P[i]) @ P[j])
    trans = np.linalg.norm(E[:, :3, 3], axis=1)
    angle = np.degrees(np.arccos(np.clip((np.trace(E[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)))
    return t[j], trans, angle


@pytest.mark.parametrize("delta", [1, 5])
def test_relative_errors_equal_evo_rpe(tmp_path, capsys, delta):
    out, frames = tmp_path / "s.json", tmp_path / "f.csv"
    rc = main(["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), "--max-diff", "0.01",
               "--split", "none", "--relation", "relative", "--delta", str(delta), "--json", str(out),
               "--per-frame", str(frames)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    rows = np.genfromtxt(frames, delimiter=",", names=True, dtype=None, encoding="utf-8")
    t, trans, angle = _evo_rpe(delta)
    np.testing.assert_allclose(rows["timestamp"], t, rtol=0, atol=0)          # the later frame's time
    np.testing.assert_allclose(rows["centre_error"], trans, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rows["rotation_error_deg"], angle, atol=1e-6)
    rel = json.loads(out.read_text())["relation"]
    assert rel["kind"] == "relative" and rel["delta"] == delta and rel["delta_unit"] == "f"
    assert rel["n_relative_pairs"] == {"cal": len(t)} and rel["n_dropped_straddling"] == 0
    assert "relation: relative pose error over" in cap.out


@pytest.fixture(scope="module")
def fr1():
    return need(TUM_EST), need(TUM_GT)


def test_se3_alignment_leaves_relative_motions_alone_sim3_scales_them(fr1):
    est, gt = fr1
    runs = {a: run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, relation="relative", split="none",
                                              alignment=a)) for a in ("none", "se3", "sim3")}
    np.testing.assert_allclose(runs["se3"].frames["score"], runs["none"].frames["score"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(runs["se3"].frames["rotation_error_deg"], runs["none"].frames["rotation_error_deg"],
                               atol=1e-9)
    s = runs["sim3"].alignment["scale"]
    assert abs(s - 1) > 1e-4
    # rotations unchanged; the estimated relative translation scaled by s before the difference
    np.testing.assert_allclose(runs["sim3"].frames["rotation_error_deg"], runs["none"].frames["rotation_error_deg"],
                               atol=1e-9)
    assert not np.allclose(runs["sim3"].frames["centre_error"], runs["none"].frames["centre_error"])


def test_splits_of_relative_pairs(fr1):
    est, gt = fr1
    n_chain = len(chain_pairs(np.arange(786.0), 1)[0])                          # 786 pairs at 0.02 s
    rnd = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, relation="relative"))
    rel = rnd.relation
    assert rel["n_relative_pairs"]["cal"] + rel["n_relative_pairs"]["test"] == n_chain == rnd.n_cal + rnd.n_test
    assert rel["n_dropped_straddling"] == 0                     # the relative pairs themselves are split
    assert "block_split_coverage" in rnd.to_json()
    tim = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, relation="relative", split="time"))
    assert tim.relation["n_dropped_straddling"] == 1 and tim.n_cal + tim.n_test == n_chain - 1
    assert tim.frames["timestamp"][tim.frames["set"] == "cal"].max() < tim.frames["timestamp"][
        tim.frames["set"] == "test"].min()
    seq = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, relation="relative", split="sequence",
                                         delta=3))
    # every cut between a calibration and a test block drops the relative pair across it
    assert 1 <= seq.relation["n_dropped_straddling"] <= 9
    sec = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, relation="relative", split="none", delta=0.5,
                                         delta_unit="s"))
    gaps = np.diff(sec.frames["timestamp"])
    assert sec.relation["delta_unit"] == "s" and np.all(gaps >= 0.5) and np.all(gaps < 0.6)


def test_relation_refusals(fr1, tmp_path, capsys):
    est, gt = fr1
    for kwargs, message in (({"delta": 2}, r"^delta: only with relation relative"),
                            ({"relation": "relative", "delta": 1.5}, r"^delta: must be a whole number of frames"),
                            ({"relation": "relative", "delta": 0, "delta_unit": "s"}, r"^delta: must be > 0"),
                            ({"relation": "relative", "delta_unit": "m"}, r"^delta_unit: expected one of f, s"),
                            ({"relation": "both"}, r"^relation: expected one of absolute, relative")):
        with pytest.raises(ValueError, match=message):
            CalibrateOptions(cal_est=est, cal_gt=gt, **kwargs)
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--relation", "relative", "--delta",
               "5000"])
    err = capsys.readouterr().err
    assert rc == 2 and "--delta 5000 (frames): 0 relative pairs" in err
    kitti = [tmp_path / "k1.txt", tmp_path / "k2.txt"]
    for off, path in enumerate(kitti):
        path.write_text("".join(" ".join(["1", "0", "0", str(k + off / 10), "0", "1", "0", "0", "0", "0", "1", "0"])
                                + "\n" for k in range(30)))
    rc = main(["calibrate", "--cal-est", str(kitti[0]), "--cal-gt", str(kitti[1]),
               "--relation", "relative", "--delta-unit", "s", "--delta", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "--delta-unit s: --cal-est is read as kitti, which carries no times" in err


def test_drift_warning_rule():
    scores = np.full(100, 2.0)
    text = drift_warning("time", 0.0, scores, 1.0, 0.1)
    assert "--relation relative" in text and "drifts" in text
    assert drift_warning("time", 0.75, scores, 1.0, 0.1) is None          # within 0.2 of the target
    assert drift_warning("time", 0.5, np.full(100, 0.5), 1.0, 0.1) is None   # the typical test pair is inside
    assert drift_warning("random", 0.0, scores, 1.0, 0.1) is None
    assert drift_warning("time", 0.0, scores, 1.0, 0.1, relation="relative") is None
