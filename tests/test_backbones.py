"""Frame backbones: a random-init DINOv2 of the real architecture and the image statistics."""

import numpy as np
import pytest
from transformers import Dinov2Config

from egocp.data import load_epic_fields
from egocp.data.synthetic import make_synthetic
from egocp.difficulty import (
    Dinov2Backbone,
    ImageStatsBackbone,
    MissingWeightsError,
    get_backbone,
)
from egocp.difficulty.backbones import IMAGE_STAT_NAMES, IMAGENET_MEAN, IMAGENET_STD

from helpers import static_view

TINY = dict(hidden_size=32, num_hidden_layers=2, num_attention_heads=2, patch_size=14, image_size=224)
N_FRAMES = 8


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    root = tmp_path_factory.mktemp("backbones")
    make_synthetic(root, participants=["P02"], frames=300, seed=0, render=False, progress=False)
    return load_epic_fields(root)["P02"].videos[0]


@pytest.fixture(scope="module")
def frames(video):
    return video.frames[10:10 + N_FRAMES]


def tiny(**kw):
    kw.setdefault("progress", False)
    return Dinov2Backbone.from_config(Dinov2Config(**TINY), seed=0, **kw)


def count_forwards(backbone):
    calls = []
    backbone.model.register_forward_hook(lambda mod, inp, out: calls.append(inp))
    return calls


# --- DINOv2 ------------------------------------------------------------------------------
def test_tiny_dinov2_embeds_rendered_frames(video, frames):
    b = tiny(batch_size=8)
    assert video.image(int(frames[0])).shape == (128, 228, 3)
    assert b.target_size(128, 228) == (224, 392)  # short side 224, both multiples of 14
    E = b.embed(video, frames)
    assert E.shape == (N_FRAMES, 64) and E.dtype == np.float32 and b.dim == 64
    assert np.isfinite(E).all() and E.std(axis=0).max() > 0
    # deterministic: a second model with the same seed, from scratch
    np.testing.assert_array_equal(E, tiny(batch_size=8).embed(video, frames))
    # CLS token ++ mean patch token of the last hidden state
    import torch

    with torch.inference_mode():
        h = b.model(pixel_values=b.preprocess([video.image(int(frames[0]))])).last_hidden_state[0]
    np.testing.assert_allclose(E[0], torch.cat([h[0], h[1:].mean(0)]).numpy(), atol=1e-6)


def test_batch_size_does_not_change_the_embedding(video, frames):
    e1 = tiny(batch_size=1).embed(video, frames)
    e8 = tiny(batch_size=8).embed(video, frames)
    np.testing.assert_allclose(e1, e8, atol=1e-5)


def test_preprocessing_resizes_to_patch_multiples_and_normalises():
    b = tiny()
    x = b.preprocess([np.full((100, 150, 3), 128, dtype=np.uint8)] * 2)
    assert tuple(x.shape) == (2, 3, 224, 336)
    expected = (128 / 255 - np.array(IMAGENET_MEAN)) / np.array(IMAGENET_STD)
    np.testing.assert_allclose(x.mean(dim=(0, 2, 3)).numpy(), expected, atol=1e-5)
    # mixed sizes are grouped, not refused
    E = b.embed_images([np.zeros((128, 228, 3), np.uint8), np.zeros((60, 60, 3), np.uint8)])
    assert E.shape == (2, 64) and np.isfinite(E).all()


def test_second_call_is_served_from_the_cache(video, frames, tmp_path):
    b = tiny(batch_size=4, cache_dir=tmp_path)
    calls = count_forwards(b)
    first = b.embed(video, frames)
    assert len(calls) == 2 and b.n_computed == N_FRAMES
    again = b.embed(video, frames[::-1])  # any order, from memory
    assert len(calls) == 2
    np.testing.assert_array_equal(again, first[::-1])
    more = b.embed(video, np.r_[frames[:2], video.frames[40:42]])  # only the new frames run
    assert len(calls) == 3 and b.n_computed == N_FRAMES + 2
    np.testing.assert_array_equal(more[:2], first[:2])
    # a fresh instance with the same weights reads the disk cache
    chunks = list(tmp_path.rglob("*.safetensors"))
    assert chunks and all(b.identity() in str(c) for c in chunks)
    b2 = tiny(batch_size=4, cache_dir=tmp_path)
    calls2 = count_forwards(b2)
    np.testing.assert_array_equal(b2.embed(video, frames), first)
    assert calls2 == [] and b2.n_computed == 0
    # other weights have another identity, hence another cache folder
    b3 = Dinov2Backbone.from_config(Dinov2Config(**TINY), seed=1, cache_dir=tmp_path, progress=False)
    assert b3.identity() != b.identity()
    assert not np.allclose(b3.embed(video, frames[:2]), first[:2])


def test_saved_model_reloads_from_a_local_directory(video, frames, tmp_path):
    b = tiny(batch_size=8)
    b.model.save_pretrained(tmp_path / "tiny-dinov2")
    reloaded = Dinov2Backbone(tmp_path / "tiny-dinov2", batch_size=8, progress=False)
    assert reloaded.identity() == b.identity()
    np.testing.assert_allclose(reloaded.embed(video, frames), b.embed(video, frames), atol=1e-6)


def test_missing_weights_give_a_clear_error(tmp_path):
    empty = tmp_path / "no-weights-here"
    empty.mkdir()
    with pytest.raises(MissingWeightsError, match="no-weights-here") as info:
        Dinov2Backbone(empty)
    assert "local directory" in str(info.value) and "Hugging Face cache" in str(info.value)
    with pytest.raises(MissingWeightsError, match="egocp-test/no-such-dinov2") as info:
        get_backbone("dinov2-vits14", path_or_name="egocp-test/no-such-dinov2")
    assert "never downloads" in str(info.value) and "image-stats" in str(info.value)
    assert isinstance(info.value, FileNotFoundError)


def test_backbone_registry():
    assert isinstance(get_backbone("image-stats"), ImageStatsBackbone)
    with pytest.raises(ValueError, match="unknown name"):
        get_backbone("resnet50")
    assert Dinov2Backbone.from_config(Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6,
                                                   patch_size=14), progress=False).name == "dinov2-vits14"


# --- image statistics ------------------------------------------------------------------------
def static_image(station_name):
    """The noise-free RGB frame (H, W, 3) uint8 of a still camera facing ``station_name``."""
    r, R, c = static_view(station_name)
    return r.render(R, c, 0, 1)[0]


def test_image_stats_shape_names_and_cache(video, frames, tmp_path):
    b = ImageStatsBackbone(cache_dir=tmp_path, progress=False)
    assert b.name == "image-stats" and b.dim == len(IMAGE_STAT_NAMES) == len(b.FEATURE_NAMES)
    for name in IMAGE_STAT_NAMES:
        assert f"``{name}``" in ImageStatsBackbone.__doc__
    E = b.embed(video, frames)
    assert E.shape == (N_FRAMES, b.dim) and E.dtype == np.float32 and np.isfinite(E).all()
    np.testing.assert_array_equal(ImageStatsBackbone(cache_dir=tmp_path, progress=False).embed(video, frames), E)
    resized = ImageStatsBackbone(size=(114, 64), progress=False)
    assert resized.identity() != b.identity() and resized.embed(video, frames[:2]).shape == (2, b.dim)
    assert b.embed(video, np.zeros(0, dtype=int)).shape == (0, b.dim)


def test_blank_wall_has_less_structure_than_a_textured_counter():
    b = ImageStatsBackbone(progress=False)
    blank, busy = b.embed_images([static_image("blank_wall"), static_image("west_counter")])
    col = {n: i for i, n in enumerate(IMAGE_STAT_NAMES)}
    for name in ("sharpness", "gradient_energy", "keypoint_density", "edge_density", "textured_fraction"):
        assert blank[col[name]] < busy[col[name]], name
    assert busy[col["sharpness"]] > 10 * blank[col["sharpness"]]
    # extreme images: a black frame is all dark, clipped and structureless, with no NaN
    black = b.stats(np.zeros((64, 64, 3), np.uint8))
    assert np.isfinite(black).all() and black[col["clipped_fraction"]] == 1 and black[col["dark_fraction"]] == 1
    assert black[col["sharpness"]] == 0 and black[col["gradient_coherence"]] == 0
    with pytest.raises(ValueError, match="uint8"):
        b.stats(np.zeros((8, 8, 3)))
