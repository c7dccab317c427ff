"""Per-frame difficulty: causal kinematic features and image backbones.

- :mod:`egocp.difficulty.causal`: :class:`CausalSpeed`, the estimate's own recent angular or
  linear speed from its poses and timestamps (numpy only): the difficulty ``egocp calibrate``
  stratifies and adapts by.
- :mod:`egocp.difficulty.adaptive`: the difficulty objects that :class:`egocp.PoseCP` takes
  (``fit`` on the fitting pairs, then ``apply``): :class:`AffineSpeedSigma`,
  :class:`KinematicModelSigma` (scikit-learn) and :class:`MondrianBins` (numpy only otherwise).
- :mod:`egocp.difficulty.features`: :func:`kinematic_features`, the 20 causal pose-history
  features (the Stage-2 Bridge's input), :data:`FEATURE_NAMES`; :func:`leaky_features`, the
  leakage ablation's motion of the target frame (:data:`LEAKY_FEATURE_NAMES`).
- :mod:`egocp.difficulty.backbones`: frame embeddings for Stage 1, :class:`Dinov2Backbone`
  (DINOv2 ViT-S/14 through ``transformers``, offline) and :class:`ImageStatsBackbone`
  (handcrafted image statistics, the baseline); :mod:`egocp.difficulty.disk`:
  :class:`DiskBackbone` (DISK's pooled dense descriptors, pretrained and offline);
  :mod:`egocp.difficulty.small_cnn`: :class:`SmallCnnBackbone` (a small CNN trained from
  scratch on the source participant's frames, the baseline) and :class:`ThumbnailBackbone`;
  :mod:`egocp.difficulty.registry`: :func:`get_backbone` by name.
- :mod:`egocp.difficulty.models`: the Stage-1 and Bridge regressors (training, sigma with
  its floor, safetensors save/load).
- :mod:`egocp.difficulty.pipeline`: :func:`fit_difficulty_models` on the source participant.
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        'CausalSpeed': 'egocp.difficulty.causal',
        'causal_speed': 'egocp.difficulty.causal',
        'DIFFICULTY_KINDS': 'egocp.difficulty.causal',
        'DEFAULT_WINDOW_S': 'egocp.difficulty.causal',
        'AffineSpeedSigma': 'egocp.difficulty.adaptive',
        'KinematicModelSigma': 'egocp.difficulty.adaptive',
        'MondrianBins': 'egocp.difficulty.adaptive',
        'causal_kinematic_features': 'egocp.difficulty.adaptive',
        'fitting_split': 'egocp.difficulty.adaptive',
        'kinematic_features': 'egocp.difficulty.features',
        'leaky_features': 'egocp.difficulty.features',
        'FEATURE_NAMES': 'egocp.difficulty.features',
        'FEATURE_UNITS': 'egocp.difficulty.features',
        'N_FEATURES': 'egocp.difficulty.features',
        'LEAKY_FEATURE_NAMES': 'egocp.difficulty.features',
        'Backbone': 'egocp.difficulty.backbones',
        'Dinov2Backbone': 'egocp.difficulty.backbones',
        'DiskBackbone': 'egocp.difficulty.disk',
        'ImageStatsBackbone': 'egocp.difficulty.backbones',
        'MissingWeightsError': 'egocp.difficulty.backbones',
        'get_backbone': 'egocp.difficulty.registry',
        'BACKBONES': 'egocp.difficulty.registry',
        'TRAINED_BACKBONES': 'egocp.difficulty.registry',
        'SmallCnnBackbone': 'egocp.difficulty.small_cnn',
        'ThumbnailBackbone': 'egocp.difficulty.small_cnn',
        'stage1_targets': 'egocp.difficulty.pipeline',
        'BridgeModel': 'egocp.difficulty.models',
        'Stage1Model': 'egocp.difficulty.models',
        'DifficultyRegressor': 'egocp.difficulty.models',
        'TrainConfig': 'egocp.difficulty.models',
        'train_regressor': 'egocp.difficulty.models',
        'SIGMA_FLOOR_FRACTION': 'egocp.difficulty.models',
        'DifficultyModels': 'egocp.difficulty.pipeline',
        'fit_difficulty_models': 'egocp.difficulty.pipeline',
        'fit_models_by_predictor': 'egocp.difficulty.pipeline',
    },
)
