"""The study's stage graph: order, what is current, what a notebook's request runs, failures."""

from __future__ import annotations

import json

import pytest

import egocp.study.run.stages  # noqa: F401  (the study's stages registered before a test swaps the registry)
from egocp.study.run import graph, registry
from egocp.study.run.options import ReproduceOptions
from egocp.study.run.reproduce import study_run


def test_the_study_graph_has_every_stage_after_what_it_needs():
    names = [s.name for s in graph.plan()]
    assert names[:3] == ["models", "data", "predictions"]
    for s in graph.plan():
        assert all(names.index(a) < names.index(s.name) for a in s.after), s.name
    assert {"table1", "table2", "table3", "report", "figures", "notebooks", "site", "paper"} <= set(names)
    # each stage declares what it writes, and the files the tables and figures come from are written by one stage
    writers = {}
    for s in graph.plan():
        for w in s.writes:
            if "*" not in w and not w.endswith("/"):
                assert w.rstrip("?") not in writers, f"{w} written by {writers.get(w.rstrip('?'))} and {s.name}"
                writers[w.rstrip("?")] = s.name
    assert writers["results/anchors.parquet"] == "predictions"
    assert writers["paper/tables/numbers.tex"] == "report" and writers["_site/index.html"] == "site"
    assert [s.name for s in graph.plan(["table1"])] == ["models", "data", "predictions", "table1"]


def test_a_stage_needing_an_unregistered_one_is_refused():
    with pytest.raises(ValueError, match="not registered stages"):
        graph.stage("later", after=("no-such-stage",))(lambda run: None)
    with pytest.raises(ValueError, match=r"stages \['nope'\]: not registered"):
        graph.plan(["nope"])


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """Two file stages, ``a`` -> ``b``, in a registry of their own; ``calls`` counts their runs."""
    monkeypatch.setattr(registry, "STAGES", {})
    calls = {"a": 0, "b": 0}

    @graph.stage("a", writes=("results/a.txt",), key=lambda run: {"seed": run.options.seed}, provides=("a_text",))
    def a(run):
        calls["a"] += 1
        text = f"a{run.options.seed}"
        (run.layout.results / "a.txt").write_text(text)
        run.memory["a_text"] = text

    @graph.stage("b", after=("a",), reads=("results/a.txt",), writes=("results/b.txt",))
    def b(run):
        calls["b"] += 1
        (run.layout.results / "b.txt").write_text(run.need("a_text") + "b")

    def make(seed=0):
        run = study_run(ReproduceOptions(output=str(tmp_path), seed=seed, project=str(tmp_path)), log=lambda m: None)
        run.layout.results.mkdir(parents=True, exist_ok=True)
        return run

    return make, calls


def test_run_stages_records_each_stage_and_ensure_then_reads_without_writing(toy, tmp_path):
    make, calls = toy
    run = make()
    graph.run_stages(run)
    record = json.loads((tmp_path / "results" / "run.json").read_text())
    assert set(record["graph"]) == {"a", "b"} and set(record["stages"]) == {"a", "b"}
    assert (tmp_path / "results" / "b.txt").read_text() == "a0b" and calls == {"a": 1, "b": 1}
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").iterdir()}
    assert graph.ensure(make(), ["b"]) == [] and calls == {"a": 1, "b": 1}
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").iterdir()} == before
    # another option: a's key changes, so a runs again; its new output makes b stale in turn
    assert graph.ensure(make(seed=1), ["b"]) == ["a", "b"]
    assert (tmp_path / "results" / "b.txt").read_text() == "a1b"
    # an output removed by hand: the stage that writes it runs again, its input being current
    (tmp_path / "results" / "b.txt").unlink()
    assert graph.ensure(make(seed=1), ["b"]) == ["b"] and calls == {"a": 3, "b": 3}


def test_an_input_rewritten_with_the_same_bytes_leaves_the_next_stage_current(toy, tmp_path):
    make, calls = toy
    graph.run_stages(make())
    (tmp_path / "results" / "a.txt").write_text("a0")        # same content, new modification time
    assert graph.stale_reason(registry.STAGES["b"], make()) is None
    (tmp_path / "results" / "a.txt").write_text("changed")
    assert "changed since" in graph.stale_reason(registry.STAGES["b"], make())


def test_a_failing_stage_stops_the_run_and_the_record_names_it(toy, tmp_path):
    make, calls = toy

    @graph.stage("c", after=("b",))
    def c(run):
        raise graph.StageFailure("c", ["predictor x: it broke"])

    @graph.stage("d", after=("c",))
    def d(run):   # pragma: no cover - never reached
        raise AssertionError("a stage after a failed one ran")

    run = make()
    with pytest.raises(graph.StageFailure, match="predictor x: it broke"):
        graph.run_stages(run)
    record = json.loads((tmp_path / "results" / "run.json").read_text())
    assert record["failed"] == ["predictor x: it broke"] and "c" not in record["graph"]
    assert run.record.status == 1


def test_a_second_run_runs_only_what_is_not_current_and_what_always_runs(toy, tmp_path):
    make, calls = toy
    seen = []

    @graph.stage("pages", after=("b",), always=True)
    def pages(run):
        seen.append(run.options.seed)

    assert graph.run_stages(make()) == [] and calls == {"a": 1, "b": 1} and seen == [0]
    again = make()
    again.record.adopt(again.stored_record(), {})
    assert graph.run_stages(again) == ["a", "b"] and calls == {"a": 1, "b": 1} and seen == [0, 0]
    assert graph.run_stages(make(seed=2)) == [] and calls == {"a": 2, "b": 2}   # another option: stale


def test_a_run_folder_copied_elsewhere_keeps_its_current_stages(toy, tmp_path):
    """A finished run's folder copied (or moved) and run again: the stages are current by their
    keys, the record carries their entries on, and nothing runs again (this was a KeyError)."""
    import dataclasses
    import shutil

    make, calls = toy

    def started(output):
        opts = ReproduceOptions(output=str(output), seed=0, project=str(tmp_path))
        run = study_run(opts, log=lambda m: None)
        run.layout.results.mkdir(parents=True, exist_ok=True)
        run.record.entries["options"] = dataclasses.asdict(opts)
        run.record.entries["output_folder"] = str(run.layout.output)
        run.record.adopt(run.stored_record(), run.record.entries["options"])
        return run

    first = started(tmp_path)
    graph.run_stages(first)
    pdf = tmp_path / "paper" / "main.pdf"
    first.record.entries["paper"] = {"pdf": str(pdf), "message": f"paper built: {pdf}", "pages": [str(tmp_path)],
                                     "sibling": f"{tmp_path}-other/x", "inside": f"/var{tmp_path}/x", "n": 3}
    first.record.save(first.layout.manifest)
    moved = tmp_path.parent / f"{tmp_path.name}-copy"      # its name starts with the old one's
    shutil.copytree(tmp_path, moved)
    again = started(moved)
    assert graph.run_stages(again) == ["a", "b"] and calls == {"a": 1, "b": 1}
    # the carried entries name the files of the copy, not those of the folder it came from
    assert again.record.entries["paper"] == {"pdf": str(moved / "paper" / "main.pdf"),
                                             "message": f"paper built: {moved / 'paper' / 'main.pdf'}",
                                             "pages": [str(moved)], "sibling": f"{tmp_path}-other/x",
                                             "inside": f"/var{tmp_path}/x", "n": 3}
    stored = json.loads((tmp_path / "results" / "run.json").read_text())["graph"]
    assert again.record.graph == stored            # the stored entries, finished times and keys
