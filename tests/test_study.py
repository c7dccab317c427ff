"""egocp.study.notebook: the plumbing the study notebooks share (lists from papermill strings, paths,
pages that ask the study's graph for what they read and write nothing where it is current)."""

from pathlib import Path

import pytest

from egocp.data.synthetic import read_metadata
from egocp.study.anchors import prediction_overview
from egocp.study.notebook import as_list, notebook_resolver
from egocp.study.run.pipeline import ensure_synthetic


def test_as_list_accepts_papermill_strings_and_lists():
    assert as_list(None) is None
    assert as_list("P01,P07") == ["P01", "P07"] and as_list(["P01", " P07"]) == ["P01", "P07"]
    assert as_list("10, 20", int) == [10, 20] and as_list(30, int) == [30]


def test_relative_paths_are_taken_from_the_notebooks_folder(tmp_path, monkeypatch):
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "notebooks" / "01_gap.ipynb").write_text("{}")
    monkeypatch.chdir(tmp_path)                       # run from the repository root
    resolve = notebook_resolver("01_gap.ipynb")
    assert resolve("../results") == (tmp_path / "results").resolve()
    assert resolve(tmp_path / "x") == tmp_path / "x"
    monkeypatch.chdir(tmp_path / "notebooks")         # as papermill runs it
    assert notebook_resolver("01_gap.ipynb")("../results") == (tmp_path / "results").resolve()


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from egocp.data import load_epic_fields

    root = ensure_synthetic(tmp_path_factory.mktemp("study") / "synthetic", ["P02", "P07"], 400, seed=0)
    return root, load_epic_fields(root, progress=False)


def test_missing_participants_are_generated_and_the_rest_reused(small):
    root, dataset = small
    assert sorted(dataset) == ["P02", "P07"]
    said = []
    ensure_synthetic(root, ["P07", "P10"], 400, seed=0, log=said.append)
    assert said == [f"generating synthetic participants P10 (400 frames each, seed 0) under {root}"]
    assert sorted(read_metadata(root)["participants"]) == ["P02", "P07", "P10"]
    said.clear()
    ensure_synthetic(root, ["P02", "P07", "P10"], 400, seed=0, log=said.append)
    assert said == []                                   # nothing missing: nothing made


def test_prediction_overview_counts_the_anchors_of_the_participants_asked_for(small, tmp_path):
    from egocp.predictors import predict_dataset

    _, dataset = small
    predictions = {"const-vel": predict_dataset(dataset, "const-vel", [10, 20], cache_dir=tmp_path, workers=1,
                                                progress=False)}
    overview = prediction_overview(predictions, [10, 20], participants=["P07"])
    assert list(overview.k) == [10, 20] and (overview.backend == "const-vel").all()
    n07 = sum(len(p) for (vid, k), p in predictions["const-vel"].items() if vid.startswith("P07") and k == 10)
    assert overview.anchors.iloc[0] == n07 and (overview.fallback == 0).all()


# --- the pages read the stored spine ------------------------------------------------------

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
#: What only the stages compute: a notebook that calls one of these predicts, trains or embeds.
COMPUTES = ("run_predictors", "predict_dataset", "get_predictor", "study_anchors", "anchor_table(", "study_inputs",
            "fit_models_by_predictor", "fit_difficulty_models", "fit_other_backbones", "make_backbone",
            "adaptive_study", "adaptive_regions", "transfer_checks", "stage1_quality", "import torch")


#: What writes a file: a notebook calls none of these (the stages write; a page displays).
WRITES = ("write_csv", "to_csv", "to_parquet", "savefig", "save_figure", "latex_macros", "write_text", "table1_latex",
          "table2_latex", "write_table3s", "atomic_write", "open(", ".write(")


def _code(path: Path) -> str:
    import nbformat

    nb = nbformat.read(path, as_version=4)
    return "\n".join(c.source for c in nb.cells if c.cell_type == "code")


@pytest.mark.parametrize("name", ["00_data", "01_gap", "02_geo_vs_euclidean", "03_adaptive", "index"])
def test_no_notebook_predicts_trains_or_embeds_and_each_is_short(name):
    code = _code(NOTEBOOKS / f"{name}.ipynb")
    assert [c for c in COMPUTES if c in code] == []
    writes = [w for w in WRITES if w in code]
    assert writes == [], f"{name} writes files ({writes}): every file comes from a stage"
    lines = [ln for ln in code.splitlines() if ln.strip() and not ln.strip().startswith(("#", "%"))]
    assert len(lines) <= 120, f"{name}: {len(lines)} code lines"


@pytest.fixture
def tiny_profile(monkeypatch):
    """The quick profile cut to const-vel at k = 10 on P02 and P07 (the data stage makes only those)."""
    import dataclasses

    from egocp.study.run import pipeline, profiles

    tiny = dataclasses.replace(profiles.PROFILES["quick"], frames=400, predictor_configs={"const-vel": {}},
                               horizons=(10,))
    monkeypatch.setitem(profiles.PROFILES, "quick", tiny)
    monkeypatch.setattr(pipeline, "STUDY_PARTICIPANTS", ("P02", "P07"))
    return tiny


def _page_kw(base):
    return dict(data="synthetic", participants=["P02", "P07"], profile="quick", results_dir=str(base / "results"),
                workers=1)


def test_a_page_without_a_stored_run_asks_the_graph_which_stores_the_spine(tiny_profile, tmp_path):
    from egocp.study.notebook import open_study

    page = open_study("01_gap.ipynb", **_page_kw(tmp_path))
    assert page.ran == ["models", "data", "predictions"] and "computed now" in page.anchors_source
    assert (tmp_path / "results" / "anchors.parquet").is_file()
    assert page.root == str(tmp_path / "data" / "synthetic" / "quick")    # beside the results, as reproduce makes it
    assert page.participants == ["P02", "P07"] and page.predictors == ["const-vel"]
    assert page.synthetic and page.unit_mm == 0.5 and page.score_unit == "scene units of 0.5 mm"
    assert page.length == (0.5e-3, "m") and page.labels == {"const-vel": "Const-vel"}
    assert set(page.anchors.k) == {10} and page.describe().splitlines()[1].startswith("per-anchor table: ")
    assert sorted(page.dataset) == ["P02", "P07"]


def test_a_page_reads_the_stored_stages_and_writes_nothing_where_they_are_current(tiny_profile, tmp_path, monkeypatch):
    import pandas as pd

    from egocp import predictors
    from egocp.study import notebook

    kw = _page_kw(tmp_path)
    first = notebook.open_study("01_gap.ipynb", needs=("table1",), **kw)
    assert first.ran == ["models", "data", "predictions", "table1"]
    files = {p: p.stat().st_mtime_ns for p in (tmp_path / "results").rglob("*") if p.is_file()}

    def no_predictions(*args, **kwargs):
        raise AssertionError("the page predicted although the stored stages hold what it shows")

    with monkeypatch.context() as m:
        m.setattr(predictors, "predict_dataset", no_predictions)
        again = notebook.open_study("01_gap.ipynb", needs=("table1",), **kw)
        assert again.ran == [] and again.anchors_source == f"read from {tmp_path / 'results' / 'anchors.parquet'}"
        pd.testing.assert_frame_equal(again.anchors, first.anchors)
        assert {p: p.stat().st_mtime_ns for p in (tmp_path / "results").rglob("*") if p.is_file()} == files
        one = notebook.open_study("01_gap.ipynb", **{**kw, "participants": ["P07"]})
        assert one.participants == ["P07"] and set(one.anchors.participant) == {"P07"}
        assert set(one.table("gap.csv").participant) == {"P07"}
    # a horizon the stored stages lack: they are not current, and run again
    other = notebook.open_study("01_gap.ipynb", **{**kw, "horizons": [10, 20]})
    assert other.ran == ["predictions"] and set(other.anchors.k) == {10, 20}


def test_the_adaptive_stage_knows_its_anchor_table_again_after_a_rerun_from_the_cache(tmp_path):
    """A rerun loads the predictions from the cache and writes the per-anchor table again: the
    adaptive stage must still recognise it (it is reused only where the table is the same)."""
    from egocp.predictors import predict_dataset
    from egocp.study.anchors import anchor_table, write_anchor_table
    from egocp.study.run.adaptive import _digest

    from egocp.data import load_epic_fields

    root = ensure_synthetic(tmp_path / "synthetic", ["P02"], 300, seed=0)
    dataset, meta = load_epic_fields(root, progress=False), read_metadata(root)
    digests = []
    for attempt in range(2):   # computed, then read back from the cache
        preds = {"const-vel": predict_dataset(dataset, "const-vel", [10], cache_dir=tmp_path / "cache", workers=1,
                                              progress=False)}
        path = write_anchor_table(anchor_table(dataset, preds, ks=[10], meta=meta), tmp_path / f"a{attempt}.parquet",
                                  preds)
        digests.append(_digest(path))
    assert digests[0] == digests[1] and digests[0] is not None
    assert _digest(tmp_path / "missing.parquet") is None
    # a parallel run collects the predictions in the order its workers finish: same digest
    table = anchor_table(dataset, preds, ks=[10], meta=meta)
    backwards = {"const-vel": dict(reversed(list(preds["const-vel"].items())))}
    assert list(backwards["const-vel"]) != list(preds["const-vel"])
    assert _digest(write_anchor_table(table, tmp_path / "b.parquet", backwards)) == digests[0]
