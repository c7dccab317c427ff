"""MonoDepth2 network, depth sources and the depth + PnP predictor ("monodepth2")."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from egocp.data import Camera, Video
from egocp.data.synthetic import KitchenRenderer, RenderSettings, SyntheticFrames, default_kitchen, look_rotation
from egocp.geometry import Poses, rotation_angle
from egocp.predictors import ConstantVelocity
from egocp.predictors.depth import (
    DepthSource,
    ExactDepth,
    MonoDepth2Network,
    MonoDepth2Predictor,
    SimulatedDepth,
    lift_points,
)
from egocp.predictors.matching import SiftMatcher
from egocp.predictors.monodepth2 import MonoDepth2, disp_to_depth, expected_keys, load_monodepth2

# -- the network --------------------------------------------------------------------------

#: Representative keys of the reference checkpoints and their shapes (ResNet-18 encoder,
#: decoder.0-9 = ConvBlocks ("upconv", 4, 0), ("upconv", 4, 1), ..., ("upconv", 0, 1);
#: decoder.10-13 = ("dispconv", 0..3)).
EXPECTED_ENCODER = {
    "encoder.conv1.weight": (64, 3, 7, 7),
    "encoder.bn1.running_mean": (64,),
    "encoder.layer1.0.conv1.weight": (64, 64, 3, 3),
    "encoder.layer2.0.downsample.0.weight": (128, 64, 1, 1),
    "encoder.layer2.0.downsample.1.running_var": (128,),
    "encoder.layer3.1.bn1.weight": (256,),
    "encoder.layer4.1.bn2.running_var": (512,),
    "encoder.fc.weight": (1000, 512),
}
EXPECTED_DECODER = {
    "decoder.0.conv.conv.weight": (256, 512, 3, 3),  # upconv 4,0: 512 -> 256
    "decoder.1.conv.conv.weight": (256, 512, 3, 3),  # upconv 4,1: 256 + skip 256
    "decoder.2.conv.conv.weight": (128, 256, 3, 3),  # upconv 3,0
    "decoder.3.conv.conv.weight": (128, 256, 3, 3),  # upconv 3,1: 128 + skip 128
    "decoder.8.conv.conv.weight": (16, 32, 3, 3),  # upconv 0,0
    "decoder.9.conv.conv.bias": (16,),  # upconv 0,1: no skip
    "decoder.10.conv.weight": (1, 16, 3, 3),  # dispconv 0
    "decoder.13.conv.weight": (1, 128, 3, 3),  # dispconv 3
}


# small CPU networks: one torch thread is fastest and immune to oversubscribed cores
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _random_model(height=64, width=96, seed=0) -> MonoDepth2:
    torch.manual_seed(seed)
    m = MonoDepth2(height, width)
    with torch.no_grad():  # non-trivial BatchNorm statistics, so that loading them matters
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.1, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.1, 0.1)
    return m.eval()


def _save_reference_layout(m: MonoDepth2, folder):
    folder.mkdir(parents=True, exist_ok=True)
    enc = m.encoder.state_dict()
    enc["height"], enc["width"], enc["use_stereo"] = m.height, m.width, False
    torch.save(enc, folder / "encoder.pth")
    torch.save(m.depth.state_dict(), folder / "depth.pth")


def test_checkpoint_key_layout():
    keys = expected_keys()
    enc = MonoDepth2(64, 64).encoder.state_dict()
    dec = MonoDepth2(64, 64).depth.state_dict()
    for k, shape in EXPECTED_ENCODER.items():
        assert k in keys["encoder.pth"] and tuple(enc[k].shape) == shape, k
    for k, shape in EXPECTED_DECODER.items():
        assert k in keys["depth.pth"] and tuple(dec[k].shape) == shape, k
    assert len(keys["depth.pth"]) == 28  # 10 ConvBlocks + 4 dispconvs, weight + bias
    assert keys["depth.pth"][-1] == "decoder.13.conv.bias"
    assert all(k.startswith("encoder.") for k in keys["encoder.pth"])


def test_network_round_trip(tmp_path):
    m = _random_model()
    _save_reference_layout(m, tmp_path / "w")
    loaded = load_monodepth2(tmp_path / "w")
    assert (loaded.height, loaded.width) == (64, 96)
    rgb = np.random.default_rng(1).integers(0, 256, size=(128, 228, 3), dtype=np.uint8)
    d0, d1 = m.predict_depth(rgb), loaded.predict_depth(rgb)
    assert d1.shape == (128, 228) and d1.dtype == np.float32
    np.testing.assert_allclose(d1, d0, rtol=1e-6)
    assert np.all((d1 >= 0.1 - 1e-6) & (d1 <= 100 + 1e-3))
    x = torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        np.testing.assert_allclose(loaded(x).numpy(), m(x).numpy(), rtol=1e-6, atol=1e-7)
    # disparity -> depth as the reference: sigmoid 0 -> max_depth, 1 -> min_depth
    _, d = disp_to_depth(torch.tensor([0.0, 1.0]), 0.1, 100.0)
    np.testing.assert_allclose(d.numpy(), [100.0, 0.1], rtol=1e-6)


def test_checkpoint_key_errors_name_the_file(tmp_path):
    m = _random_model()
    _save_reference_layout(m, tmp_path / "missing")
    enc = torch.load(tmp_path / "missing" / "encoder.pth", weights_only=True)
    del enc["encoder.layer1.0.conv1.weight"]
    torch.save(enc, tmp_path / "missing" / "encoder.pth")
    with pytest.raises(ValueError, match=r"encoder\.pth.*missing.*encoder\.layer1\.0\.conv1\.weight"):
        load_monodepth2(tmp_path / "missing")

    _save_reference_layout(m, tmp_path / "extra")
    dec = torch.load(tmp_path / "extra" / "depth.pth", weights_only=True)
    dec["decoder.14.conv.weight"] = torch.zeros(1)
    torch.save(dec, tmp_path / "extra" / "depth.pth")
    with pytest.raises(ValueError, match=r"depth\.pth.*unexpected.*decoder\.14\.conv\.weight"):
        load_monodepth2(tmp_path / "extra")


class _NotWeights:  # a pickled Python object: weights_only loading must refuse it
    def __init__(self):
        self.payload = "arbitrary object"


def test_pickle_only_checkpoint_is_refused(tmp_path):
    _save_reference_layout(_random_model(), tmp_path)
    torch.save(_NotWeights(), tmp_path / "depth.pth")
    with pytest.raises(ValueError, match=r"depth\.pth.*weights_only"):
        load_monodepth2(tmp_path)


def test_missing_weights_say_where_to_put_them(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"encoder\.pth and depth\.pth.*" + str(tmp_path.name)):
        MonoDepth2Network(tmp_path)
    # "auto" without weights resolves to the simulated depth (and says so in the config)
    p = MonoDepth2Predictor(depth="auto", weights_dir=tmp_path, progress=False)
    assert p.config()["depth"] == "simulated" and p.backend == "monodepth2-simulated-depth"


# -- synthetic views ------------------------------------------------------------------------

class _MemoFrames(SyntheticFrames):
    """Renders each frame once per test session (the tests reuse the same views)."""

    def __init__(self, video, renderer):
        super().__init__({}, video, None, renderer=renderer)
        self._memo = {}

    def render(self, frame):
        if frame not in self._memo:
            self._memo[frame] = super().render(frame)
        return self._memo[frame]


def _camera(w, h):
    f = 0.55 * w
    return Camera(w, h, (f, f, w / 2.0, h / 2.0, 0.0, 0.0, 0.0, 0.0))


def _view_video(vid, R, c, size, settings=RenderSettings(), frames=None) -> Video:
    cam = _camera(*size)
    frames = np.arange(1, len(R) + 1) if frames is None else frames
    video = Video(vid, frames, Poses(R, c), cam)
    renderer = KitchenRenderer(default_kitchen(0), cam.width, cam.height, cam.K, settings, seed=0)
    video.images = _MemoFrames(video, renderer)
    return video


def _table_view(n=32, size=(456, 256)) -> Video:
    """Looking down at the wooden table while stepping sideways and turning slightly."""
    t = np.linspace(0, 1, n)
    R = look_rotation(np.pi / 2 + 0.2 * (t - 0.5), np.full(n, -1.0), 0.05 * t)
    c = np.stack([2100 + 160 * (t - 0.5), 900 + 50 * t, np.full(n, 1500.0)], axis=1)
    return _view_video("P90_01", R, c, size)


def _blank_wall(n=24) -> Video:
    """Standing at the 'blank_wall' station, facing the plain east wall, noise off."""
    t = np.linspace(0, 1, n)
    R = look_rotation(0.05 * np.sin(3 * t), np.full(n, 0.02), np.zeros(n))
    c = np.stack([3350 + 10 * t, 700 + 30 * t, np.full(n, 1600.0)], axis=1)
    return _view_video("P91_01", R, c, (228, 128), RenderSettings(noise=0.0))


@pytest.fixture(scope="module")
def table():
    return _table_view()


def _errors(pred):
    ok = ~pred.fallback
    rot = np.degrees(rotation_angle(pred.true.R[ok], pred.pred.R[ok]))
    trans = np.linalg.norm(pred.true.c[ok] - pred.pred.c[ok], axis=1)
    return rot, trans


def test_pnp_with_exact_depth_is_accurate(table):
    p = MonoDepth2Predictor(depth="exact", progress=False)
    assert p.scale == "none"  # exact depth is metric
    pred = p.predict(table, 10)
    assert pred.backend == "monodepth2-exact-depth"
    assert len(pred) == 32 - 10 - 1 and pred.n_fallback == 0
    rot, trans = _errors(pred)
    print(f"exact depth, k=10: median rotation error {np.median(rot):.4f} deg, "
          f"median translation error {np.median(trans):.2f} mm")
    assert np.median(rot) < 0.1
    assert np.median(trans) < 5.0  # mm, the camera moves ~50 mm in 10 frames at ~1.4 m
    cv = ConstantVelocity().predict(table, 10)
    np.testing.assert_array_equal(pred.anchors, cv.anchors)
    assert pred.true.allclose(cv.true)


def test_lift_points_recovers_rendered_geometry(table):
    """Back-projected matches land on the scene: reprojection with the true pose is sub-pixel."""
    rgb_a, depth_a = table.images.render(5)
    rgb_b, _ = table.images.render(15)
    sift = SiftMatcher()
    pa, pb = sift.match(sift.features(rgb_a), sift.features(rgb_b))
    X, keep = lift_points(pa, depth_a, table.camera.K)
    assert len(X) > 50
    A, B = table.poses[4], table.poses[14]
    Xw = X @ A.R[0].T + A.c[0]
    Xb = (Xw - B.c[0]) @ B.R[0]
    proj = Xb[:, :2] / Xb[:, 2:] @ np.diag(table.camera.K.diagonal()[:2]) + table.camera.K[:2, 2]
    assert np.median(np.linalg.norm(proj - pb[keep], axis=1)) < 1.0


def test_simulated_depth_is_scaled_smoothly_perturbed_and_deterministic(table):
    sim = SimulatedDepth(seed=3)
    exact = ExactDepth()
    d1, d2 = sim.depth(table, 7), SimulatedDepth(seed=3).depth(table, 7)
    np.testing.assert_array_equal(d1, d2)  # deterministic per (seed, video, frame)
    assert not np.array_equal(d1, sim.depth(table, 8))
    assert not np.array_equal(d1, SimulatedDepth(seed=4).depth(table, 7))
    s = sim.global_scale(table.id)
    assert s == SimulatedDepth(seed=3).global_scale(table.id) and abs(np.log(s)) > 0.05
    ratios = [sim.depth(table, f) / exact.depth(table, f) for f in (3, 12, 21)]
    for r in ratios:
        rel = r / s  # the error after the global scale
        lo, med, hi = np.percentile(rel, [5, 50, 95])
        assert abs(med - 1) < 0.05 and 0.85 < lo and hi < 1.15, (lo, med, hi)
        assert np.std(rel) > 0.005  # there is an error
    # the same unknown scale in every frame of the video
    meds = [np.median(r) for r in ratios]
    assert np.ptp(meds) / s < 0.05
    # smooth: most of the log-error survives a strong low-pass (few bumps across the frame)
    f, sigma, n = sim.error_terms(table, 7, exact.depth(table, 7), table.image(7))
    assert np.std(f) > 0.005 and np.abs(np.diff(f, axis=1)).max() < 0.01
    assert sigma.min() >= sim.noise and sigma.max() <= sim.noise + sim.edge_noise + sim.texture_noise + 1e-6


def test_simulated_depth_predictor_runs_with_causal_scale(table):
    p = MonoDepth2Predictor(depth="simulated", progress=False)
    assert p.scale == "causal" and p.backend == "monodepth2-simulated-depth"
    pred = p.predict(table, 10)
    assert pred.backend == "monodepth2-simulated-depth"
    rot, trans = _errors(pred)
    print(f"simulated depth, k=10: median rotation error {np.median(rot):.4f} deg, median translation "
          f"error {np.median(trans):.2f} mm, fallback {pred.n_fallback}/{len(pred)}")
    assert pred.n_fallback < len(pred) // 2
    assert np.median(rot) < 0.5 and np.median(trans) < 15.0


def test_simulated_depth_refuses_real_videos():
    video = Video("P01_01", np.arange(1, 4), Poses.identity(3), _camera(64, 48))
    with pytest.raises(ValueError, match="SyntheticFrames"):
        SimulatedDepth().depth(video, 1)


def test_textureless_view_falls_back_to_const_vel():
    video = _blank_wall()
    sift = SiftMatcher()
    pa, _ = sift.match(sift.features(video.image(5)), sift.features(video.image(15)))
    assert len(pa) < 20
    for depth in ("exact", "simulated"):
        pred = MonoDepth2Predictor(depth=depth, progress=False).predict(video, 10)
        cv = ConstantVelocity().predict(video, 10)
        assert pred.fallback.all() and pred.n_fallback == len(cv)
        np.testing.assert_array_equal(pred.anchors, cv.anchors)
        assert pred.pred.allclose(cv.pred, atol=0)


class _Counting(DepthSource):
    backend = "monodepth2-exact-depth"
    metric = False  # force the causal scale path (it also reads depth)

    def __init__(self):
        self.calls = {}

    def depth(self, video, frame):
        self.calls[frame] = self.calls.get(frame, 0) + 1
        return ExactDepth().depth(video, frame)


def test_predict_many_computes_each_depth_once():
    t = np.linspace(0, 1, 60)
    R = look_rotation(np.pi + 0.3 * (t - 0.5), np.full(60, -0.35), 0.03 * t)
    c = np.stack([1050 - 150 * t, 1300 + 80 * t, np.full(60, 1600.0)], axis=1)
    keep = np.setdiff1d(np.arange(60), [30, 31, 45])  # registration gaps
    video = _view_video("P92_01", R[keep], c[keep], (228, 128), frames=keep + 1)
    src = _Counting()
    p = MonoDepth2Predictor(depth=src, progress=False)
    out = p.predict_many(video, [10, 20, 30])
    assert sorted(out) == [10, 20, 30]
    assert set(src.calls.values()) == {1}
    anchors = set().union(*(set(out[k].anchors.tolist()) for k in out))
    assert anchors <= set(src.calls)
    assert set(p.feature_calls.values()) == {1}
    for k, pred in out.items():
        cv = ConstantVelocity().predict(video, k)
        np.testing.assert_array_equal(pred.anchors, cv.anchors)
        assert pred.backend == "monodepth2-exact-depth"
    # the same numbers as one horizon at a time (the cache relies on it)
    single = MonoDepth2Predictor(depth=_Counting(), progress=False).predict(video, 20)
    assert single.pred.allclose(out[20].pred, atol=1e-9)
    np.testing.assert_array_equal(single.fallback, out[20].fallback)


def test_network_depth_predictor_runs(tmp_path):
    m = _random_model(64, 96)
    _save_reference_layout(m, tmp_path)
    video = _table_view(n=16, size=(228, 128))
    p = MonoDepth2Predictor(depth="network", weights_dir=tmp_path, progress=False)
    pred = p.predict(video, 5)
    assert pred.backend == "monodepth2-network" and len(pred) == 16 - 5 - 1
    cfg = p.config()
    assert cfg["weights_sha256"] and cfg["weights_dir"] == str(tmp_path)
    again = MonoDepth2Predictor(**{k: v for k, v in cfg.items() if k != "name"}, progress=False)
    assert again.config() == cfg
    with pytest.raises(ValueError, match="weights_sha256"):
        MonoDepth2Predictor(depth="network", weights_dir=tmp_path, weights_sha256="0" * 16)


def test_config_round_trips_and_validates():
    p = MonoDepth2Predictor(depth="simulated", min_inliers=25, progress=False)
    cfg = p.config()
    assert cfg["name"] == "monodepth2" and cfg["min_inliers"] == 25 and cfg["depth"] == "simulated"
    assert cfg["matcher"]["matcher"] == "sift"
    assert MonoDepth2Predictor(**{k: v for k, v in cfg.items() if k != "name"}).config() == cfg
    import json

    json.dumps(cfg)  # a cache key
    with pytest.raises(ValueError, match="min_inliers"):
        MonoDepth2Predictor(min_inliers=2)
    with pytest.raises(ValueError, match="depth"):
        MonoDepth2Predictor(depth="lidar")
    with pytest.raises(ValueError, match="scale"):
        MonoDepth2Predictor(depth="exact", scale="metric")


def test_registry_name():
    from egocp import predictors

    if "monodepth2" not in predictors.registry.REGISTRY:
        pytest.skip("monodepth2 not registered in egocp.predictors yet")
    assert isinstance(predictors.get_predictor("monodepth2", depth="exact"), MonoDepth2Predictor)


def test_anchor_stride_keeps_every_nth_frame_with_identical_predictions(table):
    full = MonoDepth2Predictor(depth="simulated", progress=False).predict_many(table, [2, 4])
    thin_p = MonoDepth2Predictor(depth="simulated", progress=False, anchor_stride=4)
    assert thin_p.config()["anchor_stride"] == 4
    assert "anchor_stride" not in MonoDepth2Predictor(depth="simulated").config()
    thin = thin_p.predict_many(table, [2, 4])
    for k in (2, 4):
        a, b = full[k], thin[k]
        assert len(b) > 0 and np.all(b.anchors % 4 == 0)
        keep = np.isin(a.anchors, b.anchors)
        assert np.array_equal(a.anchors[keep], b.anchors)  # the same anchors, none dropped
        # depth and scale at an anchor only look at the past, so thinning changes nothing there
        np.testing.assert_allclose(b.pred.c, a.pred.c[keep], atol=1e-9)
        np.testing.assert_array_equal(b.fallback, a.fallback[keep])
    with pytest.raises(ValueError, match="anchor_stride"):
        MonoDepth2Predictor(depth="simulated", anchor_stride=0)


def test_scale_stride_pools_fewer_frames_and_costs_fewer_depth_maps(table):
    full = MonoDepth2Predictor(depth="simulated", progress=False, anchor_stride=4)
    full.predict_many(table, [4])
    strided = MonoDepth2Predictor(depth="simulated", progress=False, anchor_stride=4, scale_stride=4)
    assert strided.config()["scale_stride"] == 4
    pred = strided.predict_many(table, [4])[4]
    assert len(strided.depth_calls) < len(full.depth_calls) / 2
    assert all(f % 4 == 0 for f in strided.depth_calls)  # anchors and pooled frames only
    assert pred.n_fallback < len(pred)  # the thinner pool still gives a scale
    with pytest.raises(ValueError, match="scale_stride"):
        MonoDepth2Predictor(depth="simulated", scale_stride=-1)


# -- fallback causes ------------------------------------------------------------------------

class _ConstantDepth(DepthSource):
    """The same z-depth everywhere (NaN: no valid depth at all)."""

    backend = "monodepth2-exact-depth"

    def __init__(self, value: float, metric: bool = True):
        self.value, self.metric = float(value), metric

    def depth(self, video, frame):
        return np.full((video.camera.height, video.camera.width), self.value, np.float32)


@pytest.fixture(scope="module")
def small_table():
    return _table_view(n=16, size=(228, 128))


def _causes(pred) -> set:
    assert ((pred.fallback_cause != "") == pred.fallback).all()   # a cause exactly at each fallback
    return set(pred.fallback_cause[pred.fallback].tolist())


def test_successful_anchors_have_no_cause(small_table):
    pred = MonoDepth2Predictor(depth="exact", progress=False).predict(small_table, 5)
    assert pred.n_fallback < len(pred) and (pred.fallback_cause[~pred.fallback] == "").all()
    _causes(pred)


def test_no_valid_depth_records_no_depth_points(small_table):
    pred = MonoDepth2Predictor(depth=_ConstantDepth(np.nan), scale="none", progress=False).predict(small_table, 5)
    assert pred.fallback.all() and _causes(pred) == {"no_depth_points"}
    # with the causal scale, the past motions fail first: no scale at any anchor
    causal = MonoDepth2Predictor(depth=_ConstantDepth(np.nan, metric=False), progress=False).predict(small_table, 5)
    assert causal.fallback.all() and _causes(causal) == {"no_scale"}


def test_pnp_failures_record_pnp_failed_or_few_inliers(small_table, monkeypatch):
    import egocp.predictors.depth as depth_mod

    monkeypatch.setattr(depth_mod, "solve_pnp", lambda *a, **kw: None)
    pred = MonoDepth2Predictor(depth="exact", progress=False).predict(small_table, 5)
    assert pred.fallback.all() and _causes(pred) == {"pnp_failed"}
    monkeypatch.setattr(depth_mod, "solve_pnp", lambda X, *a, **kw: (np.eye(3), np.zeros(3), np.arange(5)))
    pred = MonoDepth2Predictor(depth="exact", min_inliers=20, progress=False).predict(small_table, 5)
    assert pred.fallback.all() and _causes(pred) == {"few_inliers"}


def test_a_textureless_view_records_few_matches_or_no_scale():
    video = _blank_wall()
    metric = MonoDepth2Predictor(depth="exact", progress=False).predict(video, 10)
    assert metric.fallback.all() and _causes(metric) == {"few_matches"}
    causal = MonoDepth2Predictor(depth="simulated", progress=False).predict(video, 10)
    assert causal.fallback.all() and _causes(causal) == {"no_scale"}
