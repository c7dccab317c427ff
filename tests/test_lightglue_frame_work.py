"""LightGlue's per-frame work reused across pairs gives kornia's matches to the bit.

:meth:`LightGlueMatcher._pair_matches` starts each pair from the frames' positional encodings
and layer-0 self-attention, computed once per frame; ``reuse_frame_work = False`` runs kornia's
forward on every pair (the reference path). Random networks (no weights needed) with the
matchability and token-confidence heads biased so that point pruning and early stopping both
fire, then, where the real weights are installed, predictions on a rendered synthetic video.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from egocp.predictors import weights as W
from egocp.predictors.matching import LightGlueMatcher, LightGluePredictor, _DeepFeatures

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SIZE = (228, 128)


def _frames(n_frames: int, n_kp: int, dim: int, seed: int) -> list:
    """Random keypoints inside a 228x128 image; each frame's descriptors a noisy copy of the
    previous frame's, so that consecutive frames have true matches."""
    g = torch.Generator().manual_seed(seed)
    desc = torch.randn(n_kp, dim, generator=g)
    out = []
    for _ in range(n_frames):
        kp = torch.rand(n_kp, 2, generator=g) * torch.tensor([SIZE[0] - 1.0, SIZE[1] - 1.0])
        desc = desc + 0.3 * torch.randn(n_kp, dim, generator=g)
        out.append(_DeepFeatures(kp, torch.nn.functional.normalize(desc, dim=1), SIZE))
    return out


def _pairs(matcher, frames, reuse: bool) -> list:
    matcher.reuse_frame_work = reuse
    fresh = [_DeepFeatures(f.kp, f.desc, f.size) for f in frames]   # no work carried between the paths
    return [matcher.match(fresh[i], fresh[j]) for i in range(len(frames)) for j in range(i + 1, len(frames))]


@pytest.mark.parametrize("cfg, confidence_bias, stop, prunes", [
    ({}, 0.0, 4, True),                                         # the default: 4 layers, point pruning
    ({"n_layers": 6, "depth_confidence": 0.5}, 1.5, 2, False),  # early stopping after layer 2 of 6
    ({"n_layers": 3, "width_confidence": -1.0}, 0.0, 3, False), # no pruning
])
def test_reused_frame_work_gives_kornias_matches_to_the_bit(cfg, confidence_bias, stop, prunes):
    torch.manual_seed(0)
    m = LightGlueMatcher(pretrained=False, filter_threshold=0.0, **cfg)
    lg = m.lightglue
    with torch.no_grad():
        for head in lg.log_assignment:       # matchabilities spread over (0, 1): some fall below 0.01
            head.matchability.weight.mul_(10.0)
        for conf in lg.token_confidence:     # tokens confident enough that early stopping can end the run
            conf.token[0].bias.fill_(confidence_bias)
    frames = _frames(3, 128, lg.conf.input_dim, seed=1)

    def item(f):
        return {"keypoints": f.kp[None], "descriptors": f.desc[None],
                "image_size": torch.tensor([f.size], dtype=torch.float32)}

    with torch.inference_mode():
        out = lg({"image0": item(frames[0]), "image1": item(frames[1])})
    assert out["stop"] == stop
    assert bool((out["prune0"] < out["stop"]).any()) == prunes, "point pruning removed points"
    ref, fast = _pairs(m, frames, False), _pairs(m, frames, True)
    assert sum(len(a) for a, _ in ref) > 100, "the random network still matches points"
    for (ra, rb), (fa, fb) in zip(ref, fast):
        assert np.array_equal(ra, fa) and np.array_equal(rb, fb)


def test_frame_work_is_computed_once_per_frame():
    torch.manual_seed(0)
    m = LightGlueMatcher(pretrained=False)
    frames = _frames(3, 64, m.lightglue.conf.input_dim, seed=2)
    calls = []
    layer0 = m.lightglue.transformers[0].self_attn
    handle = layer0.register_forward_hook(lambda *a: calls.append(1))
    try:
        for i, j in [(0, 1), (0, 2), (1, 2)]:
            m.match(frames[i], frames[j])
    finally:
        handle.remove()
    assert len(calls) == 3, "layer 0's self-attention runs once per frame, not once per pair and side"


class _Rendered:
    """A constant-twist walk past a kitchen station, each frame rendered once."""

    def __init__(self, n: int):
        from egocp.data.model import Camera
        from egocp.data.synthetic import KitchenRenderer, RenderSettings, default_kitchen, look_rotation
        from egocp.geometry import Poses, compose, se3_exp

        st = default_kitchen(0).stations[0]
        c = np.array([*st.stand, 1500.0])
        d = np.array(st.target, float) - c
        P = [Poses(look_rotation(np.array([np.arctan2(d[1], d[0])]),
                                 np.array([np.arctan2(d[2], np.hypot(d[0], d[1]))]), np.zeros(1)), c[None])]
        step = se3_exp(np.array([[3.0, -1.0, 1.5, 0.002, 0.004, -0.001]]))
        for _ in range(n - 1):
            P.append(compose(P[-1], step))
        self.poses = Poses.concatenate(P)
        f = 0.55 * SIZE[0]
        self.camera = Camera(SIZE[0], SIZE[1], (f, f, SIZE[0] / 2, SIZE[1] / 2, 0.0, 0.0, 0.0, 0.0))
        self.renderer = KitchenRenderer(default_kitchen(0), SIZE[0], SIZE[1], self.camera.K,
                                        RenderSettings(noise=0.0, blur=False), seed=0)
        self.cache = {}

    def read(self, video_id, frame):
        if frame not in self.cache:
            i = int(frame) - 1
            self.cache[frame] = self.renderer.render(self.poses.R[i], self.poses.c[i], 0, int(frame), with_depth=False)
        return self.cache[frame]


@pytest.mark.skipif(not all(W.lightglue_weights_status().values()),
                    reason="LightGlue weights not installed (egocp weights install lightglue)")
def test_predictions_with_real_weights_equal_the_reference_path():
    from egocp.data import Video
    from egocp.study.run.profiles import FAST_LIGHTGLUE

    src = _Rendered(31)
    video = Video("S00_01", np.arange(1, 32), src.poses, src.camera, src)
    p = LightGluePredictor(**FAST_LIGHTGLUE, anchor_stride=10, progress=False)
    p.matcher.reuse_frame_work = False
    ref = p.predict_many(video, [10, 20])
    p.matcher.reuse_frame_work = True
    fast = p.predict_many(video, [10, 20])
    assert sum(len(r) - r.n_fallback for r in ref.values()) == 3, "three anchors with real matches"
    for k in ref:
        a, b = ref[k], fast[k]
        for name in ("anchors", "n_matches", "n_inliers", "fallback"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.array_equal(a.pred.R, b.pred.R) and np.array_equal(a.pred.c, b.pred.c)
