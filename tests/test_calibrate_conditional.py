"""``egocp calibrate``'s conditional coverage: per quartile of the estimate's causal speed."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.cli import main
from egocp.data import Trajectory, write_tum
from egocp.geometry import Poses
from helpers import REAL, need

QUEST_EST = REAL / "quest2_traj1_estimate.txt"
QUEST_GT = REAL / "quest_traj1_groundtruth.txt"


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def quest(tmp_path_factory):
    """The default run on the Quest 2 pair with --align se3: stdout, stderr, JSON, per-frame rows."""
    est, gt = need(QUEST_EST), need(QUEST_GT)
    folder = tmp_path_factory.mktemp("quest")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--align", "se3",
                   "--json", str(folder / "s.json"), "--per-frame", str(folder / "f.csv")])
    assert rc == 0, err.getvalue()
    return out.getvalue(), err.getvalue(), json.loads((folder / "s.json").read_text()), _rows(folder / "f.csv")


def _synthetic(folder, n=600, untimed=False, seed=0):
    """A ground truth and an estimate whose rotation error grows with the head's speed."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    rate = 0.2 + 2.0 * (np.sin(t / 2.0) > 0.3)                       # slow and fast stretches, rad/s
    rotvec = np.outer(np.cumsum(rate) / 30.0, [0.0, 1.0, 0.0])
    R = Rotation.from_rotvec(rotvec)
    c = np.c_[np.cos(t), np.sin(t), 0.1 * t]
    noise = Rotation.from_rotvec(rng.normal(size=(n, 3)) * (0.002 + 0.01 * rate)[:, None])
    gt, est = Poses(R.as_matrix(), c), Poses((R * noise).as_matrix(), c + rng.normal(scale=0.002, size=(n, 3)))
    if untimed:
        for name, p in (("gt.txt", gt), ("est.txt", est)):
            m = np.concatenate([p.R, p.c[:, :, None]], axis=2).reshape(n, 12)
            np.savetxt(folder / name, m)
    else:
        write_tum(folder / "gt.txt", Trajectory(t, gt))
        write_tum(folder / "est.txt", Trajectory(t, est))
    return folder / "est.txt", folder / "gt.txt"


def test_the_default_run_prints_the_conditional_table_with_intervals(quest):
    out, _, summary, _ = quest
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("test coverage:"))
    head = lines[start + 1]
    assert head.startswith("test coverage by quartile of the estimate's causal angular speed (rad/s")
    assert "quartile edges from the 1778 calibration pairs" in head and "block-bootstrap" in head
    assert f"block {summary['conditional_coverage']['regions']['standard']['interval']['block']} " in head
    table = lines[start + 2:start + 8]
    assert table[0].split()[:2] == ["quartile", "difficulty"] and table[0].split()[-1] == "standard"
    for q, line in zip(("Q1", "Q2", "Q3", "Q4"), table[1:5]):
        assert line.startswith(q) and line.count("[") == 1 and line.endswith("]")
    assert table[5].startswith("all") and f"{summary['test_coverage']:.3f}" in table[5]


def test_the_json_block_has_the_definition_edges_and_four_quartiles_summing_to_n_test(quest):
    _, _, s, _ = quest
    c = s["conditional_coverage"]
    assert c["test_set"] is True and c["edges_from"] == "calibration pairs" and len(c["edges"]) == 3
    assert c["difficulty"]["kind"] == "angular" and c["difficulty"]["window"] == 0.1
    assert c["difficulty"]["window_unit"] == "s" and "seconds" in c["difficulty"]["time"]
    std = c["regions"]["standard"]
    assert len(std["strata"]) == 4 and std["edges"] == c["edges"]
    undefined = 0 if std["undefined"] is None else std["undefined"]["n"]
    assert sum(q["n"] for q in std["strata"]) + undefined == s["n_test"] == 1777
    for q in std["strata"]:
        lo, hi = q["interval"]
        assert lo <= q["coverage"] <= hi and q["coverage"] == pytest.approx(q["n_covered"] / q["n"])
    assert std["coverage"] == pytest.approx(s["test_coverage"])


def test_the_per_frame_csv_has_difficulty_and_quartile_by_the_calibration_edges(quest):
    _, _, s, rows = quest
    assert list(rows[0])[-2:] == ["difficulty", "quartile"]
    edges = s["conditional_coverage"]["edges"]
    for r in rows[:50] + rows[-50:]:                                   # calibration and test rows alike
        d, q = float(r["difficulty"]), int(r["quartile"])
        assert q == int(np.searchsorted(edges, d, side="left")) + 1
    test = [int(r["quartile"]) for r in rows if r["set"] == "test"]
    n = [q["n"] for q in s["conditional_coverage"]["regions"]["standard"]["strata"]]
    assert [test.count(k) for k in (1, 2, 3, 4)] == n
    cal = [int(r["quartile"]) for r in rows if r["set"] == "cal"]
    assert all(abs(cal.count(k) - len(cal) / 4) <= 2 for k in (1, 2, 3, 4))   # quartiles of the calibration pairs


def test_the_fastest_quartile_under_covering_warns_naming_adaptive(quest):
    _, err, s, _ = quest
    q4 = s["conditional_coverage"]["regions"]["standard"]["strata"][3]
    assert q4["interval"][1] < 0.9                                     # the Quest 2 pair under-covers fast turns
    line = next(w for w in s["warnings"] if w.startswith("conditional coverage:"))
    assert "under-covers the fastest frames: see --adaptive" in line and line in err


def test_the_difficulty_comes_from_the_estimate_alone(tmp_path):
    est, gt = _synthetic(tmp_path)
    moved = tmp_path / "gt_moved.txt"                                 # another ground truth, another frame
    g = Trajectory(np.arange(600) / 30.0, Poses(np.eye(3)[None].repeat(600, 0), np.zeros((600, 3))))
    write_tum(moved, g)
    runs = {}
    for name, extra in (("plain", []), ("se3", ["--align", "se3"]), ("other_gt", ["--cal-gt", str(moved)])):
        gt_args = [] if name == "other_gt" else ["--cal-gt", str(gt)]
        rc = main(["calibrate", "--cal-est", str(est), *gt_args, *extra, "--per-frame", str(tmp_path / f"{name}.csv")])
        assert rc == 0
        runs[name] = [r["difficulty"] for r in _rows(tmp_path / f"{name}.csv")]
    assert runs["plain"] == runs["se3"] == runs["other_gt"]


def test_a_window_of_zero_is_refused_in_one_line_naming_the_flag(tmp_path, capsys):
    est, gt = _synthetic(tmp_path, n=60)
    for bad in ("0", "-0.5", "nan"):
        rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--difficulty-window", bad,
                   "--json", str(tmp_path / "s.json")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and "--difficulty-window: must be a number of seconds > 0" in err
        assert not (tmp_path / "s.json").exists()
    from egocp.calibrate import CalibrateOptions

    with pytest.raises(ValueError, match="^difficulty_window: "):
        CalibrateOptions(cal_est=est, cal_gt=gt, difficulty_window=0)
    with pytest.raises(ValueError, match="^difficulty: expected one of angular, linear"):
        CalibrateOptions(cal_est=est, cal_gt=gt, difficulty="speed")


def test_an_untimed_kitti_file_gets_per_frame_units(tmp_path, capsys):
    est, gt = _synthetic(tmp_path, untimed=True)
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--difficulty", "linear",
               "--json", str(tmp_path / "s.json")])
    assert rc == 0
    out = capsys.readouterr().out
    d = json.loads((tmp_path / "s.json").read_text())["conditional_coverage"]["difficulty"]
    assert d["unit"] == "m/frame" and d["window_unit"] == "frames" and "row index" in d["time"]
    assert "causal linear speed (m/frame" in out and "from the previous frame" in out and "row index" in out
    assert "difficulty (m/frame)" in out


def test_split_none_says_there_is_no_test_set_and_still_writes_the_columns(tmp_path):
    est, gt = _synthetic(tmp_path)
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--split", "none",
               "--json", str(tmp_path / "s.json"), "--per-frame", str(tmp_path / "f.csv")])
    assert rc == 0
    c = json.loads((tmp_path / "s.json").read_text())["conditional_coverage"]
    assert c["test_set"] is False and c["regions"] == {} and "no test set" in c["note"] and len(c["edges"]) == 3
    quartiles = [int(r["quartile"]) for r in _rows(tmp_path / "f.csv")]
    assert quartiles.count(0) == 1 and set(quartiles) == {0, 1, 2, 3, 4}   # the first frame has no earlier pose


def test_the_cli_spells_the_library_choices_and_default():
    from egocp.cli import calibrate as cli
    from egocp.difficulty.causal import DEFAULT_WINDOW_S, DIFFICULTY_KINDS

    assert cli.DIFFICULTY_KINDS == DIFFICULTY_KINDS and cli.DEFAULT_WINDOW_S == DEFAULT_WINDOW_S
    from egocp.calibrate import CalibrateOptions

    o = CalibrateOptions(cal_est="e.txt", cal_gt="g.txt")
    assert (o.difficulty, o.difficulty_window) == ("angular", DEFAULT_WINDOW_S)
    from egocp.forecast.options import ForecastOptions

    assert ForecastOptions(traj="t.txt", horizon=1).difficulty_window == DEFAULT_WINDOW_S == 0.1


def test_one_file_holding_both_is_timed_by_row(tmp_path):
    est, gt = _synthetic(tmp_path, n=200)
    e, g = (np.loadtxt(p) for p in (est, gt))
    header = "t,x,y,z,qx,qy,qz,qw,gx,gy,gz,gqx,gqy,gqz,gqw"
    np.savetxt(tmp_path / "both.csv", np.c_[e, g[:, 1:]], delimiter=",", header=header, comments="")
    rc = main(["calibrate", "--cal-est", str(tmp_path / "both.csv"), "--format", "csv",
               "--columns", "t=t,x=x,y=y,z=z,qx=qx,qy=qy,qz=qz,qw=qw",
               "--gt-columns", "x=gx,y=gy,z=gz,qx=gqx,qy=gqy,qz=gqz,qw=gqw", "--json", str(tmp_path / "s.json")])
    assert rc == 0
    d = json.loads((tmp_path / "s.json").read_text())["conditional_coverage"]["difficulty"]
    assert d["unit"] == "rad/frame" and "row index" in d["time"]


def test_the_readme_quotes_what_the_quest_run_prints(quest):
    out, _, _, _ = quest
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("test coverage:"))
    for line in lines[start:start + 8]:
        assert line in readme, line


def test_separate_test_files_get_their_own_estimate_s_difficulty_and_mixed_clocks_are_said(tmp_path):
    timed = tmp_path / "timed"
    untimed = tmp_path / "untimed"
    timed.mkdir()
    untimed.mkdir()
    est, gt = _synthetic(timed)
    test_est, test_gt = _synthetic(untimed, untimed=True, seed=1)
    cal_only = ["calibrate", "--cal-est", str(est), "--cal-gt", str(gt)]
    rc = main([*cal_only, "--test-est", str(est), "--test-gt", str(gt), "--json", str(tmp_path / "same.json")])
    assert rc == 0
    same = json.loads((tmp_path / "same.json").read_text())["conditional_coverage"]
    assert sum(q["n"] for q in same["regions"]["standard"]["strata"]) + same["n_test_undefined"] == 600
    rc = main([*cal_only, "--test-est", str(test_est), "--test-gt", str(test_gt), "--json", str(tmp_path / "mix.json")])
    assert rc == 0
    s = json.loads((tmp_path / "mix.json").read_text())
    assert s["conditional_coverage"]["regions"] == {} and "different units" in s["conditional_coverage"]["note"]
    assert any(w.startswith("conditional coverage: the calibration estimate is timed by seconds") for w in s["warnings"])
