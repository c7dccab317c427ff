"""The real-motion arm on small synthetic trajectories: the guard rule, calibration-only edges,
note rows for parts too short, and the --real-data folder's manifest refused in one line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from egocp.conformal import SplitCP
from egocp.conformal.strata import calibration_edges
from egocp.data.trajectories import Trajectory
from egocp.geometry import Poses, so3_exp
from egocp.study.protocol import guard_after
from egocp.study.real_motion import COLUMNS, METHODS, QUARTILES, evaluate_task, real_motion_rows, real_motion_table
from egocp.study.real_motion_inputs import find_sequences, load_sequence, read_manifest
from egocp.study.real_motion_tasks import forecast_parts, forecast_task, tracking_task


def _trajectory(n: int, fps: float = 30.0, seed: int = 0) -> Trajectory:
    """A head-like random walk: smooth angular and linear velocities (rad, m)."""
    rng = np.random.default_rng(seed)
    w = np.cumsum(rng.normal(0, 0.02, size=(n, 3)), axis=0) * 0.2
    R = np.empty((n, 3, 3))
    R[0] = np.eye(3)
    steps = so3_exp(w / fps)
    for i in range(1, n):
        R[i] = R[i - 1] @ steps[i]
    c = np.cumsum(np.cumsum(rng.normal(0, 0.002, size=(n, 3)), axis=0), axis=0) * 0.01
    return Trajectory(np.arange(n) / fps, Poses(R, c, validate=False))


@pytest.fixture(scope="module")
def task():
    return forecast_task("synthetic", _trajectory(600), 10, 30.0)


def test_no_forecast_reads_frames_of_two_parts(task):
    b1, b2 = task.info["boundary_frames"]
    parts = [task.fit, task.cal, task.test]
    spans = [(1, b1), (b1, b2), (b2, task.info["frames"] + 1)]
    for pos, (start, end) in zip(parts, spans):
        first, last = task.frames[pos, 0], task.frames[pos, 1]
        assert len(pos) > 0 and (first >= start).all() and (last < end).all()   # a - 1 .. a + k inside the part
    for b in (b1, b2):                            # every row of a part: all of its frames on one side of a boundary
        rows = np.concatenate(parts)
        assert not ((task.frames[rows, 0] < b) & (task.frames[rows, 1] >= b)).any()
    anchors = task.frames[:, 0] + 1
    for before, after in ((task.fit, task.cal), (task.cal, task.test)):
        assert not guard_after(anchors[after], anchors[before].max(), task.k).any()
    assert len(np.intersect1d(task.fit, task.cal)) == len(np.intersect1d(task.cal, task.test)) == 0
    # a forecast that would straddle the boundary is in no part
    fit, cal, test, (c1, _) = forecast_parts(np.array([149, 151, 160]), 10, 1, 600)
    assert c1 == 151 and list(fit) == [] and list(cal) == [2]   # 149 + 10 >= 151; 151 - 1 < 151; 160 ok


def test_the_displacement_mondrian_is_edged_on_the_calibration_part_only(task):
    rows = evaluate_task(task, n_resamples=20, methods=("mondrian-displacement",))
    d, s = task.displacement, task.scores
    edges = calibration_edges(d[task.cal], 4)
    cal_b = 1 + (d[task.cal][:, None] > edges).sum(axis=1)
    test_b = 1 + (d[task.test][:, None] > edges).sum(axis=1)
    cp = SplitCP(0.1).calibrate(s[task.cal], bins=cal_b)
    expected = cp.covers(s[task.test], bins=test_b).mean()
    got = {r["quartile"]: r for r in rows}
    assert got["all"]["coverage"] == pytest.approx(expected)
    assert [got[q]["n_test"] for q in "1234"] == [int((test_b == q).sum()) for q in range(1, 5)]
    # the fit and test parts' displacements move nothing the calibration part edged: the same
    # quartile counts on calibration, the same thresholds
    d2 = d.copy()
    d2[task.fit] *= 50.0
    d2[task.test] = d2[task.test][::-1]
    rows2 = evaluate_task(replace(task, displacement=d2), n_resamples=20, methods=("mondrian-displacement",))
    assert [r["n_cal"] for r in rows2] == [r["n_cal"] for r in rows]
    assert [r["radius_m"] for r in rows2][-1] == pytest.approx(
        float(np.mean(cp.threshold(bins=test_b[::-1]))))


def test_a_part_too_short_for_a_method_gives_note_rows_not_silence():
    short = forecast_task("short", _trajectory(120, seed=3), 10, 30.0)
    rows = evaluate_task(short, n_resamples=20)
    assert len(rows) == len(METHODS) * len(QUARTILES)
    by = {(r["method"], r["quartile"]): r for r in rows}
    n_cal = len(short.cal)
    assert 9 <= n_cal < 36
    for m in ("calibrate-mondrian", "mondrian-displacement"):
        r = by[(m, "all")]
        assert math.isnan(r["coverage"]) and f"calibration part has {n_cal} rows; {m} needs at least 36" in r["note"]
    assert "fit part has" in by[("calibrate-model", "all")]["note"]           # fewer than 30 fit rows
    assert math.isfinite(by[("std-cp", "all")]["coverage"]) and by[("std-cp", "all")]["note"] == ""
    table = real_motion_table(rows)
    assert list(table.columns) == COLUMNS and len(table) == len(rows)


def _write_tum(path, traj: Trajectory, scale: float = 1.0) -> None:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(traj.poses.R).as_quat()             # x y z w
    with open(path, "w") as f:
        for t, c, qq in zip(traj.timestamps, traj.poses.c * scale, q):
            f.write(f"{t:.6f} {c[0]:.9f} {c[1]:.9f} {c[2]:.9f} {qq[0]:.9f} {qq[1]:.9f} {qq[2]:.9f} {qq[3]:.9f}\n")


def test_a_user_folder_gives_forecasting_and_tracking_rows_with_its_manifest_units(tmp_path):
    gt = _trajectory(400, seed=1)
    _write_tum(tmp_path / "walk_groundtruth.txt", gt, scale=1000.0)        # millimetres
    noisy = Trajectory(gt.timestamps + 0.001, Poses(gt.poses.R, gt.poses.c + 0.003, validate=False))
    _write_tum(tmp_path / "walk_estimate.txt", noisy, scale=1000.0)
    (tmp_path / "manifest.csv").write_text("name,length_unit,kind\nwalk,mm,head\n")
    (seq,) = find_sequences(tmp_path)
    assert (seq.name, seq.kind, seq.length_unit, seq.estimate.name) == ("walk", "head", "mm", "walk_estimate.txt")
    g, e = load_sequence(seq)
    assert np.allclose(g.poses.c, gt.poses.c, atol=1e-6)                   # read back in metres
    rows, facts = real_motion_rows(tmp_path, horizons=(10,), n_resamples=20, methods=("std-cp",))
    assert {(r["task"], r["k"]) for r in rows} == {("forecast", 10), ("tracking", 0)}
    assert facts["walk"]["tasks"]["tracking"]["alignment"]["fitted_on"].endswith("calibration pairs")
    tr = tracking_task("walk", g, e)
    assert tr.info["alignment"]["rms_centre_error_after"] < 1e-3 < tr.info["alignment"]["rms_centre_error_before"]


@pytest.mark.parametrize("name, text, message", [
    ("manifest.json", '[{"name": "walk", "fps": "fast"}]', "manifest.json: entry 1 (walk): fps"),
    ("manifest.json", '[{"name": "walk", "format": "kitti"}]', "manifest.json: entry 1 (walk): fps: required"),
    ("manifest.json", '{"walk": {"length_unit": "feet"}}', "manifest.json: entry 1 (walk): length_unit"),
    ("manifest.json", '[{"name": "walk", "rate": 30}]', "manifest.json: entry 1: unknown field 'rate'"),
    ("manifest.json", "[{", "manifest.json: not valid JSON"),
    ("manifest.csv", "fps\n30\n", "manifest.csv: expected a header line naming at least the column 'name'"),
    ("manifest.csv", "name,fps\nrun,30\n", "manifest.csv: sequence 'run': no ground-truth file"),
])
def test_a_bad_manifest_is_refused_in_one_line_naming_the_file(tmp_path, name, text, message):
    _write_tum(tmp_path / "walk_groundtruth.txt", _trajectory(50))
    (tmp_path / name).write_text(text)
    with pytest.raises(ValueError) as err:
        find_sequences(tmp_path)
    assert message in str(err.value) and "\n" not in str(err.value)
    from egocp.study.run.options import check_options

    with pytest.raises(ValueError, match=r"^--real-data .*" + name.replace(".", r"\.")):
        check_options(real_data=str(tmp_path), connect=False)


def test_the_manifest_reader_accepts_both_layouts(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"car": {"format": "kitti", "fps": 10}}))
    assert read_manifest(tmp_path) == {"car": {"name": "car", "format": "kitti", "fps": 10.0, "length_unit": "m"}}


def test_the_page_states_the_table_numbers_and_a_note_for_a_short_part(task, tmp_path):
    from egocp.study.pages.real_motion import real_motion_facts, real_motion_section
    from egocp.study.report.files import write_csv

    short = forecast_task("short", _trajectory(120, seed=3), 10, 30.0)
    table = real_motion_table(evaluate_task(task, n_resamples=20) + evaluate_task(short, n_resamples=20))
    write_csv(table, tmp_path / "real_motion_coverage.csv")
    text = real_motion_section(tmp_path)
    std = table[(table.sequence == "synthetic") & (table.method == "std-cp") & (table.quartile == "all")].iloc[0]
    assert f"standard CP {std.coverage:.2f} [{std.lo:.2f}, {std.hi:.2f}] overall" in text
    assert "Mondrian (displacement): calibration part has" in text
    facts = {(f["sequence"], f["method"]): f for f in real_motion_facts(table)}
    assert facts[("synthetic", "std-cp")]["overall"] == pytest.approx(std.coverage)
