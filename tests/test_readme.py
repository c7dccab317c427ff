"""The README is a short page for users: at most 250 lines, every link into docs/ resolves, and
every number it quotes is checked here (or by the test named beside it) against what the code
does or prints."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
import tomllib

import numpy as np
import pytest

from docs_text import DOCS, README, ROOT, fenced_blocks, section
from helpers import REAL, TUM_FR2_EST, TUM_FR2_GT, need

QUEST_EST, QUEST_GT = REAL / "quest2_traj1_estimate.txt", REAL / "quest_traj1_groundtruth.txt"


def test_the_readme_is_at_most_250_lines():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= 250, f"README.md has {n} lines; move detail into docs/"


# --- links -------------------------------------------------------------------------------------

def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#+ (.*)$", text, re.M)}


def _links(path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return [t for t in re.findall(r"\]\(([^)\s]+)\)", text) if "://" not in t and not t.startswith("mailto:")]


def test_every_docs_link_of_the_readme_resolves_to_a_file():
    links = [t for t in _links(README) if t.split("#")[0].startswith("docs/")]
    assert {t.split("#")[0] for t in links} >= {"docs/calibrate.md", "docs/forecast.md", "docs/api.md",
                                               "docs/study.md", "docs/benchmarks.md", "docs/architecture.md"}
    for target in links:
        file, _, anchor = target.partition("#")
        assert file.endswith(".md") and (ROOT / file).is_file(), f"README.md links {target}: no such file"
        if anchor:
            assert anchor in _anchors(ROOT / file), f"README.md links {target}: no such heading in {file}"


def test_every_link_between_the_docs_pages_resolves():
    for page in sorted(DOCS.glob("*.md")):
        for target in _links(page):
            file, _, anchor = target.partition("#")
            dest = (page.parent / file).resolve() if file else page
            assert dest.is_file(), f"docs/{page.name} links {target}: no such file"
            if anchor and dest.suffix == ".md":
                assert anchor in _anchors(dest), f"docs/{page.name} links {target}: no such heading"


# --- the numbers the README quotes -------------------------------------------------------------

def _prose_numbers() -> set[str]:
    """Numbers outside the README's code blocks with a decimal point, a percent sign or 3+ digits.

    The code blocks' numbers are checked by the tests that run them: the Quest 2 output below, the
    PoseCP example in test_readme_examples.py; the profile table's strides in test_project.py."""
    text = re.sub(r"```.*?```", "", README.read_text(encoding="utf-8"), flags=re.S)
    found = re.findall(r"(?<![\w.])\d+(?:\.\d+)*%?", text)
    return {n for n in found if "." in n or n.endswith("%") or len(n) >= 3}


def test_every_number_the_readme_quotes_is_one_this_test_checks():
    from egocp.calibrate import CalibrateOptions
    from egocp.study.run.profiles import PROFILES

    checked = {"0.02", "0.01", "0.1", "90%", "95%", "2.13.0", "3.11", "3.13", "600", "3000", "20000", "56000"}
    assert _prose_numbers() <= checked, f"README numbers no test checks: {sorted(_prose_numbers() - checked)}"
    defaults = {f: CalibrateOptions.__dataclass_fields__[f].default
                for f in ("max_diff", "alpha", "difficulty_window", "cal_fraction")}
    assert defaults == {"max_diff": 0.02, "alpha": 0.1, "difficulty_window": 0.1, "cal_fraction": 0.5}
    text = README.read_text(encoding="utf-8")
    assert "default 0.02 s (evo's is 0.01 s)" in text                       # evo_ape's --t_max_diff default
    assert "over the 0.1 s before each frame" in text and "covers 90% of" in text   # 1 - alpha, alpha = 0.1
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["requires-python"] == ">=3.11,<3.14" and "3.13" in (ROOT / ".ci" / "core_only").read_text()
    assert "torch==2.13.0" in meta["optional-dependencies"]["vision"] and "`torch` 2.13.0" in text
    assert (PROFILES["quick"].frames, PROFILES["default"].frames, PROFILES["full"].frames) == (600, 3000, 20000)
    full = next(line for line in text.splitlines() if line.startswith("| `full`"))
    assert "20000 frames (P01: 56000)" in full and PROFILES["full"].frames_overrides == {"P01": 56000}
    assert PROFILES["full"].predictor_configs["lightglue"].get("anchor_stride", 1) == 1   # "every frame"
    quick = next(line for line in text.splitlines() if line.startswith("| `quick`"))
    assert f"a page of its own for {', '.join(PROFILES['quick'].participant_pages)} " in quick


def test_the_readme_quest_output_is_what_egocp_calibrate_prints():
    """Every line of the README's example output, apart from the command and the elision, is a
    line that command prints, the conditional-coverage table and its 95% intervals included."""
    from egocp.cli import main

    est, gt = need(QUEST_EST), need(QUEST_GT)
    block = next(b for b in fenced_blocks(section(README, "### From the shell")) if b.startswith("$ egocp calibrate"))
    command, *shown = block.strip().splitlines()
    assert command.split()[1:] == ["egocp", "calibrate", "--cal-est", est.name, "--cal-gt", gt.name, "--align", "se3"]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--align", "se3"]) == 0
    printed = out.getvalue().splitlines()
    for line in shown:
        if line != "...":
            assert line in printed, line
    assert any(line.startswith("quartile ") for line in shown) and "95% block-bootstrap intervals" in block
    assert "the region under-covers the fastest frames: see --adaptive" in err.getvalue()   # the warning quoted
    assert "evo's default tolerance is 0.01 s" in block


# --- the balanced rotation weight (docs/calibrate.md) ------------------------------------------

def test_the_balanced_weight_quoted_for_fr2_desk_is_what_the_tool_prints_and_l_squared(tmp_path):
    """`--align sim3 --w-rot balanced` on fr2/desk: the figure docs/calibrate.md quotes is the
    weight egocp prints, and that weight is l^2 of the aligned calibration pairs (l = median
    centre error / median rotation angle)."""
    from egocp.cli import main

    est, gt = need(TUM_FR2_EST), need(TUM_FR2_GT)
    text = section(DOCS / "calibrate.md", "## Alignment and weights")
    m = re.search(r"`--align sim3 --w-rot balanced` on fr2/desk: ([\d.]+), `l` = ([\d.]+) m per\s+radian, "
                  r"so 1 deg weighs as ([\d.]+) mm", text)
    assert m, "docs/calibrate.md no longer quotes the balanced weight on fr2/desk"
    quoted_w, quoted_l, quoted_mm = m.groups()
    assert "0.0826" not in text                                           # the stale figure
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main(["calibrate", "--cal-est", str(est), "--cal-gt", str(gt), "--align", "sim3", "--w-rot", "balanced",
                   "--json", str(tmp_path / "s.json"), "--per-frame", str(tmp_path / "f.csv")])
    assert rc == 0
    w = json.loads((tmp_path / "s.json").read_text())["w_rot"]
    line = next(s for s in out.getvalue().splitlines() if s.startswith("weights: "))
    assert f"w_rot = {w:.6g} " in line and f"l = {quoted_l} metres per radian" in line, line
    assert quoted_w == f"{w:.4f}"
    with open(tmp_path / "f.csv", newline="") as fh:
        cal = [r for r in csv.DictReader(fh) if r["set"] == "cal"]
    centre = np.array([float(r["centre_error"]) for r in cal])
    angle = np.radians([float(r["rotation_error_deg"]) for r in cal])
    ell = np.median(centre) / np.median(angle)
    assert w == pytest.approx(ell ** 2, rel=1e-9)
    assert quoted_l == f"{ell:.4f}" and quoted_mm == f"{ell * np.radians(1.0) * 1000:.1f}"
