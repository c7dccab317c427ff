"""Per-frame difficulty: causal kinematic features and image backbones.

- :mod:`egocp.difficulty.features`: :func:`kinematic_features`, the 20 causal pose-history
  features (the Stage-2 Bridge's input), :data:`FEATURE_NAMES`.
- :mod:`egocp.difficulty.backbones`: frame embeddings for Stage 1, :class:`Dinov2Backbone`
  (DINOv2 ViT-S/14 through ``transformers``, offline) and :class:`ImageStatsBackbone`
  (handcrafted image statistics, the baseline); :mod:`egocp.difficulty.disk`:
  :class:`DiskBackbone` (DISK's pooled dense descriptors, pretrained and offline);
  :mod:`egocp.difficulty.registry`: :func:`get_backbone` by name.
- :mod:`egocp.difficulty.models`: the Stage-1 and Bridge regressors (training, sigma with
  its floor, safetensors save/load).
- :mod:`egocp.difficulty.pipeline`: :func:`fit_difficulty_models` on the source participant.
"""

from .backbones import Backbone, Dinov2Backbone, ImageStatsBackbone, MissingWeightsError
from .disk import DiskBackbone
from .registry import BACKBONES, get_backbone
from .features import FEATURE_NAMES, FEATURE_UNITS, N_FEATURES, kinematic_features, leaky_features
from .models import SIGMA_FLOOR_FRACTION, BridgeModel, DifficultyRegressor, Stage1Model, TrainConfig, train_regressor
from .pipeline import DifficultyModels, fit_difficulty_models, fit_models_by_predictor

__all__ = [
    "kinematic_features", "leaky_features", "FEATURE_NAMES", "FEATURE_UNITS", "N_FEATURES",
    "Backbone", "Dinov2Backbone", "DiskBackbone", "ImageStatsBackbone", "MissingWeightsError", "get_backbone",
    "BACKBONES", "BridgeModel", "Stage1Model", "DifficultyRegressor", "TrainConfig", "train_regressor",
    "SIGMA_FLOOR_FRACTION", "DifficultyModels", "fit_difficulty_models", "fit_models_by_predictor",
]
