"""The image backbones by name: :data:`BACKBONES` and :func:`get_backbone`."""

from __future__ import annotations

from egocp.difficulty.backbones import DINOV2_MODELS, Dinov2Backbone, ImageStatsBackbone
from egocp.difficulty.disk import DiskBackbone

__all__ = ["BACKBONES", "get_backbone"]


def _dinov2_factory(short_name):
    def make(**kw):
        kw.setdefault("path_or_name", DINOV2_MODELS[short_name])
        return Dinov2Backbone(**kw)
    return make


#: Backbone names accepted by :func:`get_backbone`.
BACKBONES = {**{n: _dinov2_factory(n) for n in DINOV2_MODELS}, "disk": DiskBackbone,
             "image-stats": ImageStatsBackbone}


def get_backbone(name: str, **kwargs):
    """A backbone by name, configured with keyword arguments.

    ``"dinov2-vits14"`` (also ``-vitb14``, ``-vitl14``, ``-vitg14``) loads the corresponding
    ``facebook/dinov2-*`` weights from the local Hugging Face cache unless ``path_or_name``
    says otherwise; ``"disk"`` the DISK checkpoint of ``egocp weights install lightglue``
    (:class:`~egocp.difficulty.disk.DiskBackbone`); ``"image-stats"`` needs no weights. The
    first two raise :class:`~egocp.difficulty.backbones.MissingWeightsError` when their weights
    are not on this machine.
    """
    try:
        factory = BACKBONES[name]
    except KeyError:
        raise ValueError(f"backbone: unknown name {name!r}; available: {sorted(BACKBONES)}") from None
    return factory(**kwargs)
