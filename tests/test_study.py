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
