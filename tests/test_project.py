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


def _names(deps) -> set:
    return {re.split(r"[<>=!\[ ]", d)[0] for d in deps}


def test_the_core_needs_numpy_and_scipy_only_and_the_rest_is_extras():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert _names(meta["dependencies"]) == {"numpy", "scipy"}
    extras = meta["optional-dependencies"]
    assert "torch==2.13.0" in extras["vision"]
    assert {"matplotlib"} <= _names(extras["plot"]) and {"scikit-learn"} <= _names(extras["learn"])
    assert {"distributed"} <= _names(extras["cluster"])
    study = _names(extras["study"])
    for need in ["pandas", "pyarrow", "papermill", "ipykernel", "jupyterlab", "tqdm", "pyyaml"]:
        assert need in study, need
    assert "egocp[plot,learn,vision,cluster]" in extras["study"]
    assert {"pytest", "hypothesis"} <= _names(extras["dev"])
    assert meta["scripts"]["egocp"] == "egocp.cli:main"


def test_the_constraints_pin_every_package_the_study_declares():
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not pinned with =="
            pins[name.lower().replace("_", "-")] = version
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = _names(meta["dependencies"]) | {n for e in meta["optional-dependencies"].values() for n in _names(e)}
    missing = {n for n in declared if n != "egocp" and n.lower().replace("_", "-") not in pins}
    assert not missing, f"constraints.txt lacks {sorted(missing)}"
    assert pins["torch"] == "2.13.0"


def test_makefile_installs_the_study_from_the_constraints():
    text = (ROOT / "Makefile").read_text()
    assert "-c constraints.txt" in text and '".[study,dev]"' in text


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
        ordinal = {5: "5th", 10: "10th", 20: "20th", 30: "30th"}
        assert f"LightGlue on every {ordinal[lg]} frame" in row and f"MonoDepth2 every {ordinal[md]}" in row
