"""Run a predictor over a dataset: cached, resumable, in parallel.

One job per video computes every missing horizon at once (so feature-based predictors
reuse each frame's features across horizons) and writes each (video, k) entry to the
cache as soon as it is done. Jobs run in a local process pool by default, in this process
with ``workers=1``, or on a Dask cluster when a scheduler address is given
(``tcp://HOST:PORT``, as ``egocp reproduce --scheduler`` passes it).

Cache entries are checked on read (:func:`egocp.predictors.cache.load_prediction` with the
expected video, horizon and configuration). A bad entry (truncated, empty, garbage, another
video's, another k's or configuration's) is reported with a
:class:`~egocp.predictors.cache.CacheEntryWarning` naming the file and the reason, and is
recomputed and overwritten like a missing one; an entry that is a symbolic link (to another
entry, say) is replaced by a regular file, never written through. Opening a video's cache folder removes the
orphan temporary files of writers killed more than an hour ago
(:func:`~egocp.predictors.cache.clean_video_folder`).

Determinism: every job runs its predictor on :data:`JOB_THREADS` torch and OpenCV thread(s),
wherever it runs (a pool worker, a Dask worker or this process), so a recomputed entry is
bitwise the entry first written. A float reduction split over another number of threads
sums in another order; LightGlue's keypoint scores and matches then differ in their last
bits, RANSAC draws other samples and the poses move: on a 99-frame synthetic P07 video
(k = 10, 86 anchors) one torch thread against two changed 84 of 86 predicted centres, by up
to 228 scene units, where the pool's workers (one thread) and a lone missing job run in this
process (the machine's thread count) used to differ. With the same thread count the
predictions are equal to the bit (OpenCV's own thread count changed nothing there).
Results on CUDA are not covered: its kernels may be nondeterministic whatever the threads.
"""

from __future__ import annotations

from egocp._extras import needs

needs("tqdm", extra="vision", what="egocp.predictors.run")   # one line naming the extra, not a bare error

import contextlib
import json
import multiprocessing
import os
import sys
import threading
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm.auto import tqdm

from egocp.data.model import Participant, Video
from egocp.predictors.base import Prediction, check_horizon
from egocp.predictors.cache import (CacheEntryError, CacheEntryWarning, cache_path, clean_video_folder, load_prediction,
                    save_prediction, video_fingerprint)
from egocp.predictors.registry import get_predictor
from egocp.predictors.scheduler import SchedulerError, check_scheduler, check_workers

__all__ = ["predict_dataset", "run_video_job", "JOB_THREADS", "job_threads"]

#: Seconds ``predict_dataset`` waits for a Dask scheduler to accept its connection.
CONNECT_TIMEOUT_S = 30.0

#: torch and OpenCV threads of every prediction job (see the module docstring): one, which is
#: also the fastest with one job per core.
JOB_THREADS = 1


@contextlib.contextmanager
def job_threads(restore: bool = True):
    """Run the block on :data:`JOB_THREADS` torch and OpenCV threads.

    Only libraries already imported are touched (a const-vel job imports neither torch nor
    OpenCV; the core-only install has neither).

    Parameters
    ----------
    restore : bool
        Set the previous thread counts back afterwards (this process). A worker that runs
        several jobs at once in threads (Dask) passes ``False``: one job restoring the count
        while another runs would change that one's arithmetic.
    """
    saved = []
    torch = sys.modules.get("torch")
    if torch is not None:
        saved.append((torch.set_num_threads, torch.get_num_threads()))
        torch.set_num_threads(JOB_THREADS)
    cv2 = sys.modules.get("cv2")
    if cv2 is not None:
        saved.append((cv2.setNumThreads, cv2.getNumThreads()))
        cv2.setNumThreads(JOB_THREADS)
    try:
        yield
    finally:
        if restore:
            for setter, n in saved:
                setter(n)


def _make(name: str, config: dict):
    return get_predictor(name, **{k: v for k, v in config.items() if k != "name"})


#: Predictors built in this process, by configuration and per thread (Dask workers run jobs
#: in several threads; a predictor keeps per-call state): a worker loads a network's weights
#: once, not once per video.
_BUILT = threading.local()


def _built(name: str, config: dict):
    key = (name, json.dumps(config, sort_keys=True, default=str))
    cache = getattr(_BUILT, "cache", None)
    if cache is None or key not in cache:
        _BUILT.cache = cache = {key: _make(name, config)}  # one configuration at a time bounds memory
    return cache[key]


def run_video_job(video: Video, name: str, config: dict, ks: list, cache_dir, inner_progress: bool = False,
                  reuse_predictor: bool = False) -> dict:
    """Predict the given horizons of one video and store each in the cache.

    Parameters
    ----------
    video : Video
    name : str
        Predictor name for :func:`egocp.predictors.get_predictor`.
    config : dict
        The predictor's :meth:`config` (its keyword arguments plus ``name``).
    ks : list of int
        Horizons to compute.
    cache_dir : str or Path or None
        Cache root; ``None`` stores nothing.
    inner_progress : bool
        Let the predictor draw its own per-frame bar (off inside :func:`predict_dataset`,
        which shows one bar over videos; ``progress`` is not part of a cache key).
    reuse_predictor : bool
        Keep the built predictor in this process for the next job with the same
        configuration (pool and Dask workers: a network's weights load once per worker);
        the job's thread count (:func:`job_threads`) is then left set.

    Returns
    -------
    dict of int to Prediction
    """
    predictor = _built(name, config) if reuse_predictor else _make(name, config)
    if hasattr(predictor, "progress"):
        predictor.progress = bool(inner_progress)
    with job_threads(restore=not reuse_predictor):   # the same arithmetic wherever the job runs
        out = predictor.predict_many(video, ks)
    if cache_dir is not None:
        fp = video_fingerprint(video)
        for k, pred in out.items():
            save_prediction(cache_path(cache_dir, video, config, k, fp), pred, config)
    return out


def _videos(participants) -> list[Video]:
    if isinstance(participants, dict):
        participants = list(participants.values())
    videos = []
    for p in participants:
        videos.extend(p.videos if isinstance(p, Participant) else [p])
    return videos


def predict_dataset(participants, name: str, ks=(10, 20, 30), config: dict | None = None,
                    cache_dir="results/cache", workers: int | None = None, scheduler: str | None = None,
                    progress: bool = True) -> dict:
    """Predictions of every video at every horizon, from the cache where possible.

    Parameters
    ----------
    participants : dict of str to Participant, or list of Participant/Video
    name : str
        Predictor name (``"const-vel"``, ``"sift"``, ``"lightglue"``, ``"monodepth2"``).
    ks : iterable of int
        Horizons in frames.
    config : dict, optional
        Keyword arguments of the predictor.
    cache_dir : str or Path or None
        Cache root (``None`` disables caching).
    workers : int, optional
        Local processes, >= 1 (default: CPU count, at most the number of jobs); 1 runs in
        this process. 0, negative counts and non-integers are refused.
    scheduler : str, optional
        Dask scheduler address (``tcp://HOST:PORT``; see
        :func:`egocp.predictors.scheduler.check_scheduler`); jobs then run on that cluster.
    progress : bool
        Show a progress bar over videos.

    Returns
    -------
    dict of (video id, k) to Prediction

    Raises
    ------
    ValueError
        A bad ``ks``, ``workers`` or ``scheduler`` (before any work), naming it.
    SchedulerError
        The scheduler cannot be reached or fails during the run (its address and the cause
        in the message); entries written before the failure are kept.

    Warns
    -----
    CacheEntryWarning
        For each unusable cache entry (the message names the file and the reason); its
        prediction is recomputed and the entry overwritten.
    """
    ks = [check_horizon(k, "ks") for k in ks]
    workers = check_workers(workers)
    scheduler = check_scheduler(scheduler)
    full_config = _make(name, config or {}).config()
    results: dict = {}
    jobs = []
    for video in _videos(participants):
        fp = None
        if cache_dir is not None:
            fp = video_fingerprint(video)
            clean_video_folder(cache_dir, video, full_config)
        missing = []
        for k in ks:
            path = cache_path(cache_dir, video, full_config, k, fp) if cache_dir is not None else None
            if path is not None and os.path.lexists(path):  # a link or a FIFO too: checked, never followed
                try:
                    results[(video.id, k)] = load_prediction(path, video=video, k=k, config=full_config)
                    continue
                except CacheEntryError as exc:
                    warnings.warn(CacheEntryWarning(f"{exc}; recomputing the prediction and overwriting the entry"),
                                  stacklevel=2)
            missing.append(k)
        if missing:
            jobs.append((video, missing))
    if not jobs:
        return results
    bar = tqdm(total=len(jobs), desc=f"{name} predictions", unit="video", disable=not progress)
    cache = None if cache_dir is None else str(Path(cache_dir))
    if scheduler is not None or (workers if workers is not None else os.cpu_count() or 1) > 1:
        # in parallel, longest videos first: the workers then finish together instead of one
        # waiting on a long video submitted last (results are keyed by video: nothing else changes)
        jobs = sorted(jobs, key=lambda job: -len(job[0].frames))
    if scheduler is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise SchedulerError(f"scheduler {scheduler}: cannot connect ({exc})") from exc
        with client:
            futures = {client.submit(run_video_job, v, name, full_config, ks_, cache, False, True, pure=False): v
                       for v, ks_ in jobs}
            for fut in dask_completed(futures):
                try:
                    out = fut.result()
                except (OSError, TimeoutError) as exc:   # the scheduler or a worker went away
                    raise SchedulerError(f"scheduler {scheduler}: the job of video {futures[fut].id} failed "
                                         f"({type(exc).__name__}: {exc})") from exc
                _collect(results, futures[fut], out)
                bar.update(1)
    else:
        n = workers if workers is not None else min(os.cpu_count() or 1, len(jobs))
        if n <= 1:
            for v, ks_ in jobs:
                _collect(results, v, run_video_job(v, name, full_config, ks_, cache))
                bar.update(1)
        else:
            # forkserver: workers start from a clean process, never from a fork of one whose
            # OpenMP thread pool is running (which can deadlock the child)
            ctx = multiprocessing.get_context("forkserver")
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_one_thread_per_worker) as pool:
                futures = {pool.submit(run_video_job, v, name, full_config, ks_, cache, False, True): v
                           for v, ks_ in jobs}
                for fut in as_completed(futures):
                    _collect(results, futures[fut], fut.result())
                    bar.update(1)
    bar.close()
    return results


def _one_thread_per_worker() -> None:
    """Each pool worker uses :data:`JOB_THREADS` torch/OpenCV thread(s) from its start: with
    one worker per core, more threads only contend (LightGlue ran up to 4x slower with 2
    threads per worker), and every job computes as it would anywhere else."""
    import cv2
    import torch

    torch.set_num_threads(JOB_THREADS)
    cv2.setNumThreads(JOB_THREADS)


def _collect(results: dict, video: Video, out: dict) -> None:
    for k, pred in out.items():
        if not isinstance(pred, Prediction):  # pragma: no cover - defensive
            raise TypeError(f"video {video.id}: predictor returned {type(pred).__name__}")
        results[(video.id, k)] = pred
