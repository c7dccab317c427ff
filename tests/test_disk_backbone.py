"""The DISK backbone: pretrained, offline, pooled dense descriptors and detection statistics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from egocp.difficulty import DiskBackbone, MissingWeightsError, get_backbone
from egocp.difficulty.disk import DISK_STAT_NAMES, pool_disk
from egocp.predictors.weights import lightglue_weights_status

HAVE_WEIGHTS = bool(lightglue_weights_status().get("disk"))


def random_disk(seed=0):
    import kornia.feature as KF

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return KF.DISK()


def images(n=3, seed=0, size=(128, 228)):
    rng = np.random.default_rng(seed)
    return [(rng.random((*size, 3)) * 255).astype(np.uint8) for _ in range(n)]


def test_every_column_is_documented_and_the_shape_is_fixed():
    b = DiskBackbone(model=random_disk(), progress=False)
    assert b.dim == 2 * 128 + len(DISK_STAT_NAMES) == 264
    for name in DISK_STAT_NAMES:
        assert f"``{name}``" in __import__("egocp.difficulty.disk", fromlist=["x"]).__doc__
    e = b.embed_images(images(5))
    assert e.shape == (5, 264) and e.dtype == np.float32 and np.isfinite(e).all()
    # frames of another size are resized to the same input first
    np.testing.assert_allclose(b.embed_images(images(1, size=(64, 112))).shape, (1, 264))


def test_the_pooled_statistics_mean_what_they_say():
    heat = torch.full((1, 1, 32, 64), -5.0)
    for y, x in [(3, 3), (3, 40), (20, 10), (28, 60)]:                # four isolated detections
        heat[0, 0, y, x] = 4.0
    desc = torch.zeros(1, 128, 32, 64)
    desc[:, 0] = 1.0                                                   # every pixel the same descriptor
    e = pool_disk(heat, desc)[0].numpy()
    stats = dict(zip(DISK_STAT_NAMES, e[256:]))
    assert stats["log_keypoints"] == pytest.approx(np.log1p(4 / (32 * 64 / 1000)))
    assert stats["grid_cover"] == pytest.approx(4 / 16)               # four of the 4x4 cells
    assert stats["grid_entropy"] == pytest.approx(2 / 4)              # four equal cells: 2 of 4 bits
    assert stats["desc_coherence"] == pytest.approx(1.0) and e[0] == pytest.approx(1.0)
    assert np.allclose(e[128:256], 0.0)                                # no spread across pixels
    assert stats["top_score"] > stats["score_mean"] and stats["peak_ratio"] > 0
    flat = pool_disk(torch.full((1, 1, 32, 64), -1.0), torch.randn(1, 128, 32, 64))[0].numpy()
    assert flat[256] == 0.0 and flat[256 + DISK_STAT_NAMES.index("grid_cover")] == 0.0   # nothing above 0


def test_identity_follows_weights_and_size():
    a, b = DiskBackbone(model=random_disk(0), progress=False), DiskBackbone(model=random_disk(1), progress=False)
    assert a.identity() != b.identity()
    assert DiskBackbone(model=random_disk(0), size=(64, 32), progress=False).identity() != a.identity()
    assert DiskBackbone(model=random_disk(0), progress=False).identity() == a.identity()
    with pytest.raises(ValueError, match="multiples of 16"):
        DiskBackbone(model=random_disk(0), size=(100, 64))


def test_missing_weights_name_the_file_and_the_install_command(tmp_path):
    with pytest.raises(MissingWeightsError, match="egocp weights install lightglue") as info:
        get_backbone("disk", weights=tmp_path / "nothing.pth")
    assert "nothing.pth" in str(info.value)


@pytest.mark.skipif(not HAVE_WEIGHTS, reason="DISK weights not installed (egocp weights install lightglue)")
def test_the_installed_checkpoint_loads_and_textured_frames_have_more_detections():
    import cv2

    b = get_backbone("disk", progress=False)
    assert b.source.endswith("depth-save.pth") and b.identity().startswith("disk-v1-112x64-")
    rng = np.random.default_rng(0)
    texture = cv2.resize((rng.random((32, 57, 3)) * 255).astype(np.uint8), (228, 128), interpolation=cv2.INTER_NEAREST)
    blank = np.full((128, 228, 3), 128, dtype=np.uint8)
    blurred = cv2.GaussianBlur(texture, (0, 0), 6)
    e = b.embed_images([texture, blurred, blank])
    keypoints = e[:, 256]
    assert keypoints[0] > keypoints[1] >= keypoints[2]                 # texture > blur > nothing to match


def test_auto_takes_dinov2_then_disk_then_image_statistics(monkeypatch, tmp_path):
    from egocp.difficulty import registry
    from egocp.study.run.adaptive import make_backbone

    def missing(**kw):
        raise MissingWeightsError("weights not here; more")

    monkeypatch.setitem(registry.BACKBONES, "dinov2-vits14", missing)
    monkeypatch.setitem(registry.BACKBONES, "disk", lambda **kw: DiskBackbone(model=random_disk(), **kw))
    backbone, note = make_backbone("auto", device="cpu")
    assert backbone.name == "disk" and note == "weights not here"
    monkeypatch.setitem(registry.BACKBONES, "disk", missing)
    backbone, note = make_backbone("auto", device="cpu")
    assert backbone.name == "image-stats" and note.count("weights not here") == 2
    with pytest.raises(MissingWeightsError):
        make_backbone("disk", device="cpu")                            # asked for by name: no fallback
