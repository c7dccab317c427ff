"""The command line: ``egocp calibrate`` on real and written trajectories, errors, script."""

from __future__ import annotations

import json
import math
import os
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
    # --split none: every pair calibrates (the behaviour before splits existed)
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--split", "none", "--json", str(out_json)])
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
    assert summary["split"]["method"] == "none"
    assert "split: none" in out
    assert "metres of centre error" in out and "scene units" not in out


def test_calibrate_threshold_is_the_conformal_quantile_of_the_paired_scores(tmp_path):
    from egocp.pairing import paired_scores

    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    scores = paired_scores(est, gt, "geodesic").scores
    out_json = tmp_path / "s.json"
    assert main(["calibrate", "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT), "--split", "none",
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
    import shutil

    root = tmp_path / "syn"
    assert main(["synth", "--root", str(root), "--participants", "P02", "--frames", "400", "--no-render"]) == 0
    files = sorted(root.glob("P02_*.json"))
    assert len(files) >= 3
    capsys.readouterr()
    # the same file as estimate and ground truth is refused: every score would be 0
    code = main(["calibrate", "--format", "epic", "--cal-est", str(files[0]), "--cal-gt", str(files[0])])
    err = capsys.readouterr().err
    assert code == 2 and "--cal-est and --cal-gt" in err and "its own ground truth" in err
    # copies of the ground truth as the estimates: zero threshold, everything covered, and a warning
    est0, est1 = tmp_path / "est0.json", tmp_path / "est1.json"
    shutil.copy(files[0], est0)
    shutil.copy(files[1], est1)
    out = tmp_path / "region.json"
    code = main(["calibrate", "--format", "epic", "--cal-est", str(est0), "--cal-gt", str(files[0]),
                 "--test-est", str(est1), "--test-gt", str(files[1]), "--json", str(out)])
    assert code == 0
    summary = json.loads(out.read_text())
    assert summary["threshold"] == 0.0 and summary["test_coverage"] == 1.0
    assert summary["n_cal_unmatched"] == 0
    cap = capsys.readouterr()
    assert "test coverage: 1.0000" in cap.out
    assert [w for w in summary["warnings"] if "every calibration score is 0" in w]
    assert "every calibration score is 0" in cap.err and "every test score is 0" in cap.err


# --- splits of one pair of files ----------------------------------------------------------


def _real_args(*extra):
    return ["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), *extra]


def _run_json(tmp_path, *extra, name="out.json"):
    out_json = tmp_path / name
    rc = main(_real_args(*extra, "--json", str(out_json)))
    assert rc == 0
    return json.loads(out_json.read_text())


def _per_frame(tmp_path, *extra):
    import pandas as pd

    csv = tmp_path / "frames.csv"
    summary = _run_json(tmp_path, *extra, "--per-frame", str(csv))
    return summary, pd.read_csv(csv)


def test_default_split_is_random_seeded_and_reproducible(tmp_path, capsys):
    a = _run_json(tmp_path, name="a.json")
    out = capsys.readouterr().out
    assert "split: random" in out and "test coverage" in out
    assert a["split"]["method"] == "random" and a["split"]["seed"] == 0 and a["split"]["cal_fraction"] == 0.5
    assert a["n_cal"] == 393 and a["n_test"] == 393 and a["n_pairs"] == 786 and a["n_unmatched"] == 2
    b = _run_json(tmp_path, "--split", "random", "--seed", "0", name="b.json")
    assert (a["threshold"], a["test_coverage"]) == (b["threshold"], b["test_coverage"])
    c = _run_json(tmp_path, "--seed", "1", name="c.json")
    assert c["threshold"] != a["threshold"]
    assert 0.85 <= a["test_coverage"] <= 0.95


def test_random_splits_of_fr1_xyz_cover_near_the_target_on_average():
    from egocp.calibrate import CalibrateOptions, run_calibrate

    cov = [run_calibrate(CalibrateOptions(cal_est=need(TUM_EST), cal_gt=need(TUM_GT), seed=seed)).test_coverage
           for seed in range(20)]
    # 1000 resplits average 0.902 (exact expectation 355/394 = 0.901); sd of one split ~0.022
    assert 0.885 <= float(np.mean(cov)) <= 0.92


def test_time_split_calibrates_on_the_first_half_and_under_covers_on_fr1_xyz(tmp_path, capsys):
    summary, frames = _per_frame(tmp_path, "--split", "time")
    assert "split: time" in capsys.readouterr().out
    assert summary["split"]["method"] == "time" and "seed" not in summary["split"]
    assert summary["n_cal"] == 393 and summary["n_test"] == 393
    cal, test = frames[frames["set"] == "cal"], frames[frames["set"] == "test"]
    assert cal["timestamp"].max() < test["timestamp"].min()
    # the error distribution drifts: the first half is not exchangeable with the second
    assert summary["test_coverage"] == pytest.approx(0.865, abs=1e-3)


def test_sequence_split_assigns_whole_contiguous_blocks(tmp_path):
    summary, frames = _per_frame(tmp_path, "--split", "sequence", "--segments", "8", "--seed", "3")
    assert summary["split"] == {"method": "sequence", "cal_fraction": 0.5, "seed": 3, "segments": 8,
                                "description": summary["split"]["description"]}
    assert summary["n_cal"] + summary["n_test"] == 786
    in_time = frames.sort_values("timestamp", kind="stable")["set"].to_numpy()
    changes = int(np.sum(in_time[1:] != in_time[:-1]))
    assert 1 <= changes <= 7  # 8 blocks: at most 7 boundaries between calibration and test
    blocks = np.array_split(np.arange(786), 8)
    for b in blocks:
        assert len(set(in_time[b])) == 1
    assert 392 <= summary["n_cal"] <= 394  # 4 of the 8 blocks (of 98 or 99 pairs)
    again = _run_json(tmp_path, "--split", "sequence", "--segments", "8", "--seed", "3", name="again.json")
    assert again["threshold"] == summary["threshold"]


def test_separate_test_files_refuse_a_split_option(tmp_path, capsys):
    est, gt = str(need(TUM_EST)), str(need(TUM_GT))
    for extra in (["--split", "random"], ["--cal-fraction", "0.3"], ["--seed", "2"]):
        rc = main(["calibrate", "--cal-est", est, "--cal-gt", gt, "--test-est", est, "--test-gt", gt, *extra])
        assert rc == 2
        err = capsys.readouterr().err
        assert extra[0] in err and "--test-est" in err and len(err.strip().splitlines()) == 1


# --- outputs ------------------------------------------------------------------------------


def test_per_frame_csv_has_a_row_per_pair_and_agrees_with_the_json(tmp_path):
    summary, frames = _per_frame(tmp_path)
    from egocp.calibrate import PER_FRAME_COLUMNS

    assert tuple(frames.columns) == PER_FRAME_COLUMNS
    assert len(frames) == summary["n_pairs"] == 786
    cal, test = frames[frames["set"] == "cal"], frames[frames["set"] == "test"]
    assert len(cal) == summary["n_cal"] and len(test) == summary["n_test"]
    assert test["covered"].mean() == pytest.approx(summary["test_coverage"], abs=1e-12)
    assert cal["covered"].mean() == pytest.approx(summary["cal_coverage"], abs=1e-12)
    assert np.all(frames["radius"] == summary["threshold"])
    assert np.array_equal(frames["covered"] == 1, frames["score"] <= frames["radius"])
    # default weights: score^2 = theta^2 + |c - c_hat|^2
    recon = np.hypot(np.radians(frames["rotation_error_deg"]), frames["centre_error"])
    assert np.allclose(frames["score"], recon, rtol=1e-9)


def test_json_has_units_split_alignment_and_bounds(tmp_path):
    s = _run_json(tmp_path)
    assert s["units"]["translation"] == "metres (TUM)" and s["units"]["rotation"] == "deg"
    assert s["units"]["score"].startswith("score units: sqrt(w_rot*rad^2 + w_trans*metres^2)")
    assert s["alignment"] == {"method": "none"}
    assert (s["score"], s["w_rot"], s["w_trans"]) == ("geodesic", 1.0, 1.0)
    assert s["threshold_infinite"] is False
    assert s["region_rotation_deg"] == pytest.approx(math.degrees(s["threshold"]))
    assert s["region_translation"] == pytest.approx(s["threshold"])


def _tiny_tum(tmp_path, n=5):
    gt = read_tum(need(TUM_GT))[:n]
    est_p, gt_p = tmp_path / "tiny_est.txt", tmp_path / "tiny_gt.txt"
    rng = np.random.default_rng(0)
    est = Poses(gt.poses.R, gt.poses.c + rng.normal(scale=0.01, size=(n, 3)))
    write_tum(gt_p, gt)
    write_tum(est_p, Trajectory(gt.timestamps, est))
    return est_p, gt_p


@pytest.mark.parametrize("split", ["none", "random"])
def test_too_small_a_calibration_set_gives_a_null_threshold_and_a_warning(tmp_path, capsys, split):
    est_p, gt_p = _tiny_tum(tmp_path)
    out_json = tmp_path / "tiny.json"
    rc = main(["calibrate", "--cal-est", str(est_p), "--cal-gt", str(gt_p), "--split", split,
               "--json", str(out_json), "--per-frame", str(tmp_path / "f.csv"), "--plot", str(tmp_path / "f.png")])
    assert rc == 0
    captured = capsys.readouterr()
    assert "warning" in captured.err and "too few" in captured.err and "alpha = 0.1" in captured.err
    assert "threshold (geodesic, alpha=0.1): inf" in captured.out
    text = out_json.read_text()
    assert "Infinity" not in text and "NaN" not in text

    def refuse(const):
        raise AssertionError(f"non-JSON constant {const}")

    s = json.loads(text, parse_constant=refuse)
    assert s["threshold"] is None and s["threshold_infinite"] is True
    assert s["region_translation"] is None and s["region_translation_infinite"] is True
    assert s["region_rotation_deg"] == 180.0
    assert s["n_cal_min"] == 9 and s["warnings"]
    if split == "random":
        assert s["test_coverage"] == 1.0


def test_plot_writes_a_png_atomically(tmp_path):
    png = tmp_path / "figs" / "region.png"
    _run_json(tmp_path, "--plot", str(png))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in png.parent.iterdir()) == ["region.png"]  # no temporary left behind


def test_an_output_onto_an_input_file_is_refused_and_the_input_kept(tmp_path, capsys):
    est_p, gt_p = _tiny_tum(tmp_path, n=40)
    before, before_est = gt_p.read_bytes(), est_p.read_bytes()
    spelled = tmp_path / "sub" / ".." / gt_p.name  # another spelling of the same file
    (tmp_path / "sub").mkdir()
    link = tmp_path / "link.txt"
    link.symlink_to(est_p)
    for opt, target, victim in (("--json", gt_p, "--cal-gt"), ("--per-frame", spelled, "--cal-gt"),
                                ("--plot", link, "--cal-est")):
        rc = main(["calibrate", "--cal-est", str(est_p), "--cal-gt", str(gt_p), opt, str(target)])
        assert rc == 2
        err = capsys.readouterr().err
        assert opt in err and victim in err and str(target) in err
        assert len(err.strip().splitlines()) == 1
    assert gt_p.read_bytes() == before and est_p.read_bytes() == before_est
    assert link.is_symlink()


def test_two_outputs_on_one_path_are_refused(tmp_path, capsys):
    est_p, gt_p = _tiny_tum(tmp_path, n=40)
    out = tmp_path / "same.out"
    rc = main(["calibrate", "--cal-est", str(est_p), "--cal-gt", str(gt_p), "--json", str(out),
               "--per-frame", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--json" in err and "--per-frame" in err
    assert not out.exists()


def test_scene_units_for_epic_files_metres_for_kitti(tmp_path, capsys):
    est_path, gt_path, _ = _kitti_pair(tmp_path)
    out_json = tmp_path / "k.json"
    assert main(["calibrate", "--format", "kitti", "--cal-est", str(est_path), "--cal-gt", str(gt_path),
                 "--json", str(out_json)]) == 0
    assert "metres of centre error" in capsys.readouterr().out
    assert json.loads(out_json.read_text())["units"]["translation"] == "metres (KITTI)"


# --- OS errors: exit 1, one line naming the path ------------------------------------------


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_json_to_a_folder_exits_1_with_one_line(tmp_path, capsys):
    folder = tmp_path / "a_folder"
    folder.mkdir()
    assert main(_real_args("--json", str(folder))) == 1
    line = _one_line_error(capsys, "--json", str(folder))
    assert line.startswith("egocp calibrate: error:")


def test_an_output_below_a_file_exits_1(tmp_path, capsys):
    afile = tmp_path / "plain.txt"
    afile.write_text("x")
    target = afile / "out.csv"
    assert main(_real_args("--per-frame", str(target))) == 1
    _one_line_error(capsys, "--per-frame", str(target))


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_folder_exits_1(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        assert main(_real_args("--json", str(folder / "s.json"))) == 1
        _one_line_error(capsys, "--json", str(folder))
    finally:
        folder.chmod(0o700)


def test_a_write_failure_exits_1_naming_the_option_and_path(tmp_path, capsys, monkeypatch):
    import egocp._io as io

    def fail(self, path, write, suffix=".tmp"):
        raise PermissionError(13, "Permission denied", str(Path(path).parent / ".tmp123"))

    monkeypatch.setattr(io.OutputSet, "add", fail)
    target = tmp_path / "s.json"
    assert main(_real_args("--json", str(target))) == 1
    _one_line_error(capsys, "--json", str(target), "Permission denied")


def test_synth_root_an_existing_file_exits_1(tmp_path, capsys):
    afile = tmp_path / "root_is_a_file"
    afile.write_text("keep me")
    assert main(["synth", "--root", str(afile), "--frames", "200", "--no-render"]) == 1
    _one_line_error(capsys, "egocp synth: error:", str(afile))
    assert afile.read_text() == "keep me"


# --- argument validation -----------------------------------------------------------------


@pytest.mark.parametrize("extra, needle", [
    (["--max-diff", "-0.1"], "--max-diff"),
    (["--max-diff", "nan"], "--max-diff"),
    (["--w-rot", "-1"], "--w-rot"),
    (["--w-trans", "nan"], "--w-trans"),
    (["--w-rot", "inf"], "--w-rot"),
    (["--w-rot", "0", "--w-trans", "0"], "--w-rot and --w-trans"),
    (["--alpha", "0"], "--alpha"),
    (["--alpha", "1"], "--alpha"),
    (["--alpha", "1.5"], "--alpha"),
    (["--alpha", "nan"], "--alpha"),
    (["--cal-fraction", "0"], "--cal-fraction"),
    (["--cal-fraction", "1"], "--cal-fraction"),
    (["--cal-fraction", "0.0001"], "--cal-fraction"),   # 0 of 786 pairs would calibrate
    (["--cal-fraction", "0.9999"], "--cal-fraction"),   # 0 test pairs
    (["--split", "none", "--cal-fraction", "0.5"], "--cal-fraction"),
    (["--split", "time", "--seed", "1"], "--seed"),
    (["--segments", "4"], "--segments"),
    (["--split", "sequence", "--segments", "1"], "--segments"),
    (["--split", "sequence", "--segments", "5000"], "--segments"),
    (["--split", "sequence", "--segments", "2", "--cal-fraction", "0.1"], "--cal-fraction"),
])
def test_bad_option_values_are_refused_naming_the_option(capsys, extra, needle):
    assert main(_real_args(*extra)) == 2
    line = _one_line_error(capsys, needle)
    assert line.startswith("egocp calibrate: error:")


# --- help ---------------------------------------------------------------------------------


def _all_parsers():
    from egocp.cli import _parsers, build_parser

    return list(_parsers(build_parser()))


def test_top_level_help_lists_every_command_in_plain_text(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "``" not in out and ":mod:" not in out
    for cmd in ("calibrate", "synth", "weights", "reproduce"):
        assert re.search(rf"^\s+{cmd}\s+\S", out, re.M), f"{cmd} has no one-line description:\n{out}"


@pytest.mark.parametrize("argv", [["calibrate"], ["synth"], ["weights"], ["weights", "install"],
                                  ["weights", "status"], ["reproduce"]])
def test_every_subcommand_help_exits_0(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: egocp {' '.join(argv)}")


def test_every_option_has_help_text_showing_its_default():
    import argparse

    for parser in _all_parsers():
        text = "".join(parser.format_help().split())
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction, argparse._VersionAction)):
                continue
            name = action.option_strings[-1] if action.option_strings else action.dest
            assert action.help, f"{parser.prog} {name}: no help text"
            shown = parser._get_formatter()._expand_help(action)
            assert "".join(shown.split()) in text, f"{parser.prog} {name}: its help is not printed"
            if not action.option_strings or isinstance(action.default, bool):
                continue  # positionals and on/off flags
            if action.default is not None:
                assert f"default: {action.default}" in shown, f"{parser.prog} {name}: {shown}"
            elif not action.required and not parser.prog.startswith("egocp weights"):
                # no default value: the text says what happens without it (weights' own parser aside)
                assert "default" in shown, f"{parser.prog} {name}: {shown}"


def test_the_option_choices_spelled_out_for_help_are_the_librarys():
    # egocp.cli.calibrate lists them so that --help imports nothing; they must not drift
    from egocp.calibrate import ALIGN_METHODS, FORMATS, SPLITS
    from egocp.cli import calibrate as cli_calibrate

    assert tuple(cli_calibrate.FORMATS) == tuple(FORMATS)
    assert tuple(cli_calibrate.ALIGN_METHODS) == tuple(ALIGN_METHODS)
    assert tuple(cli_calibrate.SPLITS) == tuple(SPLITS)


def test_reproduce_outside_a_checkout_says_what_it_needs_in_one_line(tmp_path, capsys):
    assert main(["reproduce", "--project", str(tmp_path), "--profile", "quick"]) == 2
    line = _one_line_error(capsys, "egocp reproduce: error: --project", str(tmp_path), "notebooks/01_gap.ipynb")
    assert "checkout of the egocp repository" in line
