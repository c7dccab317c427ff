"""Run inside a venv that holds `pip install .` alone (the core): no extra is installed, and
the library's promises hold there: `egocp calibrate` (JSON and per-frame CSV), the README's
PoseCP example, `--adaptive speed` / `mondrian` (and `model` refused naming egocp[learn]) and
`egocp forecast --online aci`, on a pair of TUM files this script writes itself and on TUM
fr1/xyz where ../shared is present. Called by .ci/core_only; exits non-zero on the first broken promise."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real"
EGOCP = Path(sys.executable).with_name("egocp")

present = [m for m in ("torch", "pandas", "matplotlib", "cv2", "sklearn", "numba", "tqdm", "pyarrow")
           if importlib.util.find_spec(m) is not None]
assert not present, f"the core install pulled in {present}"

import numpy as np                                   # noqa: E402  (after the absence check)
from scipy.spatial.transform import Rotation         # noqa: E402

import egocp                                         # noqa: E402

assert not Path(egocp.__file__).is_relative_to(ROOT), f"egocp imported from the checkout: {egocp.__file__}"


def write_pair(folder: Path) -> tuple[Path, Path]:
    """A 600-pose TUM ground truth and an estimate 1 deg / 2 cm off it (seeded)."""
    rng = np.random.default_rng(7)
    n = 600
    t = 1.0 + np.arange(n) / 30.0
    c = np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0)
    R = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
    R_est = R * Rotation.from_rotvec(rng.normal(scale=np.radians(1.0) / np.sqrt(3), size=(n, 3)))
    c_est = c + rng.normal(scale=0.02 / np.sqrt(3), size=(n, 3))

    def tum(path, centres, rot):
        rows = np.column_stack([t, centres, rot.as_quat()])          # tx ty tz qx qy qz qw
        path.write_text("# timestamp tx ty tz qx qy qz qw\n" + "".join(" ".join(f"{v:.9f}" for v in r) + "\n"
                                                                     for r in rows))
        return path

    return tum(folder / "estimate.txt", c_est, R_est), tum(folder / "groundtruth.txt", c, R)


def calibrate(est: Path, gt: Path, folder: Path) -> dict:
    out = folder / f"{est.stem}.json"
    frames = folder / f"{est.stem}.csv"
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--json", str(out),
                           "--per-frame", str(frames)], capture_output=True, text=True)
    assert proc.returncode == 0, f"egocp calibrate on {est}: exit {proc.returncode}\n{proc.stderr}"
    summary = json.loads(out.read_text())
    header = frames.read_text().splitlines()[0]
    assert header == "set,timestamp,score,rotation_error_deg,centre_error,radius,covered,difficulty,quartile", header
    assert 0.8 <= summary["test_coverage"] <= 1.0, summary
    # every run with a test set: the coverage per quartile of the estimate's causal speed (numpy only)
    table = [line for line in proc.stdout.splitlines() if re.match(r"Q[1-4] ", line)]
    assert "test coverage by quartile of the estimate's causal angular speed" in proc.stdout, proc.stdout
    assert len(table) == 4 and all(line.endswith("]") for line in table), proc.stdout
    strata = summary["conditional_coverage"]["regions"]["standard"]["strata"]
    assert len(strata) == 4 and sum(q["n"] for q in strata) <= summary["n_test"], summary["conditional_coverage"]
    print(f"  egocp calibrate {est.name}: {summary['n_pairs']} pairs, threshold {summary['threshold']:.4g}, "
          f"test coverage {summary['test_coverage']:.3f}")
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--difficulty", "linear",
                           "--difficulty-window", "0.2", "--split", "time", "--json", str(out)], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    difficulty = json.loads(out.read_text())["conditional_coverage"]["difficulty"]
    assert (difficulty["kind"], difficulty["window"], difficulty["unit"]) == ("linear", 0.2, "m/s"), difficulty
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--difficulty-window",
                           "0"], capture_output=True, text=True)
    assert proc.returncode == 2 and "error: --difficulty-window: must be" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--plot",
                           str(folder / "p.png")], capture_output=True, text=True)
    assert proc.returncode == 2 and "pip install 'egocp[plot]'" in proc.stderr, (proc.returncode, proc.stderr)
    return summary


def run_json(folder: Path, name: str, *args) -> dict:
    out = folder / f"{name}.json"
    proc = subprocess.run([str(EGOCP), "calibrate", *args, "--json", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, f"egocp calibrate {' '.join(args)}: exit {proc.returncode}\n{proc.stderr}"
    return json.loads(out.read_text())


def group_split(est: Path, gt: Path, folder: Path) -> None:
    """--groups seq --split group on a one-file CSV (estimate and ground truth on each row, 4 stretches)."""
    from egocp.data import read_tum

    e, g = read_tum(est), read_tum(gt)
    seq = np.repeat(["a", "b", "c", "d"], len(e) // 4 + 1)[:len(e)]
    qe, qg = (np.roll(Rotation.from_matrix(p.R).as_quat(), 1, axis=1) for p in (e.poses, g.poses))   # w first
    path = folder / "groups.csv"
    path.write_text("t,seq,ex,ey,ez,eqw,eqx,eqy,eqz,gx,gy,gz,gqw,gqx,gqy,gqz\n" + "".join(
        ",".join([repr(float(e.timestamps[k])), seq[k], *(repr(float(v)) for v in (*e.poses.c[k], *qe[k],
                                                                                  *g.poses.c[k], *qg[k]))]) + "\n"
        for k in range(len(e))))
    summary = run_json(folder, "groups", "--cal-est", str(path), "--format", "csv", "--columns",
                       "t=t,x=ex,y=ey,z=ez,qw=eqw,qx=eqx,qy=eqy,qz=eqz", "--gt-columns",
                       "t=t,x=gx,y=gy,z=gz,qw=gqw,qx=gqx,qy=gqy,qz=gqz", "--groups", "seq", "--split", "group")
    split = summary["split"]
    assert split["method"] == "group" and len(split["cal_groups"]) == 2, split
    assert summary["n_cal"] == sum(x["n_pairs"] for x in split["groups"] if x["set"] == "cal"), split
    print(f"  egocp calibrate --groups seq --split group: calibrating groups {split['cal_groups']}, "
          f"test coverage {summary['test_coverage']:.3f}")


def relative_and_block_check(est: Path, gt: Path, folder: Path) -> None:
    """--relation relative on a time split (one relative pair straddles the cut), and the block-split
    check every random split reports."""
    rel = run_json(folder, "relative", "--cal-est", str(est), "--cal-gt", str(gt), "--relation", "relative",
                   "--split", "time")
    r = rel["relation"]
    assert r["kind"] == "relative" and r["n_dropped_straddling"] == 1, r
    assert rel["n_cal"] + rel["n_test"] == rel["n_pairs"] - 2, rel
    block = run_json(folder, "random", "--cal-est", str(est), "--cal-gt", str(gt))["block_split_coverage"]
    assert block["seeds"] == 20 and len(block["coverages"]) == 20 and block["min"] <= block["mean"] <= block["max"]
    print(f"  egocp calibrate --relation relative --split time: {r['n_relative_pairs']}; block-split check mean "
          f"{block['mean']:.3f}")
def box_and_evo_spellings(est: Path, gt: Path, folder: Path) -> None:
    """`--region box` (the JSON box block, the per-frame box columns) and evo's `-as --t_max_diff` with
    `--save_results`, in the core venv."""
    out, frames = folder / "box.json", folder / "box.csv"
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--region", "box",
                           "--json", str(out), "--per-frame", str(frames)], capture_output=True, text=True)
    assert proc.returncode == 0, f"--region box: exit {proc.returncode}\n{proc.stderr}"
    box = json.loads(out.read_text())["box"]
    assert "deg and centre <=" in proc.stdout and "jointly" in proc.stdout, proc.stdout
    assert frames.read_text().splitlines()[0].endswith(",quartile,box_score,box_covered")
    assert 0.8 <= box["test_coverage"] <= 1.0 and box["ball"]["test_coverage"] is not None, box
    print(f"  --region box: rotation <= {box['rotation_deg']:.3g} deg and centre <= {box['translation']:.3g} m, "
          f"test coverage {box['test_coverage']:.3f}")
    out, archive = folder / "evo.json", folder / "evo.zip"
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "-as", "--t_max_diff",
                           "0.01", "--json", str(out), "--save_results", str(archive)], capture_output=True, text=True)
    assert proc.returncode == 0, f"-as --t_max_diff: exit {proc.returncode}\n{proc.stderr}"
    summary = json.loads(out.read_text())
    assert summary["alignment"]["method"] == "sim3" and summary["pairing"]["max_diff_s"] == 0.01, summary["alignment"]
    with zipfile.ZipFile(archive) as zf:
        assert zf.namelist() == ["summary.json", "per_frame.csv", "estimate_aligned.txt"], zf.namelist()
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "-s"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--align sim3" in proc.stderr, (proc.returncode, proc.stderr)
    print("  evo's -as --t_max_diff 0.01 --save_results: sim3, 0.01 s, archive of 3 files; -s alone refused")
def forecast(traj: Path, folder: Path) -> dict:
    """`egocp forecast` with --online aci on one trajectory: the region, the coverage per quartile
    of the causal speed and the online stream's long-run coverage within its bound."""
    out, frames = folder / f"{traj.stem}.forecast.json", folder / f"{traj.stem}.forecast.csv"
    proc = subprocess.run([str(EGOCP), "forecast", str(traj), "--horizon", "10", "--online", "aci", "--json",
                           str(out), "--per-frame", str(frames)], capture_output=True, text=True)
    assert proc.returncode == 0, f"egocp forecast on {traj}: exit {proc.returncode}\n{proc.stderr}"
    s = json.loads(out.read_text())
    assert s["command"] == "forecast" and 0.8 <= s["test_coverage"] <= 1.0, s
    assert len(s["conditional_coverage"]["strata"]) == 4 and "online aci" in proc.stdout, proc.stdout
    online = s["online"]
    assert abs((1 - online["coverage"]) - s["alpha"]) <= online["miscoverage_bound"], online
    assert frames.read_text().splitlines()[0].startswith("set,frame,timestamp,target_timestamp,score"), frames
    print(f"  egocp forecast {traj.name} --horizon 10 --online aci: region {s['region_rotation_deg']:.3g} deg, test "
          f"coverage {s['test_coverage']:.3f}, online {online['coverage']:.3f}")
    return s


def readme_pose_example(est: Path, gt: Path) -> list[str]:
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text[text.index("### From Python"):], re.S).group(1)
    code = (code.replace('"tum_fr1_xyz_rgbdslam_estimate.txt"', repr(str(est)))
            .replace('"tum_fr1_xyz_groundtruth.txt"', repr(str(gt))))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, f"README's PoseCP example on {est}:\n{proc.stderr}"
    lines = proc.stdout.strip().splitlines()
    assert "rotation_deg=" in lines[0] and 0.8 <= float(lines[1]) <= 1.0, lines
    print(f"  README PoseCP example on {est.name}: {lines[0]}; coverage {lines[1]}")
    return lines


def adaptive(est: Path, gt: Path, folder: Path) -> None:
    """``--adaptive speed`` and ``mondrian`` run without an extra; ``model`` is refused naming egocp[learn]."""
    for method in ("speed", "mondrian"):
        out, frames = folder / f"adaptive_{method}.json", folder / f"adaptive_{method}.csv"
        proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--split", "time",
                               "--adaptive", method, "--json", str(out), "--per-frame", str(frames)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, f"egocp calibrate --adaptive {method}: exit {proc.returncode}\n{proc.stderr}"
        a = json.loads(out.read_text())["adaptive"]
        assert a["method"] == method and a["fitting_part"]["n"] + a["calibrating_part"]["n"] == 300, a
        assert a["fitting_part"]["last_time"] < a["calibrating_part"]["first_time"], a
        header = frames.read_text().splitlines()[0].split(",")
        assert {"adaptive_role", "adaptive_radius", "radius_rotation_deg", "radius_translation"} <= set(header), header
        assert f"adaptive region ({method})" in proc.stdout and "x the standard region's" in proc.stdout, proc.stdout
        print(f"  egocp calibrate --adaptive {method}: test coverage {a['test_coverage']:.3f}, mean radius "
              f"{a['radius']['mean_relative_to_standard']:.3f} x standard")
    proc = subprocess.run([str(EGOCP), "calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--adaptive", "model"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--adaptive model needs scikit-learn" in proc.stderr \
        and "pip install 'egocp[learn]'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


with tempfile.TemporaryDirectory() as tmp:
    folder = Path(tmp)
    est, gt = write_pair(folder)
    calibrate(est, gt, folder)
    group_split(est, gt, folder)
    relative_and_block_check(est, gt, folder)
    box_and_evo_spellings(est, gt, folder)
    adaptive(est, gt, folder)
    readme_pose_example(est, gt)
    forecast(gt, folder)
    if (REAL / "tum_fr1_xyz_groundtruth.txt").is_file():
        est, gt = REAL / "tum_fr1_xyz_rgbdslam_estimate.txt", REAL / "tum_fr1_xyz_groundtruth.txt"
        calibrate(est, gt, folder)
        lines = readme_pose_example(est, gt)
        assert abs(float(lines[1]) - 0.906) < 1e-3, lines      # the README's comment
        s = forecast(gt, folder)
        assert abs(s["test_coverage"] - 0.9073) < 1e-3, s       # docs/forecast.md's example output
    else:
        print(f"  {REAL} absent: the fr1/xyz checks are skipped")
print(f"core-only install OK on Python {sys.version.split()[0]}")
