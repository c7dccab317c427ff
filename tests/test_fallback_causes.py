"""Every predictor fallback records its cause; the prediction cache key covers the image source.

Covers :attr:`Prediction.fallback_cause` (vocabulary, validation, ``thin_anchors``, the
prediction cache), the two-view predictors' failure paths (``few_matches``,
``few_inliers``, ``degenerate``), :func:`fallback_table` and the reports built on it, and
the one content hash of a video shared by the prediction and embedding caches. The depth
predictor's causes are tested in ``test_depth.py`` (next to its scenes).
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pandas as pd
import pytest

import egocp.predictors as predictors
from egocp.data import Camera, JpegFrames, Video, load_epic_fields, make_synthetic
from egocp.data.identity import source_identity, video_content_hash
from egocp.data.synthetic import KitchenRenderer, RenderSettings, SyntheticFrames, default_kitchen, look_rotation
from egocp.difficulty.backbones import video_key
from egocp.geometry import Poses
from egocp.predictors import (
    FALLBACK_CAUSES,
    ConstantVelocity,
    Prediction,
    SiftPredictor,
    TwoViewPredictor,
    fallback_counts,
    fallback_table,
    predict_dataset,
)
from egocp.predictors.base import CAUSE_DTYPE, thin_anchors
from egocp.predictors.cache import cache_path, load_prediction, save_prediction, video_fingerprint
from egocp.predictors.matching import essential_relative_pose

SIZE = (228, 128)


def _camera(w=SIZE[0], h=SIZE[1]) -> Camera:
    f = 0.55 * w
    return Camera(w, h, (f, f, w / 2, h / 2, 0.0, 0.0, 0.0, 0.0))


def _prediction(vid: str, k: int, causes, backend: str = "test") -> Prediction:
    """A prediction with identity poses whose fallbacks are where ``causes`` is non-empty."""
    causes = np.asarray(causes, dtype=CAUSE_DTYPE)
    n = len(causes)
    return Prediction(vid, k, np.arange(2, n + 2), Poses.identity(n), Poses.identity(n), causes != "", backend,
                      causes)


# -- the field ------------------------------------------------------------------------------

def test_vocabulary_fits_the_dtype_and_has_no_duplicates():
    assert len(set(FALLBACK_CAUSES)) == len(FALLBACK_CAUSES) and "" not in FALLBACK_CAUSES
    stored = np.asarray(FALLBACK_CAUSES, dtype=CAUSE_DTYPE)
    assert stored.tolist() == list(FALLBACK_CAUSES)          # nothing truncated
    assert {"few_matches", "few_inliers", "degenerate", "pnp_failed", "no_scale", "no_depth_points"} \
        <= set(FALLBACK_CAUSES)


def test_causes_default_to_empty_without_fallbacks_and_unspecified_at_fallbacks():
    n = 4
    plain = Prediction("P01_01", 10, np.arange(n), Poses.identity(n), Poses.identity(n), np.zeros(n, bool), "x")
    assert plain.fallback_cause.dtype == np.dtype(CAUSE_DTYPE) and plain.fallback_cause.tolist() == [""] * n
    fb = np.array([True, False, True, False])
    legacy = Prediction("P01_01", 10, np.arange(n), Poses.identity(n), Poses.identity(n), fb, "x")
    assert legacy.fallback_cause.tolist() == ["unspecified", "", "unspecified", ""]


def test_const_vel_never_falls_back_and_has_no_causes():
    t = np.linspace(0, 1, 30)
    video = Video("P01_01", np.arange(1, 31), Poses(look_rotation(t, 0 * t, 0 * t), np.c_[t, t, t]))
    pred = ConstantVelocity().predict(video, 10)
    assert len(pred) and (pred.fallback_cause == "").all()
    assert fallback_counts(pred) == dict.fromkeys(FALLBACK_CAUSES, 0)


@pytest.mark.parametrize("causes, fallback, message", [
    (["few_matches", ""], [False, False], "anchor 0 has fallback=False"),   # a cause without a fallback
    (["", ""], [True, False], "anchor 0 has fallback=True"),                 # a fallback without a cause
    (["few_matches", "bad_luck"], [True, True], "'bad_luck' is not one of"),
    (["few_matches"], [True, False], r"shape \(1,\), expected \(2,\)"),
])
def test_a_cause_is_given_exactly_where_fallback_is_true(causes, fallback, message):
    with pytest.raises(ValueError, match=message):
        Prediction("P01_01", 10, np.arange(2), Poses.identity(2), Poses.identity(2), np.array(fallback), "x",
                   np.array(causes))


def test_thin_anchors_and_subset_keep_each_anchors_cause():
    causes = ["", "few_matches", "", "degenerate", "few_inliers", "", "no_scale", ""]
    pred = _prediction("P01_01", 10, causes)                  # anchors 2..9
    thin = thin_anchors(pred, 2)                              # anchors 2, 4, 6, 8
    assert thin.anchors.tolist() == [2, 4, 6, 8]
    assert thin.fallback_cause.tolist() == ["", "", "few_inliers", "no_scale"]
    assert (thin.fallback == (thin.fallback_cause != "")).all()
    head = pred.subset(slice(2))
    assert head.fallback_cause.tolist() == ["", "few_matches"] and len(head) == 2


def test_fallback_counts_add_up_over_predictions():
    a = _prediction("P01_01", 10, ["", "few_matches", "few_matches", "degenerate"])
    b = _prediction("P01_02", 10, ["no_scale", ""])
    counts = fallback_counts([a, b])
    assert list(counts) == list(FALLBACK_CAUSES)
    assert counts["few_matches"] == 2 and counts["degenerate"] == 1 and counts["no_scale"] == 1
    assert sum(counts.values()) == a.n_fallback + b.n_fallback == 4


# -- the cache ------------------------------------------------------------------------------

def test_causes_round_trip_through_the_cache_without_pickle(tmp_path):
    pred = _prediction("P03_01", 20, ["", "few_inliers", "no_depth_points", "", "pnp_failed"], "sift")
    path = tmp_path / "entry.npz"
    save_prediction(path, pred, {"name": "sift"})
    with np.load(path, allow_pickle=False) as z:              # a pickled object array would refuse here
        assert z["fallback_cause"].dtype.kind == "U"
    back = load_prediction(path)
    assert back.fallback_cause.tolist() == pred.fallback_cause.tolist()
    assert back.fallback.tolist() == pred.fallback.tolist() and back.backend == "sift"


def test_a_cached_two_view_prediction_keeps_its_causes(tmp_path):
    video = _mixed_video()
    first = predict_dataset([video], "sift", ks=[3], config={"progress": False}, cache_dir=tmp_path, workers=1,
                            progress=False)[(video.id, 3)]
    again = predict_dataset([video], "sift", ks=[3], config={"progress": False}, cache_dir=tmp_path, workers=1,
                            progress=False)[(video.id, 3)]
    assert type(again) is Prediction                          # read from the cache, not recomputed
    assert again.fallback_cause.tolist() == first.fallback_cause.tolist()
    assert set(first.fallback_cause) == {"", "few_matches"}


# -- two-view failure paths -----------------------------------------------------------------

class Uniform:
    """Frame source: every frame is one flat grey (no keypoints at all)."""

    def read(self, video_id, frame):
        return np.full((SIZE[1], SIZE[0], 3), 128, np.uint8)


class TableOrBlank:
    """Frame source: the rendered kitchen table, except ``blank`` frames, which are flat grey."""

    def __init__(self, video_poses: Poses, frames, blank):
        self.poses, self.frames, self.blank = video_poses, np.asarray(frames), set(blank)
        self.renderer = KitchenRenderer(default_kitchen(0), SIZE[0], SIZE[1], _camera().K,
                                        RenderSettings(noise=0.0, blur=False), seed=0)
        self.memo = {}

    def read(self, video_id, frame):
        if frame in self.blank:
            return Uniform().read(video_id, frame)
        if frame not in self.memo:
            i = int(np.searchsorted(self.frames, frame))
            self.memo[frame] = self.renderer.render(self.poses.R[i], self.poses.c[i], 0, frame, with_depth=False)
        return self.memo[frame]


def _table_poses(n: int) -> Poses:
    t = np.linspace(0, 1, n)
    R = look_rotation(np.pi / 2 + 0.2 * (t - 0.5), np.full(n, -1.0), 0.05 * t)
    c = np.stack([2100 + 160 * (t - 0.5), 900 + 50 * t, np.full(n, 1500.0)], axis=1)
    return Poses(R, c)


def _mixed_video() -> Video:
    """Frames 1..10 at the textured table; frames 5 and 9 are blank (anchors 2, 6 at k=3 meet them)."""
    frames = np.arange(1, 11)
    poses = _table_poses(len(frames))
    return Video("P90_01", frames, poses, _camera(), TableOrBlank(poses, frames, blank={5, 9}))


def test_sift_on_uniform_images_records_few_matches():
    video = Video("P90_01", np.arange(1, 16), _table_poses(15), _camera(), Uniform())
    pred = SiftPredictor(progress=False).predict(video, 10)
    assert len(pred) == 4 and pred.fallback.all() and (pred.n_matches == 0).all()
    assert pred.fallback_cause.tolist() == ["few_matches"] * 4
    assert fallback_counts(pred)["few_matches"] == 4


def test_causes_sit_exactly_on_the_anchors_that_fell_back():
    video = _mixed_video()
    pred = SiftPredictor(progress=False).predict(video, 3)    # anchors 2..7 (frame 1 is history)
    blank = np.isin(pred.anchors, [5, 9]) | np.isin(pred.anchors + 3, [5, 9])
    assert blank.any() and (~blank).any()
    assert pred.fallback_cause[blank].tolist() == ["few_matches"] * int(blank.sum())
    assert not pred.fallback[~blank].any() and (pred.fallback_cause[~blank] == "").all()


class RandomMatcher:
    """A matcher whose matches are uniformly random pixel pairs (no geometry relates them)."""

    backend = "random"

    def __init__(self, n: int = 200, seed: int = 0):
        self.n, self.seed = n, seed

    def config(self):
        return {"matcher": "random", "n": self.n, "seed": self.seed}

    def features(self, image):
        return None

    def match(self, fa, fb):
        rng = np.random.default_rng(self.seed)
        hi = np.array(SIZE, float)
        return rng.uniform(0, hi, (self.n, 2)), rng.uniform(0, hi, (self.n, 2))


def test_random_matches_fit_a_model_with_too_few_inliers():
    video = Video("P90_01", np.arange(1, 16), _table_poses(15), _camera(), Uniform())
    pred = TwoViewPredictor(RandomMatcher(), min_inliers=30, progress=False).predict(video, 10)
    assert (pred.n_matches == 200).all() and (pred.n_inliers >= 5).all() and (pred.n_inliers < 30).all()
    assert pred.fallback_cause.tolist() == ["few_inliers"] * len(pred)
    # the same geometry passes a lower bar: the cause comes from min_inliers, not from chance
    lenient = TwoViewPredictor(RandomMatcher(), min_inliers=5, progress=False).predict(video, 10)
    assert not lenient.fallback.any() and (lenient.fallback_cause == "").all()


def test_essential_relative_pose_names_each_failure():
    cam = _camera()
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, np.array(SIZE, float), (100, 2))
    assert essential_relative_pose(pts[:4], pts[:4] + 1, cam, return_cause=True) == (None, "few_matches")
    same = np.tile([[50.0, 60.0]], (40, 1))                  # one scene point: no essential matrix
    assert essential_relative_pose(same, same + 3, cam, return_cause=True) == (None, "degenerate")
    assert essential_relative_pose(same, same + 3, cam) is None  # the default form is unchanged
    g, why = essential_relative_pose(*RandomMatcher().match(None, None), cam, return_cause=True)
    assert why == "" and g is not None and g.n_inliers >= 5


def test_essential_relative_pose_opencv_failures(monkeypatch):
    cam = _camera()
    pa, pb = RandomMatcher().match(None, None)

    def raises(*a, **kw):
        raise cv2.error("boom")

    with monkeypatch.context() as m:
        m.setattr(cv2, "findEssentialMat", raises)
        assert essential_relative_pose(pa, pb, cam, return_cause=True) == (None, "degenerate")
    with monkeypatch.context() as m:                          # a model that only 3 matches support
        mask = np.zeros((len(pa), 1), np.uint8)
        mask[:3] = 1
        m.setattr(cv2, "findEssentialMat", lambda *a, **kw: (np.eye(3), mask))
        assert essential_relative_pose(pa, pb, cam, return_cause=True) == (None, "few_inliers")
    with monkeypatch.context() as m:                          # a zero-length translation
        real = cv2.recoverPose
        m.setattr(cv2, "recoverPose", lambda *a, **kw: (lambda r: (r[0], r[1], np.zeros((3, 1)), *r[3:]))(
            real(*a, **kw)))
        assert essential_relative_pose(pa, pb, cam, return_cause=True) == (None, "degenerate")


# -- fallback_table and the reports ---------------------------------------------------------

@pytest.fixture
def table_input():
    sift = {("P02_01", 10): _prediction("P02_01", 10, ["", "few_matches", "few_inliers", ""]),
            ("P02_02", 10): _prediction("P02_02", 10, ["degenerate", "", "", "", "", ""]),
            ("P10_01", 10): _prediction("P10_01", 10, ["", ""]),
            ("P02_01", 20): _prediction("P02_01", 20, ["few_matches", "few_matches"]),
            ("P10_01", 20): _prediction("P10_01", 20, [])}
    depth = {("P02_01", 10): _prediction("P02_01", 10, ["no_scale", "pnp_failed", "", "no_depth_points"])}
    return {"sift": sift, "monodepth2": depth}


def test_fallback_table_rows_and_numbers_add_up(table_input):
    t = fallback_table(table_input)
    assert list(t.columns) == ["predictor", "participant", "k", "anchors", "fallback", *FALLBACK_CAUSES]
    assert list(zip(t.predictor, t.participant, t.k)) == [
        ("sift", "P02", 10), ("sift", "P02", 20), ("sift", "P10", 10), ("sift", "P10", 20),
        ("monodepth2", "P02", 10)]
    row = t.iloc[0]                                            # P02 at k=10: 10 anchors over two videos
    assert row.anchors == 10 and row.fallback == pytest.approx(0.3)
    assert row.few_matches == pytest.approx(0.1) and row.few_inliers == pytest.approx(0.1)
    assert row.degenerate == pytest.approx(0.1) and row.no_scale == 0
    assert t.iloc[1].few_matches == 1.0 and t.iloc[3].anchors == 0 and t.iloc[3].fallback == 0
    np.testing.assert_allclose(t[list(FALLBACK_CAUSES)].sum(axis=1), t.fallback, atol=1e-12)
    counts = fallback_table(table_input, fractions=False)
    assert (counts[list(FALLBACK_CAUSES)].sum(axis=1) == counts.fallback).all()
    assert counts.fallback.tolist() == [3, 2, 0, 0, 3]
    assert (counts.fallback.to_numpy() == np.round(t.fallback * t.anchors).astype(int)).all()


def test_fallback_table_of_one_predictor_and_of_some_participants(table_input):
    flat = fallback_table(table_input["sift"], name="sift")
    pd.testing.assert_frame_equal(flat, fallback_table({"sift": table_input["sift"]}))
    assert set(fallback_table(table_input["sift"]).predictor) == {"test"}      # default label: the backend
    only = fallback_table(table_input, participants=["P10"])
    assert set(only.participant) == {"P10"} and len(only) == 2
    assert fallback_table({}).empty


def test_prediction_overview_reports_causes(table_input):
    from egocp.study.anchors import prediction_overview

    ov = prediction_overview(table_input, [10, 20])
    assert list(zip(ov.predictor, ov.k)) == [("sift", 10), ("sift", 20), ("monodepth2", 10), ("monodepth2", 20)]
    sift10 = ov.iloc[0]
    assert sift10.anchors == 12 and sift10.fallback == pytest.approx(3 / 12)
    assert sift10.few_matches == pytest.approx(1 / 12) and sift10.backend == "test"
    np.testing.assert_allclose(ov[list(FALLBACK_CAUSES)].sum(axis=1), ov.fallback, atol=1e-12)
    assert ov.iloc[3].anchors == 0 and ov.iloc[3].fallback == 0
    per = prediction_overview(table_input, [10], by_participant=True)
    assert list(zip(per.predictor, per.participant)) == [("sift", "P02"), ("sift", "P10"), ("monodepth2", "P02")]
    ref = fallback_table(table_input)
    ref = ref[ref.k == 10].reset_index(drop=True)
    np.testing.assert_allclose(per[list(FALLBACK_CAUSES)], ref[list(FALLBACK_CAUSES)])


class HalfFallback(ConstantVelocity):
    """Const-vel that pretends every other anchor failed to match."""

    name = "half"

    def predict(self, video, k):
        p = super().predict(video, k)
        cause = np.where(np.arange(len(p)) % 2 == 1, "few_matches", "")
        return Prediction(p.video_id, p.k, p.anchors, p.pred, p.true, cause != "", "half", cause)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn")
    make_synthetic(root, participants=["P02", "P07"], frames=300, render=False, progress=False)
    return root, load_epic_fields(root)


def test_run_json_records_fallback_rates_by_cause(tiny, tmp_path, monkeypatch):
    from egocp.study.run import pipeline as R
    from egocp.study.run.profiles import Profile

    monkeypatch.setitem(predictors.registry.REGISTRY, "half", HalfFallback)
    _, dataset = tiny
    profile = Profile("test", 300, {"const-vel": {}, "half": {}}, horizons=(10, 20))
    out = R.run_predictions(dataset, profile, R.Layout(tmp_path), workers=1, scheduler=None)
    json.dumps(out)                                            # run.json must serialise it
    half = out["half"]["fallback_by_cause"]
    assert [(r["participant"], r["k"]) for r in half] == [("P02", 10), ("P02", 20), ("P07", 10), ("P07", 20)]
    for r in half:
        assert set(r) == {"participant", "k", "anchors", "fallback", "few_matches"}   # causes that occur
        assert r["few_matches"] == pytest.approx(r["fallback"]) and 0.4 < r["fallback"] <= 0.5
    assert sum(r["anchors"] for r in half) == out["half"]["predictions"]
    assert all(set(r) == {"participant", "k", "anchors", "fallback"} and r["fallback"] == 0
               for r in out["const-vel"]["fallback_by_cause"])


def test_the_anchor_table_carries_the_causes_and_the_gap_table_counts_them(tiny):
    from egocp.study.anchors import anchor_table
    from egocp.study.tables.gap import gap_table

    _, dataset = tiny
    preds = {"half": {(v.id, 10): HalfFallback().predict(v, 10) for p in dataset.values() for v in p.videos}}
    rows = anchor_table(dataset, preds)
    rows = rows[rows.participant == "P02"]
    expected = np.concatenate([preds["half"][(v.id, 10)].fallback_cause for v in dataset["P02"].videos])
    assert rows.fallback_cause.tolist() == expected.tolist()
    assert ((rows.fallback_cause != "") == rows.fallback).all()
    gap = gap_table(dataset, preds, ks=[10], progress=False).set_index("participant")
    assert gap.loc["P02", "n_fallback"] == int(rows.fallback.sum())


# -- the content hash of a video ------------------------------------------------------------

def test_the_cache_key_covers_the_synthetic_image_source(tiny, tmp_path):
    root, dataset = tiny
    video = dataset["P02"].videos[0]
    src = video.images
    assert isinstance(src, SyntheticFrames)
    base = video_fingerprint(video)
    assert base == video_key(video) == video_content_hash(video)      # one hash for both caches

    def with_meta(**change):
        return Video(video.id, video.frames, video.poses, video.camera,
                     SyntheticFrames({**src.meta, **change}, video, root))

    settings = dict(src.meta["render_settings"])
    first = next(iter(settings))
    changed = {"generator_version": "0.0-old", "seed": src.meta["seed"] + 1, "rendered": not src.meta["rendered"],
               "render_settings": {**settings, first: "changed"}, "scene": {"other": "kitchen"}}
    cfg = ConstantVelocity().config()
    for key, value in changed.items():
        other = with_meta(**{key: value})
        assert video_fingerprint(other) != base, key
        assert video_key(other) == video_fingerprint(other), key
        assert cache_path(tmp_path, other, cfg, 10) != cache_path(tmp_path, video, cfg, 10), key
    assert video_fingerprint(with_meta()) == base                     # the same world, the same key
    elsewhere = Video(video.id, video.frames, video.poses, video.camera, SyntheticFrames(src.meta, video, tmp_path))
    assert video_fingerprint(elsewhere) != base                       # frames on disk elsewhere


def test_a_new_synthetic_world_never_hits_old_cache_entries(tiny, tmp_path):
    root, dataset = tiny
    video = dataset["P02"].videos[0]
    newer = Video(video.id, video.frames, video.poses, video.camera,
                  SyntheticFrames({**video.images.meta, "generator_version": "999"}, video, root))
    predict_dataset([video], "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    assert len(list(tmp_path.rglob("*.npz"))) == 1
    predict_dataset([video], "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    assert len(list(tmp_path.rglob("*.npz"))) == 1                    # the same world: a hit
    predict_dataset([newer], "const-vel", ks=[10], cache_dir=tmp_path, workers=1, progress=False)
    assert len(list(tmp_path.rglob("*.npz"))) == 2                    # a new world: a new entry


def test_jpeg_roots_custom_sources_and_wrappers_are_identified(tmp_path):
    n = 3
    bare = Video("P01_01", np.arange(1, n + 1), Poses.identity(n), _camera())

    def on(images):
        return Video(bare.id, bare.frames, bare.poses, bare.camera, images)

    keys = {video_fingerprint(v) for v in (bare, on(JpegFrames(tmp_path / "a")), on(JpegFrames(tmp_path / "b")),
                                           on(Uniform()))}
    assert len(keys) == 4
    assert video_fingerprint(on(JpegFrames(tmp_path / "a"))) == video_fingerprint(on(JpegFrames(tmp_path / "a")))

    class Cache:
        def __init__(self, inner):
            self.inner = inner

        def read(self, video_id, frame):
            return self.inner.read(video_id, frame)

    wrapped = source_identity(Cache(JpegFrames(tmp_path / "a")))
    assert wrapped["inner"] == source_identity(JpegFrames(tmp_path / "a"))
    assert source_identity(Cache(JpegFrames(tmp_path / "a"))) != source_identity(Cache(JpegFrames(tmp_path / "b")))


def test_estimate_or_fallback_keeps_every_anchor_and_names_each_cause(tiny):
    from egocp.predictors.base import estimate_or_fallback

    _, dataset = tiny
    video = dataset["P02"].videos[0]
    base = ConstantVelocity().predict(video, 10)
    n = len(base)
    ok = np.arange(n) % 3 != 0
    R = np.repeat(np.eye(3)[None], n, axis=0)
    c = np.full((n, 3), 7.0)
    cause = np.where(ok, "", np.where(np.arange(n) % 2 == 0, "few_matches", ""))
    pred = estimate_or_fallback(base, ok, R, c, cause, "test-backend")
    np.testing.assert_array_equal(pred.anchors, base.anchors)
    np.testing.assert_array_equal(pred.fallback, ~ok)
    np.testing.assert_allclose(pred.pred.c[ok], 7.0)
    np.testing.assert_allclose(pred.pred.c[~ok], base.pred.c[~ok])          # const-vel's guess where it fell back
    assert set(pred.fallback_cause[~ok]) == {"few_matches", "unspecified"} and (pred.fallback_cause[ok] == "").all()
    assert pred.backend == "test-backend" and pred.true.allclose(base.true)
