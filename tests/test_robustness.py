"""Every bad input is refused cleanly: the reviewer's probes, one test per probe class.

- the prediction cache: a bad entry (truncated, empty, garbage, a missing key, another
  video's, another k's or configuration's, inconsistent, rotations that are not rotations,
  a symbolic link to another entry, a FIFO) is named, recomputed and overwritten (a link
  replaced, never written through), never returned as if it were right and never a crash
  of every later run;
- atomic writes: fsync, the destination's mode kept, a symlink kept, orphan temps cleaned;
- :meth:`AdaptiveCI.update` and its constructor check their arguments (state unchanged);
- ``chunk`` of the geodesic score;
- horizons ``k`` and counts ``n`` are integers, never silently truncated;
- a tiny sigma is reported as a bad sigma, not as a non-finite score.
"""

from __future__ import annotations

import os
import shutil
import stat
import time
import warnings

import numpy as np
import pytest
from no_hang import no_hang

from egocp import _io
from egocp._io import atomic_write, atomic_write_text, clean_stale_temps
from egocp.conformal import SplitCP, conformal_rank, fit_bin_edges, quantile_bins, stratified_coverage
from egocp.data import load_epic_fields, make_synthetic
from egocp.data.motion_stats import displacement_coverage, motion_statistics
from egocp.geometry import Poses, geodesic_score
from egocp.geometry.validation import check_int
from egocp.conformal.online import AdaptiveCI
from egocp.predictors import ConstantVelocity, get_predictor, predict_dataset
from egocp.predictors.base import valid_anchors
from egocp.predictors.cache import (
    CacheEntryError,
    CacheEntryWarning,
    cache_path,
    load_prediction,
    save_prediction,
)

# -- 1. the prediction cache ------------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn")
    make_synthetic(root, participants=["P02"], frames=600, render=False, progress=False)
    data = load_epic_fields(root)
    assert len(data["P02"].videos) >= 2
    return data


def _same(a, b):
    assert (a.video_id, a.k, a.backend) == (b.video_id, b.k, b.backend)
    np.testing.assert_array_equal(a.anchors, b.anchors)
    for x, y in ((a.pred, b.pred), (a.true, b.true)):
        np.testing.assert_array_equal(x.R, y.R)
        np.testing.assert_array_equal(x.c, y.c)
    np.testing.assert_array_equal(a.fallback, b.fallback)
    assert a.fallback_cause.tolist() == b.fallback_cause.tolist()


def _rewrite(path, **changes):
    """The entry at ``path`` with some arrays changed (``None`` removes one)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    path.unlink()
    np.savez(path, **arrays)


def _truncate(path, ctx):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _empty(path, ctx):
    path.write_bytes(b"")


def _garbage(path, ctx):
    path.write_bytes(np.random.default_rng(0).bytes(4000))


def _missing_key(path, ctx):
    _rewrite(path, true_c=None)


def _other_video(path, ctx):
    shutil.copyfile(ctx["other_video_path"], path)


def _other_video_relabelled(path, ctx):
    shutil.copyfile(ctx["other_video_path"], path)
    _rewrite(path, video_id=np.array(ctx["video"].id))


def _other_k(path, ctx):
    shutil.copyfile(ctx["other_k_path"], path)


def _wrong_config(path, ctx):
    pred = load_prediction(path)
    save_prediction(path, pred, {"name": "const-vel", "window": 2})


def _short_fallback(path, ctx):
    with np.load(path) as z:
        fb = z["fallback"][:-1]
    _rewrite(path, fallback=fb)


def _nan_pose(path, ctx):
    with np.load(path) as z:
        c = z["pred_c"].copy()
    c[3, 1] = np.nan
    _rewrite(path, pred_c=c)


def _single_array(path, ctx):
    with open(path, "wb") as f:
        np.save(f, np.arange(3))


def _link_to_other_entry(path, ctx):
    path.unlink()
    path.symlink_to(os.path.relpath(ctx["other_video_path"], path.parent))


def _dangling_link(path, ctx):
    path.unlink()
    path.symlink_to(path.parent / "nowhere.npz")


def _fifo(path, ctx):
    path.unlink()
    os.mkfifo(path)          # opening it with no writer would block forever: never opened


def _rotations(change):
    def corrupt(path, ctx):
        with np.load(path) as z:
            R = z["pred_R"].copy()
        R[2] = change(R[2])
        _rewrite(path, pred_R=R)
    return corrupt


PROBES = {"truncated": (_truncate, "unreadable"), "zero-length": (_empty, "unreadable"),
          "garbage": (_garbage, "unreadable"), "missing key": (_missing_key, r"missing key\(s\) \['true_c'\]"),
          "other video": (_other_video, "holds video"),
          "other video relabelled": (_other_video_relabelled, "video P02_01"),
          "other k": (_other_k, "holds horizon k=20, expected k=10"),
          "wrong config": (_wrong_config, "configuration"), "short fallback": (_short_fallback, "fallback has shape"),
          "nan pose": (_nan_pose, "pred_c: non-finite pose at anchor index 3"),
          "single array": (_single_array, "not an .npz archive"),
          "link to another entry": (_link_to_other_entry, r"is a symbolic link \(to \.\./P02_02/k10-"),
          "dangling link": (_dangling_link, "is a symbolic link"),
          "fifo": (_fifo, "is a FIFO, not a regular file"),
          "all-ones rotation": (_rotations(np.ones_like), "pred_R: matrix at index 2 is not a rotation"),
          "reflection": (_rotations(lambda R: -R), r"pred_R: matrix at index 2 is not a rotation .*det = -1 <= 0"),
          "non-orthonormal": (_rotations(lambda R: 1.01 * R), "pred_R: matrix at index 2 is not a rotation")}


@pytest.mark.parametrize("probe", list(PROBES))
def test_a_bad_cache_entry_is_named_recomputed_and_overwritten(dataset, tmp_path, probe):
    corrupt, reason = PROBES[probe]
    videos = dataset["P02"].videos
    video, other = videos[0], videos[1]
    assert video.id == "P02_01"
    cfg = ConstantVelocity().config()
    fresh = predict_dataset(dataset, "const-vel", ks=[10, 20], cache_dir=None, workers=1, progress=False)
    predict_dataset(dataset, "const-vel", ks=[10, 20], cache_dir=tmp_path, workers=1, progress=False)
    path = cache_path(tmp_path, video, cfg, 10)
    ctx = {"video": video, "other_video_path": cache_path(tmp_path, other, cfg, 10),
           "other_k_path": cache_path(tmp_path, video, cfg, 20)}
    others = {p: p.read_bytes() for p in tmp_path.rglob("*.npz") if p != path}
    corrupt(path, ctx)

    # the reader names the file and what is wrong
    with no_hang(10, "reading a FIFO entry"), pytest.raises(CacheEntryError, match=reason) as err:
        load_prediction(path, video=video, k=10, config=cfg)
    assert err.value.path == path and str(path) in str(err.value)
    assert isinstance(err.value, ValueError)

    # the cached path warns, recomputes and overwrites
    with no_hang(60, "predict_dataset"), pytest.warns(CacheEntryWarning) as record:
        again = predict_dataset(dataset, "const-vel", ks=[10, 20], cache_dir=tmp_path, workers=1, progress=False)
    assert len(record) == 1 and str(path) in str(record[0].message)
    assert "recomputing" in str(record[0].message)
    assert again.keys() == fresh.keys()
    for key in fresh:
        _same(again[key], fresh[key])
    _same(load_prediction(path, video=video, k=10, config=cfg), fresh[(video.id, 10)])
    assert path.is_file() and not path.is_symlink()        # a link is replaced, never written through
    assert {p: p.read_bytes() for p in tmp_path.rglob("*.npz") if p != path} == others
    with warnings.catch_warnings():
        warnings.simplefilter("error")      # the entry is good again: no warning on the next run
        predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)


def test_opening_a_video_cache_folder_removes_only_stale_temps(dataset, tmp_path):
    video = dataset["P02"].videos[0]
    cfg = ConstantVelocity().config()
    predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    entry = cache_path(tmp_path, video, cfg, 10)
    stale = entry.parent / f".{entry.name}.abcd1234.npz"
    fresh = entry.parent / f".{entry.name}.efgh5678.npz"
    for p in (stale, fresh):
        p.write_bytes(b"half an entry")
    old = time.time() - 2 * _io.STALE_TEMP_AGE_S
    os.utime(stale, (old, old))
    predict_dataset(dataset, "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    assert not stale.exists() and fresh.exists() and entry.exists()


# -- 2. atomic writes -------------------------------------------------------------------------


def test_atomic_write_never_replaces_a_device_or_pipe(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="not a regular file"):
        atomic_write_text(fifo, "x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    link = tmp_path / "pipe-link"        # (a link to /dev/null alike; not tried here: a regression
    link.symlink_to(fifo)                # would replace the machine's /dev/null when run as root)
    with pytest.raises(OSError, match="not a regular file"):
        atomic_write_text(link, "x")
    assert link.is_symlink() and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_atomic_write_handles_long_names_and_refuses_folders(tmp_path):
    long = tmp_path / ("n" * 245 + ".json")
    atomic_write_text(long, "x")
    assert long.read_text() == "x"
    with pytest.raises(IsADirectoryError):
        atomic_write_text(tmp_path, "x")


def test_atomic_write_keeps_an_existing_mode_and_gives_new_files_the_umask_mode(tmp_path):
    old_mask = os.umask(0o022)
    try:
        new = atomic_write_text(tmp_path / "new.txt", "a")
        assert stat.S_IMODE(new.stat().st_mode) == 0o644
        os.umask(0o077)
        private_new = atomic_write_text(tmp_path / "private_new.txt", "a")
        assert stat.S_IMODE(private_new.stat().st_mode) == 0o600     # as open() under umask 077
    finally:
        os.umask(old_mask)
    private = tmp_path / "private.txt"
    private.write_text("old")
    os.chmod(private, 0o600)
    atomic_write_text(private, "new")
    assert private.read_text() == "new" and stat.S_IMODE(private.stat().st_mode) == 0o600
    shared = tmp_path / "shared.txt"
    shared.write_text("old")
    os.chmod(shared, 0o664)
    atomic_write_text(shared, "new")
    assert stat.S_IMODE(shared.stat().st_mode) == 0o664


def test_atomic_write_through_a_symlink_updates_its_target(tmp_path):
    target_dir = tmp_path / "store"
    target_dir.mkdir()
    target = target_dir / "real.csv"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "results" / "table.csv"
    link.parent.mkdir()
    link.symlink_to(os.path.relpath(target, link.parent))
    assert atomic_write_text(link, "new") == link
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert target.read_text() == "new" and stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in link.parent.iterdir()) == ["table.csv"]      # no temp beside the link
    assert sorted(p.name for p in target_dir.iterdir()) == ["real.csv"]


def test_atomic_write_fsyncs_the_file_and_its_folder(tmp_path, monkeypatch):
    synced = []
    real_fsync = os.fsync

    def record(fd):
        st = os.fstat(fd)
        synced.append((stat.S_ISDIR(st.st_mode), st.st_ino))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", record)
    dest = atomic_write_text(tmp_path / "out.txt", "content")
    ino = dest.stat().st_ino                      # the rename keeps the temporary file's inode
    assert (False, ino) in synced
    assert synced.index((False, ino)) == 0        # the file is flushed before the rename
    if os.name != "nt":
        assert (True, tmp_path.stat().st_ino) in synced


def test_atomic_write_removes_its_temp_on_failure(tmp_path):
    def broken(tmp):
        tmp.write_text("partial")
        raise RuntimeError("writer died")

    with pytest.raises(RuntimeError, match="writer died"):
        atomic_write(tmp_path / "x.txt", broken)
    assert list(tmp_path.iterdir()) == []


def test_clean_stale_temps_removes_old_orphans_only(tmp_path):
    now = time.time()
    old = now - 2 * 3600

    def make(name, age=old, content=b"x"):
        p = tmp_path / name
        p.write_bytes(content)
        os.utime(p, (age, age))
        return p

    stale = make(".results.csv.a1b2c3d4.tmp")
    fresh = make(".results.csv.e5f6g7h8.tmp", age=now - 10)
    real = make("results.csv")                       # a real file is never touched, however old
    hidden = make(".hidden.tmp")                     # not a temp name of ours
    other_suffix = make(".entry.npz.abcdefgh.npz")
    folder = tmp_path / ".dir.abcdefgh.tmp"
    folder.mkdir()
    os.utime(folder, (old, old))
    link = tmp_path / ".link.abcdefgh.tmp"
    link.symlink_to(real)
    os.utime(link, (old, old), follow_symlinks=False)

    removed = clean_stale_temps(tmp_path, older_than_s=3600, now=now)
    assert removed == [stale] and not stale.exists()
    for p in (fresh, real, hidden, other_suffix, folder, link):
        assert os.path.lexists(p), p
    assert clean_stale_temps(tmp_path, suffix=".npz", older_than_s=3600, now=now) == [other_suffix]
    assert clean_stale_temps(tmp_path / "missing") == []
    with pytest.raises(ValueError, match="older_than_s"):
        clean_stale_temps(tmp_path, older_than_s=-1)


# -- 3. AdaptiveCI ----------------------------------------------------------------------------


def _state(aci):
    return aci.alpha_t, list(aci._fifo), list(aci._sorted)


@pytest.mark.parametrize("score, sigma, message", [
    (np.nan, 1.0, "score: must be finite"), (np.inf, 1.0, "score: must be finite"),
    ("abc", 1.0, "score: must be a real number"), (True, 1.0, "score: must be a real number"),
    (None, 1.0, "score: must be a real number"), (np.array([1.0, 2.0]), 1.0, "score: expected one number"),
    (1.0, 0.0, "sigma: must be finite and > 0"), (1.0, -2.0, "sigma: must be finite and > 0"),
    (1.0, np.nan, "sigma: must be finite"), (1.0, np.inf, "sigma: must be finite"),
    (1.0, "x", "sigma: must be a real number"), (1e300, 1e-300, "sigma: too small"),
])
def test_aci_update_refuses_a_bad_frame_and_keeps_its_state(score, sigma, message):
    aci = AdaptiveCI(0.2, gamma=0.05, window=5).calibrate([1.0, 2.0, 3.0, 4.0])
    aci.update(10.0)
    before = _state(aci)
    with pytest.raises(ValueError, match=message):
        aci.update(score, sigma)
    assert _state(aci) == before
    assert aci.update(2.5) in (True, False) and np.isfinite(aci._sorted).all()


@pytest.mark.parametrize("kwargs, message", [
    ({"gamma": "abc"}, "gamma: must be a real number"), ({"gamma": True}, "gamma: must be a real number"),
    ({"gamma": -0.1}, "gamma"), ({"gamma": np.inf}, "gamma"), ({"alpha": "abc"}, "alpha: must be a real number"),
    ({"alpha": True}, "alpha"), ({"alpha": None}, "alpha"), ({"window": 2.5}, "window"),
    ({"window": True}, "window"), ({"window": "3"}, "window"), ({"window": -1}, "window"),
])
def test_aci_constructor_refuses_non_numeric_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AdaptiveCI(**{"alpha": 0.1, "gamma": 0.01, **kwargs})
    assert AdaptiveCI(np.float64(0.1), gamma=np.float32(0.01), window=np.int64(3)).window == 3


# -- 4. chunk ---------------------------------------------------------------------------------


@pytest.mark.parametrize("chunk", [0, -4, 2.5, "8", True, None])
def test_geodesic_chunk_must_be_a_positive_integer(chunk):
    a = Poses.identity(5)
    with pytest.raises(ValueError, match="chunk"):
        geodesic_score(a, a, chunk=chunk)
    np.testing.assert_array_equal(geodesic_score(a, a, chunk=2.0), geodesic_score(a, a, chunk=np.int64(2)))


# -- 5. fractional k and n --------------------------------------------------------------------


BAD_INTS = [2.5, "3", True, np.nan, None]


def test_check_int_accepts_integers_and_refuses_the_rest():
    assert check_int(np.int64(7), "n") == 7 and type(check_int(np.int32(7), "n")) is int
    assert check_int(10.0, "n") == 10 and check_int(np.array(4), "n") == 4
    for bad in BAD_INTS + [np.bool_(True), 1e400]:
        with pytest.raises(ValueError, match="n: must be an integer"):
            check_int(bad, "n")
    with pytest.raises(ValueError, match="n: must be an integer >= 1, got 0"):
        check_int(0, "n", minimum=1)


@pytest.mark.parametrize("bad", BAD_INTS)
def test_horizons_are_never_truncated(dataset, bad):
    video = dataset["P02"].videos[0]
    cv = ConstantVelocity()
    for call in (lambda: cv.predict(video, bad), lambda: cv.predict_many(video, [bad]),
                 lambda: valid_anchors(video, bad),
                 lambda: get_predictor("sift").predict_many(video, [bad]),
                 lambda: predict_dataset(dataset, "const-vel", ks=[bad], cache_dir=None, workers=1, progress=False),
                 lambda: motion_statistics(video, horizons=(bad,)),
                 lambda: displacement_coverage(video, k=bad)):
        with pytest.raises(ValueError, match=r"\bk\b|horizons|ks"):
            call()
    # integral values of other types are the same horizon
    _same(cv.predict(video, np.int64(10)), cv.predict(video, 10))
    _same(cv.predict(video, 10.0), cv.predict(video, 10))


@pytest.mark.parametrize("bad", BAD_INTS)
def test_counts_are_never_truncated(tmp_path, bad):
    v = np.arange(40.0)
    for name, call in (("n_bins", lambda: quantile_bins(v, n_bins=bad)),
                       ("n_bins", lambda: fit_bin_edges(v, n_bins=bad)),
                       ("n_bins", lambda: stratified_coverage(v < 30, v, n_bins=bad)),
                       ("n", lambda: conformal_rank(bad, 0.1)),
                       ("n", lambda: SplitCP(0.1).calibrate(v).threshold(n=-1 if bad is None else bad)),
                       ("window", lambda: ConstantVelocity(window=bad)),
                       ("frames", lambda: make_synthetic(tmp_path, participants=["P02"], frames=bad, render=False,
                                                         progress=False))):
        with pytest.raises(ValueError, match=name):
            call()
    assert not any(tmp_path.iterdir())                # nothing half-made by a refused call


def test_displacement_coverage_counts_are_integers(dataset):
    video = dataset["P02"].videos[0]
    for kw, name in (({"n_splits": 2.5}, "n_splits"), ({"n_bins": "4"}, "n_bins"), ({"n_splits": True}, "n_splits")):
        with pytest.raises(ValueError, match=name):
            displacement_coverage(video, k=10, **kw)


# -- 6. a tiny sigma is a bad sigma -----------------------------------------------------------


def test_a_tiny_sigma_is_named_not_blamed_on_the_score():
    scores = np.array([1.0, 2e3, 3.0, 4.0])
    sigma = np.array([1.0, 1e-306, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"^sigma: too small at index 1") as err:
        SplitCP(0.1).calibrate(scores, sigma=sigma)
    assert "scores" not in str(err.value)
    cp = SplitCP(0.1)
    with pytest.raises(ValueError, match="sigma"):
        cp.calibrate(scores, sigma=sigma)
    assert not hasattr(cp, "mode_") and not hasattr(cp, "normalized_")   # still uncalibrated
    with pytest.raises(ValueError, match=r"^sigma: must be finite and > 0, got 0.0 at index 2"):
        SplitCP(0.1).calibrate(scores, sigma=[1.0, 1.0, 0.0, 1.0])
    cp = SplitCP(0.2).calibrate(np.arange(1.0, 30.0), sigma=np.ones(29))
    with pytest.raises(ValueError, match=r"^sigma: too large at index 1"):
        cp.threshold(sigma=[1.0, 1e308])
    with pytest.raises(ValueError, match=r"^sigma: too large at index 1"):
        cp.covers([1.0, 1.0], sigma=[1.0, 1e308])
    aci = AdaptiveCI(0.1).calibrate([1.0, 2.0])
    with pytest.raises(ValueError, match=r"^sigma: too small at index 2"):
        aci.run([1.0, 1.0, 1e10], sigma=[1.0, 1.0, 1e-320])
    assert aci.alpha_t == 0.1


# -- 7. non-real input to the conformal API ---------------------------------------------------


NON_REAL = {"booleans": ([True, False, True] * 10, r"got a boolean \(True\) at index 0"),
            "boolean array": (np.ones(30, dtype=bool), r"got booleans \(dtype bool\)"),
            "strings of digits": ([str(i) for i in range(30)], r"got a string \('0'\) at index 0"),
            "string array": (np.arange(30).astype(str), r"got strings \(dtype <U"),
            "complex": (np.arange(30) + 1j, r"got complex numbers \(dtype complex128\)"),
            "one complex in a list": ([1.0] * 29 + [2 + 3j], r"got a complex number \(\(2\+3j\)\) at index 29"),
            "a boolean among floats": ([1.0] * 29 + [True], r"got a boolean \(True\) at index 29")}


@pytest.mark.parametrize("probe", list(NON_REAL))
def test_split_cp_refuses_non_real_scores_and_sigma_by_name(probe):
    bad, message = NON_REAL[probe]
    cp = SplitCP(0.1)
    with pytest.raises(ValueError, match=r"^scores: must be real numbers, " + message):
        cp.calibrate(bad)
    assert not hasattr(cp, "mode_")
    with pytest.raises(ValueError, match=r"^sigma: must be real numbers, " + message):
        cp.calibrate(np.arange(1.0, 31.0), sigma=bad)
    ok = SplitCP(0.1).calibrate(np.arange(1.0, 31.0))
    with pytest.raises(ValueError, match=r"^scores: must be real numbers"):
        ok.covers(bad)
    # real numbers of any numeric type are the same scores
    assert SplitCP(0.1).calibrate(list(range(1, 31))).q_hat_ == ok.q_hat_
