"""egocp.study.notebook: the plumbing the study notebooks share (lists from papermill strings, paths,
data loading, predictor runs that skip and report what cannot be built)."""

from pathlib import Path

import pytest

from egocp.data.synthetic import read_metadata
from egocp.study.notebook import as_list, load_study_data, notebook_resolver, prediction_overview, run_predictors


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
    root = tmp_path_factory.mktemp("study") / "synthetic"
    return load_study_data("synthetic", root, ["P02", "P07"], 400, seed=0)


def test_missing_participants_are_generated_and_the_rest_reused(small, capsys):
    root, dataset, meta = small
    assert sorted(dataset) == ["P02", "P07"] and meta is not None
    root2, more, _ = load_study_data("synthetic", root, ["P07", "P10"], 400, seed=0)
    assert "generating synthetic participants P10 (400 frames each" in capsys.readouterr().out
    assert sorted(more) == ["P07", "P10"] and sorted(read_metadata(root)["participants"]) == ["P02", "P07", "P10"]
    _, again, _ = load_study_data("synthetic", root, ["P02"], 3000, seed=0)   # another length: said, not redone
    assert "not [3000]" in capsys.readouterr().out and again["P02"].n_frames == dataset["P02"].n_frames


def test_a_predictor_that_cannot_be_built_is_skipped_and_reported(small, tmp_path, capsys):
    _, dataset, _ = small
    predictions, failed = run_predictors(dataset, ["const-vel", "no-such-predictor"], None, [10, 20],
                                         cache_dir=tmp_path, workers=1)
    assert list(predictions) == ["const-vel"] and list(failed) == ["no-such-predictor"]
    assert "predictor 'no-such-predictor' skipped" in capsys.readouterr().out
    overview = prediction_overview(predictions, [10, 20], participants=["P07"])
    assert list(overview.k) == [10, 20] and (overview.backend == "const-vel").all()
    n07 = sum(len(p) for (vid, k), p in predictions["const-vel"].items() if vid.startswith("P07") and k == 10)
    assert overview.anchors.iloc[0] == n07 and (overview.fallback == 0).all()
    with pytest.raises(RuntimeError, match="no predictor could run"):
        run_predictors(dataset, ["no-such-predictor"], None, [10], cache_dir=None, workers=1)


# --- the pages read the stored spine ------------------------------------------------------

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
#: What only the stages compute: a notebook that calls one of these predicts, trains or embeds.
COMPUTES = ("run_predictors", "predict_dataset", "get_predictor", "study_anchors", "anchor_table(", "study_inputs",
            "fit_models_by_predictor", "fit_difficulty_models", "fit_other_backbones", "make_backbone",
            "adaptive_study", "adaptive_regions", "transfer_checks", "stage1_quality", "import torch")


def _code(path: Path) -> str:
    import nbformat

    nb = nbformat.read(path, as_version=4)
    return "\n".join(c.source for c in nb.cells if c.cell_type == "code")


@pytest.mark.parametrize("name", ["00_data", "01_gap", "02_geo_vs_euclidean", "03_adaptive", "index"])
def test_no_notebook_predicts_trains_or_embeds_and_each_is_short(name):
    code = _code(NOTEBOOKS / f"{name}.ipynb")
    assert [c for c in COMPUTES if c in code] == []
    if name != "00_data":            # the data page loads the poses it plots; the others only results/
        assert "load_study_data" not in code
    lines = [ln for ln in code.splitlines() if ln.strip() and not ln.strip().startswith(("#", "%"))]
    assert len(lines) <= 120, f"{name}: {len(lines)} code lines"


@pytest.fixture(scope="module")
def spine(tmp_path_factory):
    """A two-participant synthetic set with const-vel only, opened once without a stored run."""
    from egocp.study.notebook import open_study

    base = tmp_path_factory.mktemp("spine")
    kw = dict(data="synthetic", synthetic_root=str(base / "synthetic"), participants=["P02", "P07"], frames=400,
              profile="quick", predictors=["const-vel"], predictor_configs={"const-vel": {}}, horizons=[10],
              cache_dir=str(base / "cache"), results_dir=str(base / "results"))
    return kw, open_study("01_gap.ipynb", **kw)


def test_a_page_without_a_stored_run_computes_the_spine_once_and_stores_it(spine):
    kw, page = spine
    assert page.anchors_source.startswith("computed") and "absent" in page.anchors_source
    assert (Path(kw["results_dir"]) / "anchors.parquet").is_file()
    assert page.participants == ["P02", "P07"] and page.predictors == ["const-vel"]
    assert page.synthetic and page.unit_mm == 0.5 and page.score_unit == "scene units of 0.5 mm"
    assert page.length == (0.5e-3, "m") and page.labels == {"const-vel": "Const-vel"}
    assert set(page.anchors.k) == {10} and page.describe().splitlines()[1].startswith("per-anchor table: ")


def test_a_page_reads_the_stored_spine_where_a_run_describes_it(spine, monkeypatch):
    import json

    from egocp.study import notebook

    kw, first = spine
    results = Path(kw["results_dir"])
    (results / "run.json").write_text(json.dumps({"profile": "quick", "data": {"root": kw["synthetic_root"]},
                                                  "predictors": {"const-vel": {"backend": "const-vel"}}}))

    def no_predictions(*args, **kwargs):
        raise AssertionError("the page predicted although the stored table holds what it shows")

    monkeypatch.setattr(notebook, "study_inputs", no_predictions)
    again = notebook.open_study("01_gap.ipynb", **kw)
    assert again.anchors_source == f"read from {results / 'anchors.parquet'}"
    import pandas as pd

    pd.testing.assert_frame_equal(again.anchors, first.anchors)
    one = notebook.open_study("01_gap.ipynb", **{**kw, "participants": ["P07"]})
    assert one.participants == ["P07"] and set(one.anchors.participant) == {"P07"}
    # another profile's run, or a horizon the table lacks: computed, not passed off as this one's
    monkeypatch.undo()
    other = notebook.open_study("01_gap.ipynb", **{**kw, "horizons": [10, 20]})
    assert other.anchors_source.startswith("computed") and "no horizons [20]" in other.anchors_source


def test_the_adaptive_stage_knows_its_anchor_table_again_after_a_rerun_from_the_cache(tmp_path):
    """A rerun loads the predictions from the cache and writes the per-anchor table again: the
    adaptive stage must still recognise it (it is reused only where the table is the same)."""
    from egocp.predictors import predict_dataset
    from egocp.study.anchors import anchor_table, write_anchor_table
    from egocp.study.run.adaptive import _digest

    _, dataset, meta = load_study_data("synthetic", tmp_path / "synthetic", ["P02"], 300, seed=0)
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


def test_a_missing_adaptive_stage_is_rebuilt_from_the_study_inputs(tmp_path, monkeypatch):
    """A notebook run alone without a stored adaptive stage rebuilds it from ``study_inputs``'
    dict (the data stage), with the data's root and metadata."""
    from egocp.study.run import adaptive as A

    calls = {}
    monkeypatch.setattr(A, "build_adaptive", lambda *args, **kw: calls.update(args=args, kw=kw))
    done = object()
    answers = iter([None, done])
    monkeypatch.setattr(A, "load_adaptive", lambda results, settings: next(answers))
    inputs = {"dataset": {"P01": 1}, "predictions": {"const-vel": {}}, "anchors": "ANCHORS", "cache": tmp_path,
              "root": tmp_path / "data", "meta": {"m": 1}, "skipped": {}}
    logged = []
    got = A.adaptive_results(tmp_path, A.AdaptiveSettings(), rebuild=lambda: inputs, log=logged.append)
    assert got is done
    assert calls["args"][:3] == ({"P01": 1}, {"const-vel": {}}, "ANCHORS") and calls["args"][5] == tmp_path
    assert calls["kw"]["root"] == tmp_path / "data" and calls["kw"]["meta"] == {"m": 1}
    assert "adaptive.json unreadable" in logged[0]                  # why it was not reused
    with pytest.raises(FileNotFoundError, match="run egocp reproduce"):
        monkeypatch.setattr(A, "load_adaptive", lambda results, settings: None)
        A.adaptive_results(tmp_path, A.AdaptiveSettings())
