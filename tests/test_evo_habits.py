"""An evo user's habits in ``egocp calibrate``: evo's spellings accepted where the meaning is the
same, refused in one line naming egocp's option elsewhere, the ``--save_results`` archive, the
swap note only where rates and extents say swapped, and the one-line extra hint for numba."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.cli import main
from egocp.data import Trajectory, read_tum, write_tum
from egocp.geometry import Poses
from egocp.pairing import match_poses

from helpers import REAL, TUM_EST, TUM_GT, need

QUEST_EST, QUEST_GT = REAL / "quest2_traj1_estimate.txt", REAL / "quest_traj1_groundtruth.txt"


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A 300-pose TUM ground truth and an estimate in another frame (rotated, shifted, scaled 1.2)."""
    folder = tmp_path_factory.mktemp("evo")
    rng = np.random.default_rng(4)
    n = 300
    t = 1.0 + np.arange(n) / 30.0
    R = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
    c = np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0)
    frame = Rotation.from_rotvec([0.1, -0.2, 0.3])
    R_est = frame * R * Rotation.from_rotvec(rng.normal(scale=np.radians(0.5), size=(n, 3)))
    c_est = 1.2 * frame.apply(c + rng.normal(scale=0.005, size=(n, 3))) + [1.0, 2.0, 3.0]
    write_tum(folder / "gt.txt", Trajectory(t, Poses(R.as_matrix(), c)))
    write_tum(folder / "est.txt", Trajectory(t, Poses(R_est.as_matrix(), c_est)))
    return folder, folder / "est.txt", folder / "gt.txt"


def _run(pair, *flags, name="s.json"):
    folder, est, gt = pair
    out = folder / name
    rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), *flags, "--json", str(out)])
    return rc, (json.loads(out.read_text()) if rc == 0 else None)


def _parse_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "unrecognized arguments" not in " ".join(err)
    return err[-1]


@pytest.mark.parametrize("flags, method", [
    (["-a"], "se3"), (["-as"], "sim3"), (["-a", "-s"], "sim3"), (["-sa"], "sim3"), (["-va"], "se3"),
    (["--align"], "se3"), (["--align", "se3", "--correct_scale"], "sim3"), (["--align_origin"], "origin"),
])
def test_evo_alignment_spellings_mean_egocps_alignments(pair, flags, method, capsys):
    rc, s = _run(pair, *flags)
    assert rc == 0 and s["alignment"]["method"] == method
    if method == "sim3":
        assert s["alignment"]["scale"] == pytest.approx(1 / 1.2, rel=0.01)     # estimate -> ground truth
    capsys.readouterr()


def test_n_to_align_and_t_max_diff_are_egocps_options_under_evos_names(pair, capsys):
    _, evo = _run(pair, "-as", "--n_to_align", "40", "--t_max_diff", "0.01", name="evo.json")
    _, own = _run(pair, "--align", "sim3", "--n-to-align", "40", "--max-diff", "0.01", name="own.json")
    assert evo["alignment"] == own["alignment"] and evo["alignment"]["n_pairs"] == 40
    assert evo["pairing"]["max_diff_s"] == 0.01 and evo["threshold"] == own["threshold"]
    capsys.readouterr()


@pytest.mark.parametrize("flags, says", [
    (["-a", "--align", "sim3"], "given twice (-a 'se3', then --align 'sim3')"),
    (["--align", "sim3", "-a"], "-a (evo's spelling of --align se3): given after --align 'sim3'"),
    (["-a", "--align_origin"], "--align_origin (evo's spelling of --align origin): given after -a"),
    (["--n_to_align", "5", "--n-to-align", "6"], "given twice (--n_to_align 5, then --n-to-align 6)"),
    (["--t_max_diff", "0.01", "--max-diff", "0.02"], "given twice"),
    (["-r", "full"], "--relation relative --delta N"),
    (["-r"], "--w-rot 0 for evo's trans_part"),
    (["--foo"], "--foo: unknown option"),
    (["--w_rot", "balanced"], "--w_rot: unknown option; egocp spells it --w-rot"),
    (["--save_plot", "x.png"], "--save_plot is evo's option, not egocp's: egocp draws the figure into a file: "
                               "--plot FILE.png"),
    (["tum"], "give --cal-est EST --cal-gt GT (--format tum where detection needs it)"),
])
def test_conflicts_and_evo_options_egocp_lacks_are_refused_in_one_line_naming_egocps_option(pair, flags, says,
                                                                                               capsys):
    _, est, gt = pair
    last = _parse_error(capsys, ["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), *flags])
    assert last.startswith("egocp calibrate: error: ") and says in last


@pytest.mark.parametrize("flags, says", [
    (["-s"], "-s: egocp has no scale-only alignment"),
    (["--correct_scale", "--align", "none"], "use --align sim3 (evo's -as)"),
    (["-s", "--align_origin"], "-s with --align origin"),
    (["-p"], "--plot: give the image file, e.g. --plot region.png"),
    (["--plot"], "--plot: give the image file"),
])
def test_meanings_egocp_lacks_are_refused_before_any_work(pair, flags, says, capsys):
    folder, est, gt = pair
    out = folder / "never.json"
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), *flags, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and not out.exists()


def test_verbose_is_accepted_and_the_help_lists_evos_spellings(pair, capsys):
    rc, s = _run(pair, "-v")
    assert rc == 0 and s["alignment"]["method"] == "none"
    with pytest.raises(SystemExit):
        main(["calibrate", "--help"])
    text = capsys.readouterr().out
    for flag in ("-a", "--align_origin", "--n_to_align", "--t_max_diff", "--save_results", "--correct_scale"):
        assert flag in text


# --- --save_results ---------------------------------------------------------------------------------


def test_save_results_writes_egocps_archive_beside_the_other_outputs(pair, capsys):
    folder, est, gt = pair
    paths = {k: folder / f"run.{k}" for k in ("json", "csv", "zip")}
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "-as", "--region", "box",
                 "--json", str(paths["json"]), "--per-frame", str(paths["csv"]),
                 "--save_results", str(paths["zip"])]) == 0
    capsys.readouterr()
    summary = json.loads(paths["json"].read_text())
    with zipfile.ZipFile(paths["zip"]) as zf:
        assert zf.namelist() == ["summary.json", "per_frame.csv", "estimate_aligned.txt"]
        inner = json.loads(zf.read("summary.json"))
        csv_text = zf.read("per_frame.csv").decode()
        tum_text = zf.read("estimate_aligned.txt").decode()
    assert csv_text == paths["csv"].read_text()
    assert {k: v for k, v in inner.items() if k != "outputs"} == {k: v for k, v in summary.items() if k != "outputs"}
    assert summary["outputs"]["save_results"]["path"] == str(paths["zip"])
    import hashlib
    assert summary["outputs"]["save_results"]["sha256"] == hashlib.sha256(paths["zip"].read_bytes()).hexdigest()
    # the archive's estimate is the aligned one: against the ground truth it gives the CSV's centre errors
    (folder / "aligned.txt").write_text(tum_text)
    aligned, truth = read_tum(folder / "aligned.txt"), read_tum(gt)
    assert len(aligned) == summary["n_pairs"]
    idx = np.searchsorted(truth.timestamps, aligned.timestamps)
    centre = np.linalg.norm(aligned.poses.c - truth.poses.c[idx], axis=1)
    rows = np.genfromtxt(io.StringIO(csv_text), delimiter=",", names=True, dtype=None, encoding="utf-8")
    order = np.argsort(rows["timestamp"], kind="stable")
    np.testing.assert_allclose(centre, rows["centre_error"][order], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("which, says", [("name", "must end in .zip"), ("input", "refusing to overwrite an input")])
def test_save_results_refuses_a_name_without_zip_and_an_input(pair, which, says, capsys):
    folder, est, gt = pair
    target = str(folder / "results.txt") if which == "name" else str(gt)
    before = gt.read_bytes()
    assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--save_results", target]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and err[0].startswith("egocp calibrate: error: --save_results")
    assert gt.read_bytes() == before and not (folder / "results.txt").exists()


# --- the swap note ------------------------------------------------------------------------------------


def test_a_72_hz_headset_against_30_hz_motion_capture_is_not_called_swapped():
    est, gt = read_tum(need(QUEST_EST)), read_tum(need(QUEST_GT))
    m = match_poses(est, gt, max_diff=0.02)
    assert m.n_competing > 4000 and m.est_rate > 2 * m.gt_rate    # competing, as its rate implies
    assert not m.looks_swapped() and m.note("--cal-est quest2") is None


def test_truly_swapped_tum_files_still_get_the_note_with_rates_and_extents():
    truth, estimate = read_tum(need(TUM_GT)), read_tum(need(TUM_EST))
    m = match_poses(truth, estimate, max_diff=0.02)        # the 100 Hz ground truth given as the estimate
    assert m.looks_swapped()
    note = m.note("--cal-est groundtruth.txt")
    assert "swapped" in note and "100 Hz against 30.7 Hz" in note and "3.53 s beyond" in note
    right = match_poses(estimate, truth, max_diff=0.02)
    assert not right.looks_swapped() and right.note() is None


def test_a_denser_estimate_within_the_ground_truths_extent_is_not_swapped_but_one_overhanging_it_is():
    def traj(t):
        n = len(t)
        return Trajectory(np.asarray(t, float), Poses(np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3))))

    gt = traj(np.arange(300) / 30.0)                      # 10 s at 30 Hz
    inside = traj(np.arange(720) / 72.0)                  # 10 s at 72 Hz
    assert match_poses(inside, gt, 0.02).note() is None
    overhanging = traj(-2.0 + np.arange(1008) / 72.0)     # starts 2 s (60 intervals) before the ground truth
    m = match_poses(overhanging, gt, 0.02)
    assert m.looks_swapped() and "swapped" in m.note()
    same_rate = traj(-2.0 + np.arange(360) / 30.0)        # overhanging, but not denser: no swap
    assert not match_poses(same_rate, gt, 0.02).looks_swapped()


# --- extras -----------------------------------------------------------------------------------------------


def test_modules_that_compile_kernels_name_egocp_vision_where_numba_is_absent():
    code = """
import sys
sys.modules["numba"] = None          # as if numba were not installed
import egocp.predictors              # lazy: importing the package needs nothing
from egocp._extras import MissingExtraError
for stmt in ("from egocp.predictors import ConstantVelocity", "from egocp.predictors import get_predictor",
             "import egocp.difficulty.features", "import egocp.difficulty.simple",
             "from egocp.difficulty import kinematic_features"):
    try:
        exec(stmt)
    except MissingExtraError as exc:
        assert isinstance(exc, ModuleNotFoundError) and "\\n" not in str(exc), exc
        print(str(exc))
    else:
        raise SystemExit(f"{stmt}: imported without numba")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 5 and all(line.endswith("needs numba, which is not installed: pip install 'egocp[vision]'")
                                   for line in lines), lines
