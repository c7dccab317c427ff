"""``egocp compare``: saved ``egocp calibrate --json`` runs side by side, schema checked."""

from __future__ import annotations

import csv
import json

import pytest

from egocp.cli import main

from helpers import TUM_EST, TUM_GT, need


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    paths = {}
    for name, extra in {"random": [], "time": ["--split", "time"], "balanced": ["--w-rot", "balanced"]}.items():
        paths[name] = root / f"{name}.json"
        assert main(["calibrate", "--cal-est", str(need(TUM_EST)), "--cal-gt", str(need(TUM_GT)), *extra,
                     "--json", str(paths[name])]) == 0
    return paths


def test_compare_tabulates_runs_side_by_side(runs, capsys, tmp_path):
    capsys.readouterr()
    out_csv = tmp_path / "cmp.csv"
    assert main(["compare", str(runs["random"]), str(runs["time"]), "--csv", str(out_csv)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["random", "time"]
    summaries = [json.loads(runs[k].read_text()) for k in ("random", "time")]
    row = next(ln for ln in lines if ln.startswith("test coverage"))
    assert row.split()[-2:] == [f"{s['test_coverage']:.4g}" for s in summaries]
    split = next(ln for ln in lines if ln.startswith("split"))
    assert split.split()[-2:] == ["random", "time"]
    assert any(ln.startswith("centre RMSE") for ln in lines)
    table = list(csv.DictReader(out_csv.open()))
    assert [r["run"] for r in table] == ["random", "time"]
    assert float(table[1]["threshold"]) == summaries[1]["threshold"]


def test_compare_says_where_thresholds_are_not_comparable(runs, capsys):
    capsys.readouterr()
    assert main(["compare", str(runs["random"]), str(runs["balanced"])]) == 0
    assert "rotation weights" in capsys.readouterr().err


@pytest.mark.parametrize("edit,message", [
    (lambda s: s.pop("schema_version"), "no schema_version"),
    (lambda s: s.update(schema_version=99), "schema_version 99, but this egocp reads schema 1"),
])
def test_compare_refuses_a_file_of_another_schema_naming_it(runs, tmp_path, capsys, edit, message):
    old = json.loads(runs["random"].read_text())
    edit(old)
    bad = tmp_path / "old.json"
    bad.write_text(json.dumps(old))
    capsys.readouterr()
    assert main(["compare", str(runs["random"]), str(bad)]) == 2
    cap = capsys.readouterr()
    assert f"{bad}: {message}" in cap.err and cap.out == ""          # nothing printed before the check


def test_compare_refuses_what_is_not_a_calibrate_summary(tmp_path, capsys):
    (tmp_path / "a.json").write_text("[1, 2]")
    (tmp_path / "b.json").write_text("{not json")
    assert main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 2
    assert "not a summary written by egocp calibrate" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "b.json"), str(tmp_path / "a.json")]) == 2
    assert f"{tmp_path / 'b.json'}:1: not valid JSON" in capsys.readouterr().err
