"""Per-frame difficulty: causal kinematic features and image backbones.

- :mod:`egocp.difficulty.features`: :func:`kinematic_features`, the 20 causal pose-history
  features (the Stage-2 Bridge's input), :data:`FEATURE_NAMES`.
- :mod:`egocp.difficulty.backbones`: frame embeddings for Stage 1, :class:`Dinov2Backbone`
  (DINOv2 ViT-S/14 through ``transformers``, offline) and :class:`ImageStatsBackbone`
  (handcrafted image statistics, the offline fallback), :func:`get_backbone`.
"""

from .backbones import (
    BACKBONES,
    Backbone,
    Dinov2Backbone,
    ImageStatsBackbone,
    MissingWeightsError,
    get_backbone,
)
from .features import FEATURE_NAMES, FEATURE_UNITS, N_FEATURES, kinematic_features

__all__ = [
    "kinematic_features", "FEATURE_NAMES", "FEATURE_UNITS", "N_FEATURES",
    "Backbone", "Dinov2Backbone", "ImageStatsBackbone", "MissingWeightsError", "get_backbone",
    "BACKBONES",
]
