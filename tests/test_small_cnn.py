"""The small CNN trained from scratch (the Stage-1 baseline) and the thumbnails it reads."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.stats import spearmanr

from egocp.difficulty import TRAINED_BACKBONES, SmallCnnBackbone, ThumbnailBackbone, get_backbone
from egocp.difficulty.models import Stage1Model, TrainConfig
from egocp.difficulty.small_cnn import THUMB_SIZE, CnnConfig, train_small_cnn

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FAST = CnnConfig(max_epochs=25, patience=25)


def squares(n: int, seed: int = 0, size=(128, 228)):
    """Noisy frames with one bright square each, and the log of its side (what the net must see)."""
    rng = np.random.default_rng(seed)
    sides = rng.integers(16, 100, n)
    out = []
    for side in sides:
        im = (rng.random((*size, 3)) * 60).astype(np.uint8)
        y, x = rng.integers(0, size[0] - side + 1), rng.integers(0, size[1] - side + 1)
        im[y: y + side, x: x + side] = 230
        out.append(im)
    return out, np.log(sides.astype(float))


def test_thumbnails_are_the_area_downsampled_frame():
    t = ThumbnailBackbone(progress=False)
    assert t.size == THUMB_SIZE and t.dim == 3 * 32 * 56
    im = np.zeros((128, 228, 3), np.uint8)
    im[..., 0], im[..., 1], im[..., 2] = 255, 51, 0
    e = t.embed_images([im, im])
    assert e.shape == (2, t.dim) and e.dtype == np.float32
    planes = e[0].reshape(3, 32, 56)                     # channel-first: R, G, B planes
    np.testing.assert_allclose(planes.mean(axis=(1, 2)), [1.0, 0.2, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match=r"images\[1\]"):
        t.embed_images([im, im.astype(np.float32)])
    with pytest.raises(ValueError, match="size"):
        ThumbnailBackbone(size=(4, 32))


def test_the_network_learns_what_it_can_see_and_stage1_on_its_features_ranks_it():
    images, y = squares(160)
    train, test = slice(0, 120), slice(120, 160)
    thumbs = ThumbnailBackbone(progress=False).thumbnails(images)
    net, history = train_small_cnn(thumbs[train], y[train], FAST)
    assert history["n_train"] == 96 and history["n_val"] == 24 and len(history["val_loss"]) == FAST.max_epochs
    backbone = SmallCnnBackbone(net, FAST, progress=False)
    assert backbone.name == "small-cnn" and backbone.dim == FAST.feature_dim
    # the network's own prediction ranks the held-out squares
    rho_net = spearmanr(backbone.predict_log(thumbs[test].reshape(40, -1)), y[test]).statistic
    assert rho_net > 0.8, rho_net
    # and Stage 1 trained on its penultimate features (as on any backbone's) does too
    feats = backbone.embed_images(images)
    assert feats.shape == (160, FAST.feature_dim) and (feats >= 0).all()      # after the ReLU
    # (120 rows are two mini-batches an epoch: a larger step than the library's default lets it converge)
    stage1 = Stage1Model.fit(feats[train], y[train], TrainConfig(hidden=(16,), lr=1e-2, max_epochs=200, patience=200))
    rho = spearmanr(stage1.sigma(feats[test]), np.exp(y[test])).statistic
    assert rho > 0.7, rho
    # it learned: the chosen epoch's validation error is a fraction of a constant prediction's
    val = y[train][history["n_train"]:]
    assert min(history["val_loss"]) < 0.2 * np.mean((val - y[train][: history["n_train"]].mean()) ** 2)


def test_training_is_seeded_deterministic_and_leaves_torch_as_it_was():
    images, y = squares(40, seed=1)
    thumbs = ThumbnailBackbone(progress=False).thumbnails(images)
    cfg = CnnConfig(max_epochs=3, threads=1)
    torch.manual_seed(123)
    state, threads = torch.get_rng_state(), torch.get_num_threads()
    a = SmallCnnBackbone(train_small_cnn(thumbs, y, cfg)[0], cfg, progress=False)
    b = SmallCnnBackbone(train_small_cnn(thumbs, y, cfg)[0], cfg, progress=False)
    assert torch.equal(torch.get_rng_state(), state) and torch.get_num_threads() == threads
    assert a.identity() == b.identity()
    np.testing.assert_array_equal(a.embed_images(images[:5]), b.embed_images(images[:5]))
    c = SmallCnnBackbone(train_small_cnn(thumbs, y, CnnConfig(max_epochs=3, seed=1))[0], cfg, progress=False)
    assert c.identity() != a.identity()
    with pytest.raises(ValueError, match="log_scores"):
        train_small_cnn(thumbs, y[:-1], cfg)
    with pytest.raises(ValueError, match="thumbs"):
        train_small_cnn(thumbs[:, :2], y, cfg)
    with pytest.raises(ValueError, match="channels"):
        CnnConfig(channels=(8, 8))


def test_weights_round_trip_without_pickle(tmp_path):
    images, y = squares(30, seed=2)
    cfg = CnnConfig(max_epochs=2, feature_dim=8)
    net, history = train_small_cnn(ThumbnailBackbone(progress=False).thumbnails(images), y, cfg)
    a = SmallCnnBackbone(net, cfg, progress=False, history=history)
    weights = a.save(tmp_path / "cnn")
    assert weights.suffix == ".safetensors" and (tmp_path / "cnn.json").is_file()
    b = get_backbone("small-cnn", weights=tmp_path / "cnn", progress=False)
    assert b.identity() == a.identity() and b.config == cfg
    np.testing.assert_array_equal(b.embed_images(images[:4]), a.embed_images(images[:4]))
    (tmp_path / "bad.json").write_text("{}")
    (tmp_path / "bad.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(ValueError, match="bad"):
        SmallCnnBackbone.load(tmp_path / "bad")


def test_the_registry_trains_it_and_says_what_it_needs():
    assert "small-cnn" in TRAINED_BACKBONES and "thumbnail" not in TRAINED_BACKBONES
    with pytest.raises(ValueError, match="source"):
        get_backbone("small-cnn")
    assert isinstance(get_backbone("thumbnail", progress=False), ThumbnailBackbone)


def test_backbones_embedding_the_same_frames_render_each_once(tmp_path):
    from egocp.data import load_epic_fields, make_synthetic
    from egocp.difficulty.pipeline import _embed, embed_shared

    make_synthetic(tmp_path, participants=["P02"], frames=200, seed=0, render=False, progress=False)
    video = load_epic_fields(tmp_path, progress=False)["P02"].videos[0]
    reads = []
    source = video.images
    video.images = type("Counting", (), {"read": lambda self, vid, f: reads.append(f) or source.read(vid, f)})()
    refs = [(video, int(f)) for f in video.frames[:12]]
    backbones = {"stats": get_backbone("image-stats", progress=False), "thumb": ThumbnailBackbone(progress=False)}
    shared = embed_shared(backbones, refs, chunk=5)
    assert sorted(reads) == sorted(f for _, f in refs)               # once each, for both backbones
    for label, backbone in backbones.items():
        assert shared[label].shape == (12, backbone.dim)
        fresh = type(backbone)(progress=False)
        np.testing.assert_array_equal(shared[label], _embed(fresh, refs))   # the same as alone, in order
    with pytest.raises(ValueError, match="chunk"):
        embed_shared(backbones, refs, chunk=0)
