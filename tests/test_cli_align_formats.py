"""``egocp calibrate`` with alignment (``--align``) and the trajectory formats (``--format``)."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from egocp.cli import main
from egocp.data import read_tum

from helpers import TUM_EST, TUM_FR2_EST, TUM_FR2_GT, TUM_GT, need


def _run(tmp_path, capsys, *extra):
    out = tmp_path / "s.json"
    rc = main(["calibrate", *extra, "--json", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return json.loads(out.read_text()), captured


def test_sim3_on_fr2_desk_gives_the_aligned_radius_and_says_what_it_fitted(tmp_path, capsys):
    est, gt = str(need(TUM_FR2_EST)), str(need(TUM_FR2_GT))
    s, cap = _run(tmp_path, capsys, "--cal-est", est, "--cal-gt", gt, "--align", "sim3")
    # evo -as and the numbers: radius 0.023 (about 1.4 deg, 23 mm) after a Sim(3) fit
    assert s["threshold"] == pytest.approx(0.023, rel=0.10)
    assert 1.2 < s["region_rotation_deg"] < 1.5 and s["region_translation"] == pytest.approx(0.023, rel=0.10)
    a = s["alignment"]
    assert a["method"] == "sim3" and a["fitted_on"] == "calibration pairs" and a["n_pairs"] == s["n_cal"]
    assert a["scale"] == pytest.approx(0.997, abs=0.002)
    assert a["rms_centre_error_before"] > 1.0 and a["rms_centre_error_after"] < 0.01
    assert 0.85 < s["test_coverage"] <= 1.0
    assert "alignment: sim3 fitted on" in cap.out and "warning" not in cap.err


def test_unaligned_frames_give_a_warning_that_names_the_option(tmp_path, capsys):
    est, gt = str(need(TUM_FR2_EST)), str(need(TUM_FR2_GT))
    s, cap = _run(tmp_path, capsys, "--cal-est", est, "--cal-gt", gt)
    assert s["region_rotation_deg"] == 180.0 and s["threshold"] > 5   # the frame difference, not an error
    assert "different frames" in cap.err and "--align" in cap.err
    assert any("--align" in w for w in s["warnings"])
    # a pair in one frame (fr1/xyz, RGBD-SLAM in the mocap frame) gives no such warning
    _, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)))
    assert "different frames" not in cap.err


def test_the_alignment_never_sees_the_test_ground_truth(tmp_path, capsys):
    from egocp.data import write_tum
    from egocp.data.trajectories import Trajectory
    from egocp.geometry import Poses

    est, gt = read_tum(need(TUM_FR2_EST)), read_tum(need(TUM_FR2_GT))
    half = len(est) // 2
    paths = {}
    for name, traj in {"cal_est": est[:half], "test_est": est[half:], "cal_gt": gt}.items():
        paths[name] = tmp_path / f"{name}.txt"
        write_tum(paths[name], traj)
    runs = []
    for shift in (0.0, 5.0):   # a test ground truth moved by 5 m: same fit, same threshold
        moved = Trajectory(gt.timestamps, Poses(gt.poses.R, gt.poses.c + shift, validate=False))
        write_tum(tmp_path / "test_gt.txt", moved)
        s, _ = _run(tmp_path, capsys, "--cal-est", str(paths["cal_est"]), "--cal-gt", str(paths["cal_gt"]),
                    "--test-est", str(paths["test_est"]), "--test-gt", str(tmp_path / "test_gt.txt"),
                    "--align", "se3")
        runs.append(s)
    assert runs[0]["alignment"] == runs[1]["alignment"] and runs[0]["threshold"] == runs[1]["threshold"]
    assert runs[0]["test_coverage"] > 0.5 and runs[1]["test_coverage"] == 0.0


def test_n_to_align_fits_on_the_first_calibration_pairs(tmp_path, capsys):
    est, gt = str(need(TUM_FR2_EST)), str(need(TUM_FR2_GT))
    s, _ = _run(tmp_path, capsys, "--cal-est", est, "--cal-gt", gt, "--align", "se3", "--n-to-align", "100")
    assert s["alignment"]["n_pairs"] == 100 and "first 100" in s["alignment"]["fitted_on"]
    full, _ = _run(tmp_path, capsys, "--cal-est", est, "--cal-gt", gt, "--align", "se3")
    assert s["alignment"]["rotation"] != full["alignment"]["rotation"]


def _aria_csv(path, traj) -> None:
    """``traj`` written as an Aria MPS closed_loop_trajectory.csv (28 columns, microseconds)."""
    cols = ("graph_uid,tracking_timestamp_us,utc_timestamp_ns,tx_world_device,ty_world_device,tz_world_device,"
            "qx_world_device,qy_world_device,qz_world_device,qw_world_device,device_linear_velocity_x_device,"
            "device_linear_velocity_y_device,device_linear_velocity_z_device,angular_velocity_x_device,"
            "angular_velocity_y_device,angular_velocity_z_device,gravity_x_world,gravity_y_world,"
            "gravity_z_world,quality_score,geo_available,tx_ecef_device,ty_ecef_device,tz_ecef_device,"
            "qx_ecef_device,qy_ecef_device,qz_ecef_device,qw_ecef_device").split(",")
    q = traj.poses.quat_wxyz()
    lines = [",".join(cols)]
    for t, c, (w, x, y, z) in zip(traj.timestamps, traj.poses.c, q):
        us = int(round(t * 1e6))
        vals = {"graph_uid": "0f0e", "tracking_timestamp_us": str(us), "utc_timestamp_ns": str(us * 1000),
                "tx_world_device": repr(float(c[0])), "ty_world_device": repr(float(c[1])), "tz_world_device": repr(float(c[2])),
                "qx_world_device": repr(float(x)), "qy_world_device": repr(float(y)), "qz_world_device": repr(float(z)),
                "qw_world_device": repr(float(w)), "quality_score": "1.0", "geo_available": "0"}
        lines.append(",".join(vals.get(col, "0.0") for col in cols))
    path.write_text("\n".join(lines) + "\n")


def test_an_aria_ground_truth_calibrates_without_conversion(tmp_path, capsys):
    est, gt = need(TUM_EST), need(TUM_GT)
    aria = tmp_path / "closed_loop_trajectory.csv"
    _aria_csv(aria, read_tum(gt))
    tum, _ = _run(tmp_path, capsys, "--cal-est", str(est), "--cal-gt", str(gt))
    mixed, cap = _run(tmp_path, capsys, "--cal-est", str(est), "--cal-gt", str(aria))
    assert mixed["formats"] == {"cal_est": "tum", "cal_gt": "aria"}
    assert mixed["units"]["translation"] == "metres (Aria MPS)" and "metres" in cap.out
    assert mixed["n_cal"] == tum["n_cal"]
    assert mixed["threshold"] == pytest.approx(tum["threshold"], rel=1e-9)
    assert mixed["test_coverage"] == tum["test_coverage"]


def test_a_csv_with_named_columns(tmp_path, capsys):
    est, gt = need(TUM_EST), need(TUM_GT)
    g = read_tum(gt)
    q = g.poses.quat_wxyz()
    rows = ["time_ms;px;py;pz;w;x;y;z"] + [";".join(repr(float(v)) for v in (t * 1e3, *c, *qq))
                                          for t, c, qq in zip(g.timestamps, g.poses.c, q)]
    csv = tmp_path / "gt.csv"
    csv.write_text("\n".join(rows) + "\n")
    spec = "t=time_ms,x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z"
    tum, _ = _run(tmp_path, capsys, "--cal-est", str(est), "--cal-gt", str(gt), "--split", "none")
    # --columns applies to every file: the estimate goes through the same csv reader as a TUM table
    e = read_tum(est)
    eq = e.poses.quat_wxyz()
    est_csv = tmp_path / "est.csv"
    est_csv.write_text("\n".join(["time_ms;px;py;pz;w;x;y;z"] + [
        ";".join(repr(float(v)) for v in (t * 1e3, *c, *qq)) for t, c, qq in zip(e.timestamps, e.poses.c, eq)]) + "\n")
    s, _ = _run(tmp_path, capsys, "--cal-est", str(est_csv), "--cal-gt", str(csv), "--format", "csv",
                "--columns", spec, "--time-unit", "ms", "--split", "none")
    assert s["formats"] == {"cal_est": "csv", "cal_gt": "csv"} and s["n_cal"] == tum["n_cal"]
    assert s["threshold"] == pytest.approx(tum["threshold"], rel=1e-9)


@pytest.mark.parametrize("args, message", [
    (["--n-to-align", "10"], "--n-to-align: only with --align"),
    (["--align", "se3", "--n-to-align", "0"], "--n-to-align: must be a positive"),
    (["--format", "tum", "--columns", "x=a"], "--columns: only for files read as csv"),
    (["--format", "kitti", "--time-unit", "ms"], "--time-unit: only for csv or tum files"),
    (["--format", "tum", "--graph-uid", "x"], "--graph-uid: only for Aria MPS files"),
])
def test_alignment_and_format_options_are_checked(tmp_path, capsys, args, message):
    rc = main(["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), *args])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1


def test_too_few_pairs_to_align_is_a_clear_error(tmp_path, capsys):
    from egocp.data import write_tum

    t = read_tum(need(TUM_GT))[:2]
    write_tum(tmp_path / "a.txt", t)
    rc = main(["calibrate", "--cal-est", str(tmp_path / "a.txt"), "--cal-gt", str(tmp_path / "a.txt"),
               "--split", "none", "--align", "sim3"])
    err = capsys.readouterr().err
    assert rc == 2 and "egocp calibrate: error:" in err and np.size(err.strip().splitlines()) == 1


# --- what a reviewer's probes found ------------------------------------------------------------


def _tum_lines(traj, scale: float = 1.0) -> str:
    q = traj.poses.quat_wxyz()
    return "".join(f"{t * scale:.0f} " + " ".join(repr(float(v)) for v in (*c, qq[1], qq[2], qq[3], qq[0])) + "\n"
                   for t, c, qq in zip(traj.timestamps, traj.poses.c, q))


def test_a_tum_file_in_nanoseconds_reads_with_time_unit(tmp_path, capsys):
    est = read_tum(need(TUM_EST))
    ns = tmp_path / "orbslam3.txt"
    ns.write_text(_tum_lines(est, 1e9))
    rc = main(["calibrate", "--cal-est", str(ns), "--cal-gt", str(TUM_GT)])
    assert rc == 2 and "--time-unit ns" in capsys.readouterr().err      # auto detection says what to pass
    s, _ = _run(tmp_path, capsys, "--cal-est", str(ns), "--cal-gt", str(TUM_GT), "--format", "tum",
                "--time-unit", "ns", "--gt-time-unit", "s")
    ref, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT))
    assert s["n_cal"] == ref["n_cal"] and s["threshold"] == pytest.approx(ref["threshold"], rel=1e-9)


def test_gt_format_lets_a_csv_estimate_meet_a_tum_ground_truth(tmp_path, capsys):
    e = read_tum(need(TUM_EST))
    q = e.poses.quat_wxyz()
    est_csv = tmp_path / "est.csv"
    est_csv.write_text("time,px,py,pz,w,x,y,z\n" + "".join(
        ",".join(repr(float(v)) for v in (t, *c, *qq)) + "\n" for t, c, qq in zip(e.timestamps, e.poses.c, q)))
    spec = "t=time,x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z"
    s, _ = _run(tmp_path, capsys, "--cal-est", str(est_csv), "--cal-gt", str(TUM_GT), "--format", "csv",
                "--gt-format", "tum", "--columns", spec)
    ref, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT))
    assert s["formats"] == {"cal_est": "csv", "cal_gt": "tum"}
    assert s["threshold"] == pytest.approx(ref["threshold"], rel=1e-9)
    # with auto, --columns applies to the file no other format claims
    s2, _ = _run(tmp_path, capsys, "--cal-est", str(est_csv), "--cal-gt", str(TUM_GT), "--columns", spec)
    assert s2["formats"] == {"cal_est": "csv", "cal_gt": "tum"} and s2["threshold"] == s["threshold"]


def test_untimed_files_pair_by_row_and_say_so(tmp_path, capsys):
    from egocp.data import write_kitti

    gt = read_tum(need(TUM_GT))
    rows = "x,y,z,qw,qx,qy,qz\n" + "".join(",".join(repr(float(v)) for v in (*c, *q)) + "\n"
                                           for c, q in zip(gt.poses.c, gt.poses.quat_wxyz()))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(rows)
    b.write_text(rows.split("\n", 1)[0] + "\n" + "".join(rows.split("\n")[1:789][i] + "\n" for i in range(788)))
    spec = "x=x,y=y,z=z,qw=qw,qx=qx,qy=qy,qz=qz"
    rc = main(["calibrate", "--cal-est", str(b), "--cal-gt", str(a), "--columns", spec])
    err = capsys.readouterr().err
    assert rc == 2 and "788 poses but the ground truth has 3000" in err        # never a silent prefix match
    # a KITTI estimate against a timed ground truth: paired by row, with a warning saying so
    write_kitti(tmp_path / "est.kitti", gt)
    s, cap = _run(tmp_path, capsys, "--cal-est", str(tmp_path / "est.kitti"), "--cal-gt", str(TUM_GT))
    assert "by row index" in cap.err and s["threshold"] < 1e-6


def test_aria_graph_uid_option_chooses_a_world_frame(tmp_path, capsys):
    gt = read_tum(need(TUM_GT))
    aria = tmp_path / "closed_loop_trajectory.csv"
    _aria_csv(aria, gt)
    text = aria.read_text().splitlines()
    text = [text[0]] + [line.replace("0f0e", "beef", 1) if i % 2 else line for i, line in enumerate(text[1:])]
    aria.write_text("\n".join(text) + "\n")
    rc = main(["calibrate", "--cal-est", str(TUM_EST), "--cal-gt", str(aria)])
    assert rc == 2 and "--graph-uid" in capsys.readouterr().err
    s, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(aria), "--graph-uid", "0f0e",
                "--max-diff", "0.03")
    assert s["n_cal"] > 0


def test_the_trajectory_panel_shows_the_plane_the_camera_moved_in(tmp_path):
    from egocp.calibrate import CalibrateOptions, calibration_figure, run_calibrate
    from egocp.data import write_kitti
    from egocp.data.trajectories import Trajectory
    from egocp.geometry import Poses

    rng = np.random.default_rng(0)
    n = 300
    c = np.c_[np.cos(np.linspace(0, 6, n)) * 100, rng.normal(0, 0.1, n), np.sin(np.linspace(0, 6, n)) * 100]
    R = np.repeat(np.eye(3)[None], n, axis=0)
    write_kitti(tmp_path / "gt.txt", Trajectory(np.arange(n), Poses(R, c)))
    write_kitti(tmp_path / "est.txt", Trajectory(np.arange(n), Poses(R, c + rng.normal(0, 0.5, (n, 3)))))
    result = run_calibrate(CalibrateOptions(cal_est=tmp_path / "est.txt", cal_gt=tmp_path / "gt.txt"))
    ax = calibration_figure(result).axes[2]
    assert ax.get_xlabel().startswith("x") and ax.get_ylabel().startswith("z")   # a car's ground plane


def test_output_paths_that_cannot_be_files_are_refused_in_one_line(tmp_path, capsys):
    base = ["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT))]
    loop = tmp_path / "loop.json"
    loop.symlink_to(loop.name)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    for extra, code, message in [(["--json", str(loop)], 1, "cannot resolve"),
                                 (["--json", "-"], 2, "standard output is not supported"),
                                 (["--json", str(fifo)], 1, "not a regular file"),
                                 (["--plot", str(tmp_path / "p.xyz")], 2, "must end in an image type"),
                                 (["--seed", "-5"], 2, "--seed: must be a non-negative integer")]:
        rc = main(base + extra)
        err = capsys.readouterr().err
        assert rc == code and message in err and len(err.strip().splitlines()) == 1, (extra, err)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_split_descriptions_and_row_order(tmp_path, capsys):
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)),
                  "--split", "sequence", "--segments", "5")
    assert "3 of them chosen at random calibrate" in cap.out          # 0.5 * 5 = 2.5 rounds up
    # the random split is a function of the pairs in time order, not of the file's row order
    lines = need(TUM_EST).read_text().splitlines()
    body = [ln for ln in lines if ln and not ln.startswith("#")]
    (tmp_path / "rev.txt").write_text("\n".join(body[::-1]) + "\n")
    fwd, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT))
    rev, _ = _run(tmp_path, capsys, "--cal-est", str(tmp_path / "rev.txt"), "--cal-gt", str(TUM_GT))
    assert fwd["threshold"] == rev["threshold"] and fwd["test_coverage"] == rev["test_coverage"]
    # repeated estimate rows are kept and said
    (tmp_path / "dup.txt").write_text("\n".join(body + body[:20]) + "\n")
    _, cap = _run(tmp_path, capsys, "--cal-est", str(tmp_path / "dup.txt"), "--cal-gt", str(TUM_GT))
    assert "20 estimate poses repeat an earlier timestamp" in cap.err


def test_alignment_that_worsens_rotations_and_test_files_in_another_frame_are_said(tmp_path, capsys):
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)),
                  "--align", "se3")
    a = s["alignment"]
    assert a["median_rotation_error_deg_after"] > 1.5 * a["median_rotation_error_deg_before"]
    assert "raised the median rotation error" in cap.err and "median rotation error" in cap.out
    s, cap = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT),
                  "--test-est", str(need(TUM_FR2_EST)), "--test-gt", str(need(TUM_FR2_GT)), "--alpha", "0.025")
    assert "look like another frame than the calibration pairs" in cap.err
    assert "target >= 0.975" in cap.out                                   # not rounded to 0.97


def test_library_and_synth_errors_name_what_the_user_typed(tmp_path, capsys):
    from egocp.geometry import Poses, score

    p = Poses(np.repeat(np.eye(3)[None], 2, axis=0), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="both are 0"):
        score(p, p, w_rot=0, w_trans=0)
    with pytest.raises(ValueError, match="w_rot: must be a number"):
        score(p, p, w_rot="a")
    rc = main(["synth", "--root", str(tmp_path / "s"), "--frames", "5", "--no-render"])
    assert rc == 2 and "--frames: need at least 200" in capsys.readouterr().err
