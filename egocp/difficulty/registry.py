"""The image backbones by name: :data:`BACKBONES`, :data:`TRAINED_BACKBONES` and :func:`get_backbone`."""

from __future__ import annotations

from egocp.difficulty.backbones import DINOV2_MODELS, Dinov2Backbone, ImageStatsBackbone
from egocp.difficulty.disk import DiskBackbone
from egocp.difficulty.small_cnn import SmallCnnBackbone, ThumbnailBackbone

__all__ = ["BACKBONES", "TRAINED_BACKBONES", "get_backbone"]


def _dinov2_factory(short_name):
    def make(**kw):
        kw.setdefault("path_or_name", DINOV2_MODELS[short_name])
        return Dinov2Backbone(**kw)
    return make


def _small_cnn(source=None, weights=None, k: int = 10, stage1_stride: int = 1, predictions=None, **kw):
    if (source is None) == (weights is None):
        raise ValueError("source, weights: the small-cnn backbone is trained, not downloaded; give either "
                         "source (the Participant to train it on) or weights (a path SmallCnnBackbone.save wrote)")
    if weights is not None:
        return SmallCnnBackbone.load(weights, **kw)
    return SmallCnnBackbone.fit(source, k=k, stage1_stride=stage1_stride, predictions=predictions, **kw)


#: Backbone names accepted by :func:`get_backbone`.
BACKBONES = {**{n: _dinov2_factory(n) for n in DINOV2_MODELS}, "disk": DiskBackbone,
             "image-stats": ImageStatsBackbone, "thumbnail": ThumbnailBackbone, "small-cnn": _small_cnn}

#: Backbones trained on the source participant (:func:`get_backbone` needs ``source``).
TRAINED_BACKBONES = frozenset({"small-cnn"})


def get_backbone(name: str, **kwargs):
    """A backbone by name, configured with keyword arguments.

    ``"dinov2-vits14"`` (also ``-vitb14``, ``-vitl14``, ``-vitg14``) loads the corresponding
    ``facebook/dinov2-*`` weights from the local Hugging Face cache unless ``path_or_name``
    says otherwise; ``"disk"`` the DISK checkpoint of ``egocp weights install lightglue``
    (:class:`~egocp.difficulty.disk.DiskBackbone`); ``"image-stats"`` and ``"thumbnail"`` (the
    frame at 56 x 32 pixels) need no weights; ``"small-cnn"``
    (:class:`~egocp.difficulty.small_cnn.SmallCnnBackbone`) is trained from scratch on
    ``source=`` (a Participant; with ``k``, ``stage1_stride``, ``predictions`` as
    :func:`~egocp.difficulty.fit_difficulty_models`) or read from ``weights=``. The DINOv2 and
    DISK backbones raise :class:`~egocp.difficulty.backbones.MissingWeightsError` when their weights
    are not on this machine.
    """
    try:
        factory = BACKBONES[name]
    except KeyError:
        raise ValueError(f"backbone: unknown name {name!r}; available: {sorted(BACKBONES)}") from None
    return factory(**kwargs)
