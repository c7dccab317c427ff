"""The README's examples run as written on the real fr1/xyz pair and split at random."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

from helpers import TUM_EST, TUM_GT, need

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_block(heading: str) -> str:
    text = README.read_text()
    section = text[text.index(heading):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_own_estimator_example_runs_on_a_random_split():
    code = _python_block("## Use it on your own estimator")
    assert "permutation" in code and "[: len(scores) // 2]" not in code   # no time split in the example
    code = code.replace('"groundtruth.txt"', repr(str(need(TUM_GT)))).replace('"estimate.txt"', repr(str(TUM_EST)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    coverage = float(out.getvalue().strip().splitlines()[-1])
    assert 0.85 <= coverage <= 0.95


def test_the_pose_level_example_runs_and_prints_what_it_says():
    code = _python_block("## Pose-level API")
    code = (code.replace('"tum_fr1_xyz_rgbdslam_estimate.txt"', repr(str(need(TUM_EST))))
            .replace('"tum_fr1_xyz_groundtruth.txt"', repr(str(need(TUM_GT)))))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().strip().splitlines()
    assert "rotation_deg=1.3" in lines[0]             # the README's comment: 1.39 deg, 0.040 m
    assert abs(float(lines[1]) - 0.906) < 1e-3        # and its coverage


def test_the_interval_example_prints_what_it_says():
    code = _python_block("### Intervals and verdicts")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().strip().splitlines()
    said = re.findall(r"print\(.*\)\s+# (.*)", code)
    assert lines == said, (lines, said)                  # the comments are the printed values


def _own_estimator_output(gt, est) -> list[str]:
    code = _python_block("## Use it on your own estimator")
    code = code.replace('"groundtruth.txt"', repr(str(gt))).replace('"estimate.txt"', repr(str(est)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    return out.getvalue().strip().splitlines()


def test_the_own_estimator_example_aligns_an_orb_slam_estimate_and_says_its_tolerance():
    from helpers import TUM_FR2_EST, TUM_FR2_GT

    code = _python_block("## Use it on your own estimator")
    assert "align(pred[cal], true[cal]" in code and "one_to_one=True" in code     # fitted on calibration pairs
    lines = _own_estimator_output(need(TUM_FR2_GT), need(TUM_FR2_EST))
    assert "rotation_deg=1.32" in lines[0] and abs(float(lines[1]) - 0.893) < 1e-3   # as the README says
    text = README.read_text()
    section = text[text.index("## Use it on your own estimator"):text.index("## Pose-level API")]
    assert "evo's is 0.01 s" in section and "0.02 s" in section
    for number in ("2174", "2223", "2225", "785", "786"):
        assert number in section


def test_the_readme_says_what_each_calibrate_warning_means_for_the_guarantee():
    from egocp.calibrate.checks import SPLIT_WARNINGS

    text = README.read_text()
    section = text[text.index("What each warning means for the guarantee"):text.index("## Pose-level API")]
    for split in SPLIT_WARNINGS:
        assert f"`--split {split}`" in section
    for case in ("test files equal to the calibration files", "every score 0", "competing", "swapped"):
        assert case in section


def test_the_calibrate_example_runs_and_writes_what_egocp_compare_reads(tmp_path, monkeypatch, capsys):
    from egocp.cli import main

    text = README.read_text()
    section = text[text.index("## Use it on your own estimator"):text.index("## Pose-level API")]
    code = next(b for b in re.findall(r"```python\n(.*?)```", section, re.S) if "run_calibrate" in b)
    code = code.replace('"est.txt"', repr(str(need(TUM_EST)))).replace('"gt.txt"', repr(str(need(TUM_GT))))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    n_cal, n_test, rotation, _, coverage = capsys.readouterr().out.split()
    assert int(n_cal) + int(n_test) == 786 and 0.85 <= float(coverage) <= 0.95 and float(rotation) > 0
    assert main(["compare", "region.json", "region.json"]) == 2            # each run once
    capsys.readouterr()
    (tmp_path / "other.json").write_text((tmp_path / "region.json").read_text())
    assert main(["compare", "region.json", "other.json"]) == 0
    assert "test coverage" in capsys.readouterr().out

