"""The study notebooks 01_gap and 02_geo_vs_euclidean: stored clean, run under papermill on a
small synthetic set, write their tables and figures (and a participant page that leaves the
full-study outputs alone)."""

import time
from pathlib import Path

import nbformat
import pandas as pd
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
GAP, GEO = NOTEBOOKS / "01_gap.ipynb", NOTEBOOKS / "02_geo_vs_euclidean.ipynb"
PIDS = ["P01", "P02", "P06", "P07", "P08", "P10", "P12"]
HORIZONS = [10, 20]
COMMON = ("data", "synthetic_root", "frames", "participants", "predictors", "predictor_configs", "horizons",
          "alpha", "seed", "profile", "cache_dir", "results_dir", "tables_dir", "figures_dir")


def _params(nb) -> str:
    cells = [c for c in nb.cells if c.cell_type == "code" and "parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1
    return cells[0].source


@pytest.mark.parametrize("path", [GAP, GEO], ids=lambda p: p.name)
def test_stored_notebook_is_clean_and_parametrised(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.kernelspec.name == "python3"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in code)
    source = _params(nb)
    for name in COMMON + (("participant",) if path == GAP else ("split_cal", "split_test")):
        assert f"\n{name} =" in "\n" + source, name
    assert 'predictors = ["const-vel", "monodepth2"]' in source
    assert 'profile = "quick"' in source


def test_papermill_reads_every_parameter():
    papermill = pytest.importorskip("papermill")
    for path in (GAP, GEO):
        found = set(papermill.inspect_notebook(str(path)))
        assert set(COMMON) <= found, sorted(set(COMMON) - found)


def _body_rows(tex: str) -> list[list[str]]:
    lines = tex.splitlines()
    body = lines[lines.index(r"\midrule") + 1: lines.index(r"\bottomrule")]
    return [ln.removesuffix(r" \\").split(" & ") for ln in body if ln != r"\midrule"]


def _errors(nb) -> list:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]


def _tagged_text(nb, tag) -> str:
    cells = [c for c in nb.cells if tag in c.metadata.get("tags", [])]
    assert len(cells) == 1
    return "".join(o.data.get("text/plain", "") for o in cells[0].outputs if o.output_type == "execute_result")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Run 01_gap (all 7 participants), 02_geo_vs_euclidean, then 01_gap for P07 only."""
    papermill = pytest.importorskip("papermill")
    tmp = tmp_path_factory.mktemp("study")
    dirs = {name: tmp / name for name in ("results", "tables", "figures", "cache")}
    base = {"synthetic_root": str(tmp / "synthetic"), "frames": 600, "participants": PIDS,
            "predictors": ["const-vel"], "horizons": HORIZONS, "cache_dir": str(dirs["cache"]),
            "results_dir": str(dirs["results"]), "tables_dir": str(dirs["tables"]),
            "figures_dir": str(dirs["figures"])}
    out, seconds = {}, {}
    runs = [("gap", GAP, {}),
            ("geo", GEO, {"predictors": ["const-vel", "no-such-predictor"]}),   # reported and skipped
            ("page", GAP, {"participant": "P07"})]
    for key, path, extra in runs:
        if key == "page":  # the full study's outputs before the participant page runs
            dirs["before"] = {p.name: p.read_bytes() for p in dirs["results"].glob("*.csv")}
            dirs["before"].update({p.name: p.read_bytes() for p in dirs["tables"].glob("*.tex")})
        t0 = time.perf_counter()
        papermill.execute_notebook(str(path), str(tmp / f"{key}.ipynb"), cwd=str(NOTEBOOKS),
                                   progress_bar=False, parameters={**base, **extra})
        seconds[key] = time.perf_counter() - t0
        out[key] = nbformat.read(tmp / f"{key}.ipynb", as_version=4)
    return {"nb": out, "seconds": seconds, **dirs}


@pytest.mark.slow
def test_gap_notebook_runs_and_writes_table1(study):
    nb = study["nb"]["gap"]
    assert not _errors(nb)
    gap = pd.read_csv(study["results"] / "gap.csv")
    assert len(gap) == len(PIDS) * len(HORIZONS)
    assert sorted(gap.participant.unique()) == PIDS
    assert set(gap.predictor) == {"const-vel"} and sorted(gap.k.unique()) == HORIZONS
    assert {"backend", "n_cal", "n_test", "coverage", "q4_own", "q4_identity", "q4_displacement"} <= set(gap.columns)
    assert (gap.q4_own - gap.q4_identity).abs().max() < 0.02      # the identity, up to quartile rounding

    tex = (study["tables"] / "table1_gap.tex").read_text()
    rows = _body_rows(tex)
    assert [r[0] for r in rows] == PIDS + ["Mean"]
    assert all(len(r) == 1 + len(HORIZONS) for r in rows)
    assert "const-vel" in tex and r"\toprule" in tex

    text = _tagged_text(nb, "table1")
    assert all(pid in text for pid in PIDS) and "Mean" in text

    figures = {p.stem for p in study["figures"].glob("*.png")}
    for name in ("gap_coverage", "gap_q4_identity", "gap_motion_groups", "gap_displacement_quartiles",
                 "gap_P07_quartiles", "gap_P07_scores", "gap_P07_trajectory"):
        assert name in figures, name
        assert (study["figures"] / f"{name}.pdf").is_file()
    if (NOTEBOOKS.parent / "data" / "paper_reported.csv").is_file():
        assert "gap_reported_vs_reproduced" in figures
        assert (study["results"] / "gap_vs_reported.csv").is_file()
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
    assert len(images) >= 7


@pytest.mark.slow
def test_geo_notebook_runs_and_writes_table2(study):
    nb = study["nb"]["geo"]
    assert not _errors(nb)
    streams = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                      if o.output_type == "stream")
    assert "predictor 'no-such-predictor' skipped" in streams
    geo = pd.read_csv(study["results"] / "geo_vs_euclidean.csv")
    assert len(geo) == len(HORIZONS) * 3
    assert set(geo.score) == {"geodesic", "chordal", "vector"}
    assert (geo[geo.score == "geodesic"].overlap_with_geodesic == 1.0).all()
    assert (geo.n_test > geo.n_cal).all()                       # two test participants, one calibration
    overlap = pd.read_csv(study["results"] / "geo_overlap.csv")
    assert sorted(overlap.participant.unique()) == PIDS
    assert (overlap.overlap_rotation_only > 0.99).all()          # chordal is monotone in the angle

    rows = _body_rows((study["tables"] / "table2_geo_vs_euclidean.tex").read_text())
    assert [r[1] for r in rows] == ["Geodesic", "Chordal", "Raw vector"]
    assert all(len(r) == 2 + 3 * len(HORIZONS) for r in rows)
    for name in ("geo_overlap", "geo_displacement_quartiles"):
        assert (study["figures"] / f"{name}.png").is_file() and (study["figures"] / f"{name}.pdf").is_file()


@pytest.mark.slow
def test_participant_page_writes_its_own_files(study):
    nb = study["nb"]["page"]
    assert not _errors(nb)
    page = pd.read_csv(study["results"] / "gap_P07.csv")
    assert set(page.participant) == {"P07"} and len(page) == len(HORIZONS)
    full = pd.read_csv(study["results"] / "gap.csv")
    pd.testing.assert_frame_equal(page.reset_index(drop=True),
                                  full[full.participant == "P07"].reset_index(drop=True))
    assert [r[0] for r in _body_rows((study["tables"] / "table1_gap_P07.tex").read_text())] == ["P07", "Mean"]
    for name in ("gap_P07_quartiles", "gap_P07_scores", "gap_P07_trajectory", "gap_coverage_P07"):
        assert (study["figures"] / f"{name}.png").is_file(), name
    for name, content in study["before"].items():   # the full study's CSV and TeX are untouched
        assert (study["results"] / name).is_file() or (study["tables"] / name).is_file()
        current = study["results"] / name if (study["results"] / name).is_file() else study["tables"] / name
        assert current.read_bytes() == content, name


@pytest.mark.slow
def test_study_notebooks_are_quick(study):
    assert sum(study["seconds"].values()) < 120, study["seconds"]
