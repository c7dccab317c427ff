"""The README's and docs/' examples run as written on the real fr1/xyz pair and split at random."""

from __future__ import annotations

import contextlib
import io
import json
import re

from docs_text import DOCS, README, python_blocks, section
from helpers import TUM_EST, TUM_GT, need

CALIBRATE = DOCS / "calibrate.md"
STEP_BY_STEP = "## Step by step in Python"
FROM_PYTHON = "### From Python"


def _python_block(path, heading: str) -> str:
    return python_blocks(section(path, heading))[0]


def _run(code: str) -> list[str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    return out.getvalue().strip().splitlines()


def _pose_example() -> str:
    """The README's PoseCP example, reading the real fr1/xyz pair."""
    code = _python_block(README, FROM_PYTHON)
    return (code.replace('"tum_fr1_xyz_rgbdslam_estimate.txt"', repr(str(need(TUM_EST))))
            .replace('"tum_fr1_xyz_groundtruth.txt"', repr(str(need(TUM_GT)))))


def test_the_own_estimator_example_runs_on_a_random_split():
    code = _python_block(CALIBRATE, STEP_BY_STEP)
    assert "permutation" in code and "[: len(scores) // 2]" not in code   # no time split in the example
    code = code.replace('"groundtruth.txt"', repr(str(need(TUM_GT)))).replace('"estimate.txt"', repr(str(TUM_EST)))
    coverage = float(_run(code)[-1])
    assert 0.85 <= coverage <= 0.95


def test_the_pose_level_example_runs_and_prints_what_it_says():
    code = _pose_example()
    lines = _run(code)
    said = re.findall(r"print\(.*\)\s+# (.*)", code)
    assert "rotation_deg=1.388" in lines[0] and "translation=0.03993" in lines[0]   # the README's comment
    assert "rotation_deg=1.388" in said[0] and "translation=0.03993" in said[0]
    assert abs(float(lines[1]) - 0.906) < 1e-3 and said[1] == "0.906"          # and its coverage


def test_the_api_page_continues_the_readme_example_and_prints_what_it_says():
    """docs/api.md's BoxCP and adaptive blocks, run after the README's PoseCP example."""
    blocks = python_blocks(section(DOCS / "api.md", "## Pose-level API"))
    box, adaptive = (next(b for b in blocks if key in b) for key in ("BoxCP", "AffineSpeedSigma"))
    lines = _run(_pose_example() + box + adaptive)[3:]                   # after the README's three prints
    said = re.findall(r"print\(.*\)\s+# (.*)", box + adaptive)
    assert "rotation_deg=1.131" in lines[0] and "translation=0.03251" in lines[0]
    assert said[0].startswith("rotation_deg=1.131, translation=0.03251 m")
    assert abs(float(lines[1]) - 0.868) < 1e-3 and said[1].startswith("0.868 (the README's ball: 0.906)")
    assert lines[2] == "196 197" and said[2].startswith("196 fitted sigma, 197 calibrated")
    assert abs(float(lines[3]) - 0.924) < 1e-3 and said[3] == "0.924"


def test_the_interval_example_prints_what_it_says():
    code = _python_block(DOCS / "study.md", "## Intervals and verdicts")
    lines = _run(code)
    said = re.findall(r"print\(.*\)\s+# (.*)", code)
    assert lines == said, (lines, said)                  # the comments are the printed values


def _own_estimator_output(gt, est) -> list[str]:
    code = _python_block(CALIBRATE, STEP_BY_STEP)
    code = code.replace('"groundtruth.txt"', repr(str(gt))).replace('"estimate.txt"', repr(str(est)))
    return _run(code)


def test_the_own_estimator_example_aligns_an_orb_slam_estimate_and_says_its_tolerance():
    from helpers import TUM_FR2_EST, TUM_FR2_GT

    code = _python_block(CALIBRATE, STEP_BY_STEP)
    assert "align(pred[cal], true[cal]" in code and "one_to_one=True" in code     # fitted on calibration pairs
    lines = _own_estimator_output(need(TUM_FR2_GT), need(TUM_FR2_EST))
    assert "rotation_deg=1.32" in lines[0] and abs(float(lines[1]) - 0.893) < 1e-3   # as the page says
    assert "1.32 deg / 23 mm, test coverage 0.893" in section(CALIBRATE, STEP_BY_STEP)
    pairing = section(CALIBRATE, "## Pairing and its tolerance")
    assert "evo's is 0.01 s" in pairing and "0.02 s" in pairing
    for number in ("2174", "2223", "2225", "785", "786"):
        assert number in pairing


def test_the_docs_say_what_each_calibrate_warning_means_for_the_guarantee():
    from egocp.calibrate.checks import SPLIT_WARNINGS

    text = section(CALIBRATE, "## What each warning means for the guarantee")
    for split in SPLIT_WARNINGS:
        assert f"`--split {split}`" in text
    for case in ("test files equal to the calibration files", "every score 0", "competing", "swapped"):
        assert case in text
    readme = README.read_text()                     # and the README sends its readers there
    assert "docs/calibrate.md#what-each-warning-means-for-the-guarantee" in readme


def test_the_calibrate_example_runs_and_writes_what_egocp_compare_reads(tmp_path, monkeypatch, capsys):
    from egocp.cli import main

    code = next(b for b in python_blocks(section(CALIBRATE, "## The command")) if "run_calibrate" in b)
    code = code.replace('"est.txt"', repr(str(need(TUM_EST)))).replace('"gt.txt"', repr(str(need(TUM_GT))))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "calibrate.md", "exec"), {})
    n_cal, n_test, rotation, _, coverage = capsys.readouterr().out.split()
    assert int(n_cal) + int(n_test) == 786 and 0.85 <= float(coverage) <= 0.95 and float(rotation) > 0
    assert main(["compare", "region.json", "region.json"]) == 2            # each run once
    capsys.readouterr()
    (tmp_path / "other.json").write_text((tmp_path / "region.json").read_text())
    assert main(["compare", "region.json", "other.json"]) == 0
    assert "test coverage" in capsys.readouterr().out


def _forecast(*args: str) -> list[str]:
    from egocp.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert main(["forecast", *args]) == 0
    return out.getvalue().splitlines()


def test_the_forecast_page_shows_what_egocp_forecast_prints(tmp_path):
    """docs/forecast.md's fr1/xyz run line for line, its `--adaptive speed` quartiles and KITTI 00."""
    from helpers import KITTI_GT

    from docs_text import fenced_blocks

    text = (DOCS / "forecast.md").read_text()
    block = next(b for b in fenced_blocks(text) if b.startswith("$ egocp forecast"))
    command, *shown = block.strip().splitlines()
    assert command == "$ egocp forecast tum_fr1_xyz_groundtruth.txt --horizon 10 --online aci"
    assert shown == _forecast(str(need(TUM_GT)), "--horizon", "10", "--online", "aci")
    rows = [ln.split() for ln in _forecast(str(TUM_GT), "--horizon", "10", "--adaptive", "speed")
            if ln.startswith(("  Q", "  all"))]
    said = re.search(r"quartiles above become ([\d.]+) / ([\d.]+) / ([\d.]+) / ([\d.]+) \(all ([\d.]+)\)", text)
    assert [r[-1] if r[0] == "all" else r[-3] for r in rows] == list(said.groups())
    _forecast(str(need(KITTI_GT)), "--horizon", "10", "--fps", "10", "--w-rot", "balanced", "--online", "aci",
              "--json", str(tmp_path / "kitti.json"))
    s = json.loads((tmp_path / "kitti.json").read_text())
    assert f"{s['region_rotation_deg']:.1f} deg / {s['region_translation']:.2f} m" == "11.8 deg / 1.77 m"
    assert "the region is 11.8 deg / 1.77 m" in text.replace("\n", " ")
    assert f"{s['test_coverage']:.3f} {s['online']['coverage']:.3f}" == "0.895 0.903"
    assert "coverage 0.895, and online ACI covers 0.903" in text.replace("\n", " ")
