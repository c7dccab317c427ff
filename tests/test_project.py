"""The project's own promises: set-up commands, CI entry point, site config, clean notebooks."""

import json
import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_readme_shows_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert "make reproduce" in text and "make test" in text


def test_ci_runs_make_test_and_hides_no_failure():
    text = (ROOT / ".ci" / "run").read_text()
    assert "make test" in text
    assert "set -euo pipefail" in text
    assert "|| true" not in text


def test_torch_is_pinned_and_dependencies_declared():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = meta["dependencies"]
    assert "torch==2.13.0" in deps
    names = {re.split(r"[<>=!\[ ]", d)[0] for d in deps}
    for need in ["numpy", "scipy", "pandas", "matplotlib", "kornia", "opencv-python-headless",
                 "papermill", "ipykernel", "jupyterlab", "tqdm"]:
        assert need in names
    dev = {re.split(r"[<>=!\[ ]", d)[0] for d in meta["optional-dependencies"]["dev"]}
    assert {"pytest", "hypothesis"} <= dev
    assert meta["scripts"]["egocp"] == "egocp.cli:main"


def test_makefile_reinstalls_when_pyproject_changes():
    text = (ROOT / "Makefile").read_text()
    assert re.search(r"^\$\(STAMP\): pyproject\.toml", text, re.M)
    for target in ("test", "reproduce", "bench", "site", "paper"):
        assert re.search(rf"^{target}:", text, re.M), target


def test_quarto_renders_the_static_pages_of_the_clone():
    # the executed notebooks appear only after a reproduction (tests/test_reproduce.py checks them)
    cfg = yaml.safe_load((ROOT / "_quarto.yml").read_text())
    static = [p for p in cfg["project"]["render"] if not p.startswith("results/")]
    assert static == ["index.qmd"] and (ROOT / "index.qmd").is_file()
    assert all(p.startswith("results/notebooks/") for p in cfg["project"]["render"][1:])


def test_notebooks_are_stored_without_outputs():
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        cells = json.loads(nb.read_text())["cells"]
        assert not any(c.get("outputs") for c in cells), f"{nb.name} is committed with outputs"
        assert not any(c.get("execution_count") for c in cells), f"{nb.name} has execution counts"


def test_readme_profile_table_matches_the_profiles():
    from egocp.study.run.profiles import PROFILES

    text = (ROOT / "README.md").read_text()
    for name in ("quick", "default"):
        row = next(line for line in text.splitlines() if line.startswith(f"| `{name}`"))
        prof = PROFILES[name]
        assert f"{prof.frames} frames per participant" in row
        lg = prof.predictor_configs["lightglue"]["anchor_stride"]
        md = prof.predictor_configs["monodepth2"]["anchor_stride"]
        ordinal = {5: "5th", 10: "10th", 30: "30th"}
        assert f"LightGlue on every {ordinal[lg]} frame" in row and f"MonoDepth2 every {ordinal[md]}" in row
