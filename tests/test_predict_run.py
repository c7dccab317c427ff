"""Cached, resumable, parallel prediction runs."""

import re

import numpy as np
import pytest

import egocp.predictors as predictors
import egocp.predictors.run as run_module
from egocp.data import load_epic_fields, make_synthetic
from egocp.geometry import Poses
from egocp.predictors import ConstantVelocity, predict_dataset
from egocp.predictors.cache import cache_path, video_fingerprint
from egocp.predictors.scheduler import SchedulerError


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn")
    make_synthetic(root, participants=["P02", "P07"], frames=600, render=False, progress=False)
    return load_epic_fields(root)


class Counting(ConstantVelocity):
    calls: list = []
    fail_on: str | None = None

    def predict_many(self, video, ks):
        if video.id == Counting.fail_on:
            raise RuntimeError(f"interrupted at {video.id}")
        Counting.calls.append((video.id, tuple(ks)))
        return super().predict_many(video, ks)


@pytest.fixture
def counting(monkeypatch):
    monkeypatch.setitem(predictors.registry.REGISTRY, "const-vel", Counting)
    Counting.calls, Counting.fail_on = [], None
    return Counting


def assert_same(a, b):
    np.testing.assert_array_equal(a.anchors, b.anchors)
    np.testing.assert_array_equal(a.pred.c, b.pred.c)
    np.testing.assert_array_equal(a.true.R, b.true.R)
    assert a.backend == b.backend and a.k == b.k


def test_second_run_reads_the_cache(dataset, tmp_path, counting):
    first = predict_dataset(dataset, "const-vel", ks=[10, 20], cache_dir=tmp_path, workers=1, progress=False)
    n_videos = sum(len(p.videos) for p in dataset.values())
    assert len(first) == 2 * n_videos and len(counting.calls) == n_videos
    assert all(ks == (10, 20) for _, ks in counting.calls)  # both horizons in one job
    counting.calls.clear()
    again = predict_dataset(dataset, "const-vel", ks=[10, 20], cache_dir=tmp_path, workers=1, progress=False)
    assert counting.calls == []
    for key in first:
        assert_same(first[key], again[key])
    # a new horizon computes only that horizon
    predict_dataset(dataset, "const-vel", ks=[10, 20, 30], cache_dir=tmp_path, workers=1, progress=False)
    assert all(ks == (30,) for _, ks in counting.calls)


def test_changed_config_or_data_never_reuses_an_entry(dataset, tmp_path, counting):
    predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    counting.calls.clear()
    predict_dataset(dataset, "const-vel", ks=[10], config={"window": 2}, cache_dir=tmp_path, workers=1,
                    progress=False)
    assert len(counting.calls) == sum(len(p.videos) for p in dataset.values())
    video = dataset["P02"].videos[0]
    c = video.poses.c.copy()
    c[5, 0] += 1.0
    moved = type(video)(video.id, video.frames, Poses(video.poses.R, c, validate=False), video.camera)
    assert video_fingerprint(moved) != video_fingerprint(video)
    cfg = ConstantVelocity().config()
    assert cache_path(tmp_path, moved, cfg, 10) != cache_path(tmp_path, video, cfg, 10)


def test_an_interrupted_run_resumes(dataset, tmp_path, counting):
    last = dataset["P07"].videos[-1].id
    counting.fail_on = last
    with pytest.raises(RuntimeError, match="interrupted"):
        predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    done = len(counting.calls)
    assert done == sum(len(p.videos) for p in dataset.values()) - 1
    counting.fail_on, counting.calls = None, []
    predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    assert counting.calls == [(last, (10,))]
    assert not list(tmp_path.rglob(".*.npz"))  # no half-written entries


def test_process_pool_equals_serial(dataset, tmp_path):
    serial = predict_dataset(dataset, "const-vel", ks=[10], cache_dir=None, workers=1, progress=False)
    pooled = predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=2, progress=False)
    assert serial.keys() == pooled.keys()
    for key in serial:
        assert_same(serial[key], pooled[key])


@pytest.mark.slow
def test_runs_on_a_dask_cluster(dataset, tmp_path):
    from distributed import LocalCluster

    serial = predict_dataset(dataset, "const-vel", ks=[10, 30], cache_dir=None, workers=1, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dist = predict_dataset(dataset, "const-vel", ks=[10, 30], cache_dir=tmp_path,
                               scheduler=cluster.scheduler_address, progress=False)
    assert serial.keys() == dist.keys()
    for key in serial:
        assert_same(serial[key], dist[key])
    assert len(list(tmp_path.rglob("*.npz"))) == len(serial)


@pytest.mark.parametrize("workers", [0, -1, -2, 2.5, True, "2"])
def test_workers_must_be_a_positive_integer(dataset, tmp_path, workers):
    with pytest.raises(ValueError, match=r"^workers: must be"):
        predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=workers, progress=False)
    assert not any(tmp_path.iterdir())          # refused before any work


@pytest.mark.parametrize("address, why", [("notanaddress", "not a Dask scheduler address"),
                                          ("foo://10.0.0.5:8786", "unknown protocol 'foo'"),
                                          ("tcp://10.0.0.5:99999", "port 99999 outside 1-65535"),
                                          ("tcp://10.0.0.5", "not a Dask scheduler address")])
def test_a_malformed_scheduler_address_is_refused_before_any_work(dataset, tmp_path, address, why):
    with pytest.raises(ValueError, match=f"^scheduler '{re.escape(address)}': {why}"):
        predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, scheduler=address, progress=False)
    assert not any(tmp_path.iterdir())


def test_an_unreachable_scheduler_is_an_error_naming_it(dataset, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(SchedulerError, match=r"^scheduler tcp://127\.0\.0\.1:1: cannot connect"):
        predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, scheduler="tcp://127.0.0.1:1",
                        progress=False)


class ThreadsSeen(ConstantVelocity):
    seen: list = []

    def predict_many(self, video, ks):
        import cv2
        import torch

        ThreadsSeen.seen.append((torch.get_num_threads(), cv2.getNumThreads()))
        return super().predict_many(video, ks)


def test_a_job_in_this_process_computes_on_the_pool_workers_thread_count(dataset, monkeypatch):
    # a lone missing entry runs here, the others ran in pool workers (one thread each): the
    # same arithmetic, or a recomputed LightGlue entry differs from the original
    torch = pytest.importorskip("torch")
    cv2 = pytest.importorskip("cv2")
    monkeypatch.setitem(predictors.registry.REGISTRY, "const-vel", ThreadsSeen)
    ThreadsSeen.seen = []
    before = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(2)
    cv2.setNumThreads(2)
    try:
        predict_dataset(dataset["P02"].videos[:1], "const-vel", ks=[10], cache_dir=None, workers=1, progress=False)
        assert ThreadsSeen.seen == [(run_module.JOB_THREADS, run_module.JOB_THREADS)]
        assert (torch.get_num_threads(), cv2.getNumThreads()) == (2, 2)      # restored afterwards
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])
