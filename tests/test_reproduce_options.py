"""``egocp reproduce`` refuses every bad option before any work, and a predictor or scheduler
that fails during the run makes it exit non-zero, naming what failed (never "done", status 0)."""

from __future__ import annotations

import dataclasses
import json

import pytest

import egocp.predictors as predictors
from egocp.cli import main
from egocp.data import load_epic_fields, make_synthetic
from egocp.predictors.scheduler import SchedulerError
from egocp.study.run import pipeline as P
from egocp.study.run import reproduce as R
from egocp.study.run.profiles import get_profile


@pytest.fixture
def folders(tmp_path):
    no_config = tmp_path / "dinov2-without-config"
    no_config.mkdir()
    return {"MISSING": str(tmp_path / "nowhere"), "NO_CONFIG": str(no_config), "OUT": tmp_path / "out"}


PROBES = [
    (["--scheduler", "notanaddress"], r"--scheduler 'notanaddress': not a Dask scheduler address"),
    (["--scheduler", "tcp://127.0.0.1:1"], r"--scheduler 'tcp://127.0.0.1:1': no scheduler answers there"),
    (["--workers", "0"], r"--workers: must be >= 1"),
    (["--workers", "-2"], r"--workers: must be >= 1"),
    (["--alpha", "0"], r"--alpha 0.0: must be a number in \(0, 1\)"),
    (["--alpha", "2"], r"--alpha 2.0: must be a number in \(0, 1\)"),
    (["--alpha", "nan"], r"--alpha nan: must be a number in \(0, 1\)"),
    (["--resplits", "-1"], r"--resplits -1: must be an integer >= 1"),
    (["--resplits", "0"], r"--resplits 0: must be an integer >= 1"),
    (["--seed", "-1"], r"--seed -1: must be an integer >= 0"),
    (["--dinov2", "MISSING"], r"--dinov2 .*nowhere: no such folder"),
    (["--dinov2", "NO_CONFIG"], r"--dinov2 .*dinov2-without-config: not a DINOv2 folder \(no config.json"),
    (["--backbone", "disk", "--dinov2", "NO_CONFIG"], r"--dinov2 .*: only a DINOv2 backbone reads it"),
    (["--backbone", "resnet50"], r"--backbone 'resnet50': expected one of auto, disk, image-stats"),
    (["--real-data", "MISSING"], r"--real-data .*nowhere: no such folder"),
    (["--data", "MISSING"], r"--data .*nowhere: no such folder"),
]


@pytest.mark.parametrize("probe, message", PROBES, ids=[" ".join(p) for p, _ in PROBES])
def test_a_bad_option_is_refused_by_name_before_any_work(probe, message, folders, capsys):
    args = [folders.get(a, a) for a in probe]
    out = folders["OUT"]
    assert main(["reproduce", *args, "--output", str(out), "--skip-notebooks", "--no-weights-install"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert __import__("re").search(message, err), err
    assert not out.exists()          # nothing generated, computed or written


@pytest.fixture
def tiny_run(tmp_path, monkeypatch):
    """``reproduce_study`` on one small synthetic participant with const-vel only (no
    generation of the profile's twelve participants)."""
    root = tmp_path / "syn"
    make_synthetic(root, participants=["P02"], frames=300, render=False, progress=False)
    profile = dataclasses.replace(get_profile("quick"), predictor_configs={"const-vel": {}})
    monkeypatch.setattr(R, "get_profile", lambda name: profile)
    made = root

    def prepare(data, layout, prof, seed, root=None, log=None, progress=True):
        return made, load_epic_fields(made)

    monkeypatch.setattr(P, "prepare_data", prepare)
    return tmp_path / "out"


def test_a_predictor_that_fails_mid_run_fails_the_run_and_is_named(tiny_run, monkeypatch, capsys):
    def lost(*args, **kwargs):
        raise SchedulerError("scheduler tcp://10.0.0.5:8786: the job of video P02_01 failed "
                             "(CommClosedError: in <TCP (closed)>: Stream is closed)")

    monkeypatch.setattr(predictors, "predict_dataset", lost)
    from egocp.study.run.options import ReproduceOptions

    record = R.reproduce_study(ReproduceOptions(output=str(tiny_run), notebooks=False, site=False, paper=False,
                                                install_weights=False, backbone="image-stats"))
    out = capsys.readouterr().out
    assert record.status == 1 and len(record.failed) == 1
    assert "FAILED predictor const-vel: SchedulerError: scheduler tcp://10.0.0.5:8786" in out
    assert "done" not in out
    record = json.loads((tiny_run / "results" / "run.json").read_text())
    assert record["predictors"]["const-vel"]["failed"] is True
    assert record["failed"] == [f"predictor const-vel: {record['predictors']['const-vel']['error']}"]
    assert "adaptive" not in record and "predictions" not in record["graph"]   # stopped in the predictions stage


def test_a_predictor_without_its_weights_is_skipped_not_failed(monkeypatch):
    def absent(name, **config):
        raise FileNotFoundError("LightGlue weights not found; run `egocp weights install lightglue`")

    monkeypatch.setattr(predictors, "get_predictor", absent)
    assert "egocp weights install lightglue" in P.predictor_unavailable("lightglue", {})
    monkeypatch.undo()
    assert P.predictor_unavailable("const-vel", {}) is None
    # a configuration that cannot be built is a failure of the run, not an absence
    assert P.predictor_unavailable("const-vel", {"window": -3}) is None


def test_dinov2_weights_that_do_not_load_are_an_error_not_a_fall_back(tmp_path):
    pytest.importorskip("transformers")
    folder = tmp_path / "dinov2"
    folder.mkdir()
    (folder / "config.json").write_text("{}")        # a folder given, without loadable weights
    with pytest.raises(ValueError, match=r"^--dinov2 .*dinov2: DINOv2 weights not found offline"):
        P.resolve_backbone("auto", str(folder))


def test_a_predictor_that_raises_is_recorded_as_failed_and_the_next_one_runs(tmp_path):
    root = tmp_path / "syn"
    make_synthetic(root, participants=["P02"], frames=300, render=False, progress=False)
    profile = dataclasses.replace(get_profile("quick"), predictor_configs={"const-vel": {"window": -3},
                                                                           "sift": {"anchor_stride": 25}},
                                  horizons=(10,))
    out = P.run_predictions(load_epic_fields(root), profile, P.Layout(tmp_path / "out"), workers=1, scheduler=None)
    assert out["const-vel"]["failed"] is True and "window" in out["const-vel"]["error"]
    assert "failed" not in out["sift"] and out["sift"]["predictions"] > 0
