"""Pose predictors: estimate frame ``i + k`` from frame ``i`` and its history.

``get_predictor(name, **config)`` builds one by name: ``"const-vel"`` (SE(3) constant
velocity), ``"sift"`` and ``"lightglue"`` (two-view essential matrix on OpenCV SIFT or
kornia LightGlue matches, scale from the causal previous motion), ``"monodepth2"`` (depth of
frame i, matches lifted to 3D, PnP). Every predictor falls back to const-vel where it
cannot predict and flags those anchors with the cause (``Prediction.fallback_cause``, one of
``FALLBACK_CAUSES``); :func:`fallback_table` tabulates the rates by cause.
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        'get_predictor': 'egocp.predictors.registry',
        'Prediction': 'egocp.predictors.base',
        'Predictor': 'egocp.predictors.base',
        'ConstantVelocity': 'egocp.predictors.const_vel',
        'valid_anchors': 'egocp.predictors.base',
        'predict_dataset': 'egocp.predictors.run',
        'video_fingerprint': 'egocp.predictors.cache',
        'save_prediction': 'egocp.predictors.cache',
        'load_prediction': 'egocp.predictors.cache',
        'CacheEntryError': 'egocp.predictors.cache',
        'CacheEntryWarning': 'egocp.predictors.cache',
        'SiftPredictor': 'egocp.predictors.matching',
        'LightGluePredictor': 'egocp.predictors.matching',
        'TwoViewPredictor': 'egocp.predictors.matching',
        'MonoDepth2Predictor': 'egocp.predictors.depth',
        'match_frames': 'egocp.predictors.matching',
        'FALLBACK_CAUSES': 'egocp.predictors.base',
        'fallback_counts': 'egocp.predictors.base',
        'fallback_table': 'egocp.predictors.summary',
    },
)
