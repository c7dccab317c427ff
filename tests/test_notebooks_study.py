"""The study notebooks 01_gap and 02_geo_vs_euclidean: stored clean and parametrised; as the quick
reproduction executed them, they showed the tables and figures of the stages they read, and wrote
none (participant pages included)."""

import re
from pathlib import Path

import nbformat
import pandas as pd
import pytest

from helpers import notebook_errors, stored_parameters_source

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
GAP, GEO = NOTEBOOKS / "01_gap.ipynb", NOTEBOOKS / "02_geo_vs_euclidean.ipynb"
PIDS = [f"P{i:02d}" for i in range(1, 13)]
PREDICTORS = ["const-vel", "lightglue", "monodepth2"]
HORIZONS = [10, 20, 30]
COMMON = ("data", "synthetic_root", "frames", "participants", "predictors", "predictor_configs", "horizons",
          "alpha", "seed", "profile", "results_dir")


@pytest.mark.parametrize("path", [GAP, GEO], ids=lambda p: p.name)
def test_stored_notebook_is_clean_and_parametrised(path):
    source = stored_parameters_source(path)
    for name in COMMON + (("participant",) if path == GAP else ("split_cal", "split_test")):
        assert f"\n{name} =" in "\n" + source, name
    assert "predictors = None" in source and "predictor_configs = None" in source   # the profile's
    assert 'profile = "default"' in source


def test_papermill_reads_every_parameter():
    papermill = pytest.importorskip("papermill")
    for path in (GAP, GEO):
        found = set(papermill.inspect_notebook(str(path)))
        assert set(COMMON) <= found, sorted(set(COMMON) - found)


def _body_rows(tex: str) -> list[list[str]]:
    lines = tex.splitlines()
    body = lines[lines.index(r"\midrule") + 1: lines.index(r"\bottomrule")]
    return [ln.removesuffix(r" \\").split(" & ") for ln in body if ln != r"\midrule"]


def _tagged_text(nb, tag) -> str:
    cells = [c for c in nb.cells if tag in c.metadata.get("tags", [])]
    assert len(cells) == 1
    return "".join(o.data.get("text/plain", "") for o in cells[0].outputs if o.output_type == "execute_result")


@pytest.fixture(scope="module")
def study(quick_study):
    """The notebooks as `egocp reproduce --profile quick` executed them (all 12 participants,
    const-vel, LightGlue and MonoDepth2, k = 10, 20, 30), then a P07 page."""
    pages = quick_study["pages"]
    nb = {key: nbformat.read(pages / name, as_version=4)
          for key, name in (("gap", "01_gap.ipynb"), ("geo", "02_geo_vs_euclidean.ipynb"), ("page", "gap/P07.ipynb"))}
    return {"nb": nb, **{k: quick_study[k] for k in ("results", "tables", "figures", "pages")}}


@pytest.mark.slow
def test_gap_notebook_shows_table1_as_its_stage_wrote_it(study):
    nb = study["nb"]["gap"]
    assert not notebook_errors(nb)
    gap = pd.read_csv(study["results"] / "gap.csv")
    assert len(gap) == len(PIDS) * len(PREDICTORS) * len(HORIZONS)
    assert sorted(gap.participant.unique()) == PIDS
    assert sorted(gap.predictor.unique()) == PREDICTORS and sorted(gap.k.unique()) == HORIZONS
    assert {"backend", "n_cal", "n_test", "coverage", "q4_own", "q4_identity", "q4_displacement"} <= set(gap.columns)
    cv = gap[gap.predictor == "const-vel"]                        # const-vel: every anchor, hundreds per half
    assert (cv.q4_own - cv.q4_identity).abs().max() < 0.02        # the identity, up to quartile rounding

    tex = (study["tables"] / "table1_gap.tex").read_text()
    rows = _body_rows(tex)
    assert [r[0] for r in rows] == PIDS + ["Mean"]
    assert all(len(r) == 1 + len(PREDICTORS) * len(HORIZONS) for r in rows)
    assert "const-vel" in tex and r"\toprule" in tex

    text = _tagged_text(nb, "table1")
    assert all(pid in text for pid in PIDS) and "Mean" in text

    figures = {p.stem for p in study["figures"].glob("*.png")}
    for name in ("gap_q4_identity", "gap_displacement_quartiles"):        # the paper's, from the figures stage
        assert name in figures, name
        assert (study["figures"] / f"{name}.pdf").is_file()
    assert not figures & {"gap_coverage", "gap_motion_groups", "gap_example_P07_scores"}   # page figures: inline
    if (NOTEBOOKS.parent / "data" / "paper_reported.csv").is_file():
        assert (study["results"] / "gap_vs_reported.csv").is_file()
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
    assert len(images) >= 7


@pytest.mark.slow
def test_geo_notebook_shows_table2_as_its_stage_wrote_it(study):
    nb = study["nb"]["geo"]
    assert not notebook_errors(nb)
    geo = pd.read_csv(study["results"] / "geo_vs_euclidean.csv")
    assert len(geo) == len(PREDICTORS) * len(HORIZONS) * 4
    assert set(geo.score) == {"geodesic", "balanced", "chordal", "vector"}
    cv = geo[geo.predictor == "const-vel"].set_index("score")
    assert (cv.loc["geodesic", "radius_deg"] == 180.0).all() and (cv.loc["balanced", "radius_deg"] < 180.0).all()
    assert (geo[geo.score == "geodesic"].overlap_with_geodesic == 1.0).all()
    assert (geo.n_test > geo.n_cal).all()                       # two test participants, one calibration
    overlap = pd.read_csv(study["results"] / "geo_overlap.csv")
    assert sorted(overlap.participant.unique()) == PIDS
    cv = overlap[overlap.predictor == "const-vel"]
    assert (cv.overlap_rotation_only > 0.99).all()               # chordal is monotone in the angle

    rows = _body_rows((study["tables"] / "table2_geo_vs_euclidean.tex").read_text())
    assert [r[1] for r in rows] == ["Geodesic", "Geodesic, balanced", "Chordal", "Raw vector"] * len(PREDICTORS)
    assert all(len(r) == 2 + 5 * len(HORIZONS) for r in rows)     # Cov., Q4, Overlap, Rot., Trans. per k
    assert (study["figures"] / "geo_overlap.png").is_file() and (study["figures"] / "geo_overlap.pdf").is_file()


@pytest.mark.slow
def test_a_participant_page_shows_its_rows_of_table1_and_writes_nothing(study):
    nb = study["nb"]["page"]
    assert not notebook_errors(nb)
    text = _tagged_text(nb, "table1")
    assert "P07" in text and "Mean" in text and not [p for p in PIDS if p != "P07" and p in text]
    full = pd.read_csv(study["results"] / "gap.csv")
    assert sorted(full.participant.unique()) == PIDS
    # nothing of a participant's own: every file under results/ and paper/ is a stage's
    own = [f.name for folder in ("results", "tables", "figures") for f in study[folder].iterdir()
           if re.search(r"P\d\d", f.name)]
    assert own == []
