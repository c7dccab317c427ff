"""``egocp calibrate --groups COLUMN --split group``: whole groups of a CSV column held out, the
refusals of a group column that cannot split, and the block-split check of random splits."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from egocp.calibrate import CalibrateOptions, run_calibrate
from egocp.calibrate.exchangeability import exchangeability_warning
from egocp.calibrate.splits import cal_blocks
from egocp.cli import main
from egocp.data import associate, read_tum

from helpers import TUM_EST, TUM_GT, need

EST_COLS = "t=time,x=est_t1,y=est_t2,z=est_t3,qw=est_q1,qx=est_q2,qy=est_q3,qz=est_q4"
GT_COLS = "t=time,x=t1,y=t2,z=t3,qw=q1,qx=q2,qy=q3,qz=q4"
HEADER = "time,seq,t1,t2,t3,q1,q2,q3,q4,est_t1,est_t2,est_t3,est_q1,est_q2,est_q3,est_q4"


def _write(path: Path, t, seq, gt_c, gt_q, est_c, est_q) -> Path:
    rows = [",".join([repr(float(t[k])), str(seq[k]), *(repr(float(v)) for v in (*gt_c[k], *gt_q[k], *est_c[k],
                                                                                   *est_q[k]))])
            for k in range(len(t))]
    path.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def tum_groups_csv(tmp_path_factory) -> tuple[Path, int]:
    """A 7-Scenes style results file from the fr1/xyz pairs: ground truth and estimate on each
    row, and a ``seq`` column cutting the pairs into 5 contiguous stretches (names as text)."""
    from egocp.geometry import matrix_to_quat_wxyz

    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    ia, ib = associate(est.timestamps, gt.timestamps, 0.02, one_to_one=True)
    stretches = [len(b) for b in np.array_split(np.arange(len(ia)), 5)]
    seq = np.repeat([f"seq-{k:02d}" for k in range(1, 6)], stretches)
    path = _write(tmp_path_factory.mktemp("groups") / "results.csv", est.timestamps[ia], seq, gt.poses.c[ib],
                  matrix_to_quat_wxyz(gt.poses.R[ib]), est.poses.c[ia], matrix_to_quat_wxyz(est.poses.R[ia]))
    return path, len(ia)


def _calibrate(tmp_path, capsys, *args):
    out, frames = tmp_path / "s.json", tmp_path / "f.csv"
    rc = main(["calibrate", *args, "--json", str(out), "--per-frame", str(frames)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    with open(frames, newline="") as fh:
        return json.loads(out.read_text()), list(csv.DictReader(fh)), cap.out


def _fails(capsys, *args) -> str:
    rc = main(["calibrate", *args])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_group_split_holds_out_whole_groups(tum_groups_csv, tmp_path, capsys):
    path, n = tum_groups_csv
    summary, rows, out = _calibrate(tmp_path, capsys, "--cal-est", str(path), "--format", "csv", "--columns",
                                    EST_COLS, "--gt-columns", GT_COLS, "--groups", "seq", "--split", "group",
                                    "--seed", "3")
    split = summary["split"]
    assert split["method"] == "group" and split["group_column"] == "seq" and split["seed"] == 3
    names = [g["name"] for g in split["groups"]]
    assert names == [f"seq-{k:02d}" for k in range(1, 6)]
    assert len(split["cal_groups"]) == cal_blocks(0.5, 5) == 3           # 2.5 rounded half up
    assert sum(g["n_pairs"] for g in split["groups"]) == n == summary["n_pairs"]
    assert summary["n_cal"] == sum(g["n_pairs"] for g in split["groups"] if g["set"] == "cal")
    # every group whole: all its rows in the set the JSON names
    sets = {}
    for r in rows:
        sets.setdefault(r["group"], set()).add(r["set"])
    assert sets == {g["name"]: {g["set"]} for g in split["groups"]}
    assert {g["name"] for g in split["groups"] if g["set"] == "cal"} == set(split["cal_groups"])
    assert "block_split_coverage" not in summary                 # only a random split is checked
    assert "group (whole groups of column 'seq': 3 of 5" in out
    # --groups alone means the group split; another seed chooses other groups
    other, _, _ = _calibrate(tmp_path, capsys, "--cal-est", str(path), "--format", "csv", "--columns", EST_COLS,
                             "--gt-columns", GT_COLS, "--groups", "seq")
    assert other["split"]["method"] == "group" and other["split"]["seed"] == 0


def _small_csv(tmp_path: Path, seq) -> Path:
    rng = np.random.default_rng(0)
    n = len(seq)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    c = np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0)
    return _write(tmp_path / "small.csv", np.arange(n) / 30.0, seq, c, q, c + rng.normal(scale=0.01, size=(n, 3)), q)


def test_group_refusals_name_the_flag_in_one_line(tmp_path, capsys):
    ok = _small_csv(tmp_path, np.repeat([7, 8, 9], 20))             # integer group names
    base = ["--cal-est", str(ok), "--format", "csv", "--columns", EST_COLS, "--gt-columns", GT_COLS]
    err = _fails(capsys, *base, "--groups", "scene")
    assert "--groups scene" in err and str(ok) in err and "its columns: time, seq, t1" in err
    one = _small_csv(tmp_path, ["a"] * 40)
    err = _fails(capsys, *[str(one) if a == str(ok) else a for a in base], "--groups", "seq")
    assert err.startswith("egocp calibrate: error: --groups:") and "single group ('a')" in err
    err = _fails(capsys, *base, "--split", "group")
    assert "--split group: needs a group column, given with --groups" in err
    err = _fails(capsys, *base, "--groups", "seq", "--split", "random")
    assert "--groups with --split random" in err
    tum = tmp_path / "a.txt"
    tum.write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n")
    err = _fails(capsys, "--cal-est", str(tum), "--cal-gt", str(tum), "--format", "tum", "--groups", "seq")
    assert "--groups: only for csv input" in err
    err = _fails(capsys, "--cal-est", str(tum), "--cal-gt", str(tum), "--groups", "seq")    # auto: detected tum
    assert "--groups: only for csv input" in err and "is read as tum" in err
    # the library names the field
    with pytest.raises(ValueError, match=r"^split group: needs a group column, given with groups"):
        CalibrateOptions(cal_est=ok, cal_gt=ok, split="group")
    with pytest.raises(ValueError, match=r"^groups: not with test_est"):
        CalibrateOptions(cal_est=ok, cal_gt=ok, test_est=ok, test_gt=ok, groups="seq")


def test_group_split_in_python_integer_groups(tmp_path):
    path = _small_csv(tmp_path, np.repeat([7, 8, 9, 10], 30))
    from egocp.calibrate import ReadOptions

    r = run_calibrate(CalibrateOptions(cal_est=path, groups="seq", cal_fraction=0.25, seed=1,
                                       read=ReadOptions(fmt="csv", columns=EST_COLS, gt_columns=GT_COLS)))
    assert r.split.method == "group" and r.split.groups == ("7", "8", "9", "10") and len(r.split.cal_groups) == 1
    assert r.n_cal == 30 and r.n_test == 90
    cal_groups = set(r.frames["group"][r.frames["set"] == "cal"])
    assert cal_groups == set(r.split.cal_groups)


def test_random_split_reports_the_block_split_coverage(tmp_path):
    """20 block splits, each a full refit; the warning names the other splits where they fall short."""
    est, gt = need(TUM_EST), need(TUM_GT)
    r = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, alignment="se3"))
    b = r.to_json()["block_split_coverage"]
    assert b["seeds"] == 20 and b["segments"] == 10 and len(b["coverages"]) == 20
    assert b["min"] <= b["mean"] <= b["max"] and b["min"] < b["max"]
    seed3 = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, alignment="se3", split="sequence", seed=3))
    assert b["coverages"][3] == seed3.test_coverage                 # the same steps as a run of that split
    low = {**b, "mean": 0.80}
    text = exchangeability_warning(low, 0.1)
    assert "--split sequence" in text and "--split group" in text
    assert exchangeability_warning({**b, "mean": 0.875}, 0.1) is None
