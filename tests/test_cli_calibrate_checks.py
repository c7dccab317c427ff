"""``egocp calibrate`` on the probes of issue 21: one-file CSVs, repeated options, identical or
swapped inputs, non-exchangeable splits, misleading messages, interrupted writes, balanced weights
and the error-statistics table."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from egocp.cli import main
from egocp.data import associate, read_tum

from helpers import TUM_EST, TUM_FR2_EST, TUM_FR2_GT, TUM_GT, need

PROJECT = Path(__file__).resolve().parents[1]


def _run(tmp_path, capsys, *args, name="s.json"):
    out = tmp_path / name
    rc = main(["calibrate", *args, "--json", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return json.loads(out.read_text()), cap


def _fails(capsys, *args) -> str:
    rc = main(["calibrate", *args])
    err = capsys.readouterr().err
    assert rc in (1, 2) and "Traceback" not in err, err
    return err


# --- one CSV holding both ------------------------------------------------------------------


def _apr_csv(path: Path) -> int:
    """A 7-Scenes style results file (absolute pose regression): ground truth ``t1..t3,q1..q4``
    beside the estimate ``est_t1..est_q4`` on each row, from the fr1/xyz pairs."""
    from egocp.geometry import matrix_to_quat_wxyz

    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    ia, ib = associate(est.timestamps, gt.timestamps, 0.02, one_to_one=True)
    qg, qe = matrix_to_quat_wxyz(gt.poses.R[ib]), matrix_to_quat_wxyz(est.poses.R[ia])
    rows = np.column_stack([est.timestamps[ia], gt.poses.c[ib], qg, est.poses.c[ia], qe])
    header = "time,t1,t2,t3,q1,q2,q3,q4,est_t1,est_t2,est_t3,est_q1,est_q2,est_q3,est_q4"
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return len(rows)


EST_COLS = "t=time,x=est_t1,y=est_t2,z=est_t3,qw=est_q1,qx=est_q2,qy=est_q3,qz=est_q4"
GT_COLS = "t=time,x=t1,y=t2,z=t3,qw=q1,qx=q2,qy=q3,qz=q4"


def test_one_csv_with_ground_truth_and_estimate_calibrates_in_one_command(tmp_path, capsys):
    f = tmp_path / "results.csv"
    n = _apr_csv(f)
    s, cap = _run(tmp_path, capsys, "--cal-est", str(f), "--format", "csv", "--columns", EST_COLS,
                  "--gt-columns", GT_COLS)
    assert s["n_pairs"] == n == 786 and s["pairing"]["method"] == "row"
    # the same pairs as the two TUM files: the same threshold and coverage
    ref, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT), name="ref.json")
    assert s["threshold"] == pytest.approx(ref["threshold"], rel=1e-9)
    assert s["test_coverage"] == ref["test_coverage"]
    assert "one file" in cap.out


def test_a_second_columns_option_is_refused_by_name(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--cal-est", "a.csv", "--columns", EST_COLS, "--columns", GT_COLS])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --columns: given twice" in err


@pytest.mark.parametrize("argv", [["--alpha", "0.1", "--alpha", "0.2"], ["--align", "se3", "--align", "sim3"],
                                  ["--json", "a.json", "--json", "b.json"]])
def test_any_value_option_given_twice_is_refused_naming_it(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--cal-est", "e.txt", "--cal-gt", "g.txt", *argv])
    assert exc.value.code == 2 and f"argument {argv[0]}: given twice" in capsys.readouterr().err


def test_other_commands_refuse_a_repeated_option_too(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["synth", "--root", "a", "--frames", "200", "--frames", "400"])
    assert exc.value.code == 2 and "argument --frames: given twice" in capsys.readouterr().err


def test_gt_columns_only_for_a_ground_truth_read_as_csv(capsys):
    err = _fails(capsys, "--cal-est", "e.csv", "--cal-gt", "g.txt", "--gt-format", "tum", "--gt-columns", GT_COLS)
    assert "--gt-columns: only for ground-truth files read as csv (here tum)" in err


def test_the_same_file_with_the_same_columns_is_refused(tmp_path, capsys):
    f = tmp_path / "results.csv"
    _apr_csv(f)
    err = _fails(capsys, "--cal-est", str(f), "--cal-gt", str(f), "--format", "csv", "--columns", EST_COLS)
    assert "--cal-est and --cal-gt" in err and "its own ground truth" in err and "--gt-columns" in err
    # the same TUM file twice (the other probe): refused as well, nothing written
    out = tmp_path / "s.json"
    err = _fails(capsys, "--cal-est", str(need(TUM_GT)), "--cal-gt", str(TUM_GT), "--json", str(out))
    assert "its own ground truth" in err and not out.exists()


def test_without_cal_gt_the_ground_truth_columns_are_asked_for(capsys):
    err = _fails(capsys, "--cal-est", "results.csv")
    assert "--cal-gt: required, unless --gt-columns" in err


def test_test_files_equal_to_the_calibration_files_are_warned_of(tmp_path, capsys):
    est, gt = str(need(TUM_EST)), str(need(TUM_GT))
    s, cap = _run(tmp_path, capsys, "--cal-est", est, "--cal-gt", gt, "--test-est", est, "--test-gt", gt)
    assert [w for w in s["warnings"] if "are the calibration files" in w]
    assert "are the calibration files" in cap.err


@pytest.mark.parametrize("split,needle", [("time", "not exchangeable"), ("sequence", "exchangeable as blocks")])
def test_non_exchangeable_splits_warn_on_stdout_and_in_the_json(tmp_path, capsys, split, needle):
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), "--split", split)
    assert [w for w in s["warnings"] if needle in w and f"--split {split}" in w]
    assert "not exchangeable" in cap.out and "warnings: 1" in cap.out
    r, _ = _run(tmp_path, capsys, "--cal-est", str(TUM_EST), "--cal-gt", str(TUM_GT), "--split", "random")
    assert r["warnings"] == []


# --- messages that name the real cause ------------------------------------------------------


def test_an_empty_file_name_is_said_not_called_a_folder(capsys):
    err = _fails(capsys, "--cal-est", "", "--cal-gt", str(need(TUM_GT)))
    assert "--cal-est: an empty file name" in err and "folder" not in err


def test_a_symlink_loop_is_blamed_on_its_own_option(tmp_path, capsys):
    loop = tmp_path / "loop.txt"
    os.symlink(loop, loop)
    err = _fails(capsys, "--cal-est", str(loop), "--cal-gt", str(need(TUM_GT)), "--json", str(tmp_path / "s.json"))
    assert err.count("\n") == 1 and f"--cal-est {loop}" in err and "--json" not in err


def test_a_device_is_not_called_a_missing_file(capsys):
    err = _fails(capsys, "--cal-est", "/dev/null", "--cal-gt", str(need(TUM_GT)))
    assert "--cal-est /dev/null: is a character device" in err and "no such file" not in err


def test_the_nanosecond_hint_says_what_the_ground_truth_then_needs(tmp_path, capsys):
    est = read_tum(need(TUM_EST))
    lines = [f"{int(round(t * 1e9))} " + " ".join(p.split()[1:]) for t, p in
             zip(est.timestamps, [ln for ln in TUM_EST.read_text().splitlines() if ln and not ln.startswith("#")])]
    ns = tmp_path / "est_ns.txt"
    ns.write_text("\n".join(lines) + "\n")
    err = _fails(capsys, "--cal-est", str(ns), "--cal-gt", str(TUM_GT))
    assert "--time-unit ns" in err and "--gt-time-unit s" in err
    err = _fails(capsys, "--cal-est", str(TUM_GT), "--cal-gt", str(ns))
    assert "--gt-time-unit ns" in err
    # the hint followed: both units given, the files pair as in seconds
    s, _ = _run(tmp_path, capsys, "--cal-est", str(ns), "--cal-gt", str(TUM_GT), "--format", "tum",
                "--time-unit", "ns", "--gt-time-unit", "s")
    assert s["n_pairs"] == 786
    # a ground truth left in the estimate's unit: both time ranges and both options are named
    err = _fails(capsys, "--cal-est", str(ns), "--cal-gt", str(TUM_GT), "--format", "tum", "--time-unit", "ns")
    assert "--gt-time-unit" in err and "the ground truth's" in err


def test_the_unaligned_warning_on_orb_slam_names_sim3_as_the_readme(tmp_path, capsys):
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_FR2_EST)), "--cal-gt", str(need(TUM_FR2_GT)))
    hint = [w for w in s["warnings"] if "different frames" in w]
    assert len(hint) == 1 and "pass --align sim3" in hint[0]
    assert "--align sim3" in (PROJECT / "README.md").read_text()


# --- interrupted writes -----------------------------------------------------------------------

_SIGTERM_SCRIPT = """
import os, signal, sys
from egocp.calibrate.frames import FrameTable
write = FrameTable.to_csv
def to_csv(self, path):
    write(self, path)                        # half way through the set: the CSV's temporary file exists
    os.kill(os.getpid(), signal.SIGTERM)
FrameTable.to_csv = to_csv
from egocp.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_sigterm_during_per_frame_leaves_no_temporary_file_and_no_output(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "frames.csv").write_text("old\n")
    env = {**os.environ, "PYTHONPATH": str(PROJECT)}
    proc = subprocess.run([sys.executable, "-c", _SIGTERM_SCRIPT, "calibrate", "--cal-est", str(need(TUM_EST)),
                           "--cal-gt", str(need(TUM_GT)), "--per-frame", str(out / "frames.csv"),
                           "--json", str(out / "s.json")], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["frames.csv"]      # no .frames.csv.XXXX.csv, no JSON
    assert (out / "frames.csv").read_text() == "old\n"


def test_an_interrupted_run_leaves_the_last_complete_set_and_the_json_names_its_files(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    import hashlib

    import egocp.calibrate.outputs as outputs

    out = {k: tmp_path / f"run.{k}" for k in ("json", "csv", "png")}
    args = ["--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), "--per-frame", str(out["csv"]),
            "--plot", str(out["png"])]
    assert main(["calibrate", *args, "--json", str(out["json"])]) == 0
    first = {k: p.read_bytes() for k, p in out.items()}
    s = json.loads(first["json"])
    for key, ext in (("per_frame", "csv"), ("plot", "png")):
        assert s["outputs"][key]["sha256"] == hashlib.sha256(first[ext]).hexdigest()

    def interrupted(result, window=50):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "calibration_figure", interrupted)
    capsys.readouterr()
    assert main(["calibrate", *args, "--seed", "3", "--json", str(out["json"])]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "egocp calibrate: interrupted (Ctrl-C); files it was writing were not replaced"
    assert not any("Traceback" in line for line in err)
    assert {k: p.read_bytes() for k, p in out.items()} == first       # all three from the first run
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in out.values())


# --- balanced weight, error statistics --------------------------------------------------------


def test_balanced_rotation_weight_is_fitted_on_the_calibration_pairs_only(tmp_path, capsys):
    import csv

    frames = tmp_path / "f.csv"
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)),
                  "--w-rot", "balanced", "--per-frame", str(frames))
    rows = list(csv.DictReader(frames.open()))
    cal = [r for r in rows if r["set"] == "cal"]
    rot = np.radians([float(r["rotation_error_deg"]) for r in cal])
    centre = np.array([float(r["centre_error"]) for r in cal])
    assert s["w_rot_method"] == "balanced"
    assert s["w_rot"] == pytest.approx((np.median(centre) / np.median(rot)) ** 2, rel=1e-9)
    assert f"w_rot = {s['w_rot']:.6g} (balanced on the calibration pairs" in cap.out
    # separate test files: other test files leave the weight as it is
    est = read_tum(TUM_EST)
    from egocp.data import write_tum

    write_tum(tmp_path / "first.txt", est[:400])
    write_tum(tmp_path / "second.txt", est[400:])
    write_tum(tmp_path / "third.txt", est[600:])
    a, _ = _run(tmp_path, capsys, "--cal-est", str(tmp_path / "first.txt"), "--cal-gt", str(TUM_GT),
                "--test-est", str(tmp_path / "second.txt"), "--test-gt", str(TUM_GT), "--w-rot", "balanced")
    b, _ = _run(tmp_path, capsys, "--cal-est", str(tmp_path / "first.txt"), "--cal-gt", str(TUM_GT),
                "--test-est", str(tmp_path / "third.txt"), "--test-gt", str(TUM_GT), "--w-rot", "balanced")
    assert a["w_rot"] == b["w_rot"] and a["threshold"] == b["threshold"]


def test_a_bad_rotation_weight_is_refused_naming_the_option(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate", "--cal-est", "e.txt", "--cal-gt", "g.txt", "--w-rot", "balance"])
    err = capsys.readouterr().err
    assert "argument --w-rot: expected a number >= 0 or 'balanced', got 'balance'" in err


def test_error_statistics_on_every_run_match_evo_after_sim3(tmp_path, capsys):
    # --split none: the alignment is fitted on every pair, as evo_ape -as fits it
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_FR2_EST)), "--cal-gt", str(need(TUM_FR2_GT)),
                  "--max-diff", "0.01", "--align", "sim3", "--split", "none")
    st = s["error_statistics"]
    assert st["n"] == 2174 and st["alignment"] == "sim3"
    assert st["centre_error"]["aligned"]["rmse"] == pytest.approx(0.006123, abs=5e-7)   # evo_ape -as: 6.123 mm
    assert st["centre_error"]["unaligned"]["rmse"] > 1.0
    assert set(st["rotation_error_deg"]["aligned"]) == {"rmse", "mean", "median", "std", "min", "max"}
    assert "centre error (metres), sim3-aligned" in cap.out and "rotation error (deg), unaligned" in cap.out
    # without an alignment the table has the unaligned rows only, and they are the per-pair errors' statistics
    frames = tmp_path / "f.csv"
    s, cap = _run(tmp_path, capsys, "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)),
                  "--per-frame", str(frames))
    import csv

    centre = np.array([float(r["centre_error"]) for r in csv.DictReader(frames.open())])
    c = s["error_statistics"]["centre_error"]
    assert "aligned" not in c and "error statistics of all 786 pairs" in cap.out
    assert c["unaligned"]["rmse"] == pytest.approx(np.sqrt(np.mean(centre ** 2)), rel=1e-12)
    assert c["unaligned"]["std"] == pytest.approx(np.std(centre), rel=1e-12)
    assert c["unaligned"]["max"] == pytest.approx(centre.max(), rel=1e-12)
