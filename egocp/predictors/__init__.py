"""Pose predictors: estimate frame ``i + k`` from frame ``i`` and its history.

``get_predictor(name, **config)`` builds one by name: ``"const-vel"`` (SE(3) constant
velocity), ``"sift"`` and ``"lightglue"`` (two-view essential matrix on OpenCV SIFT or
kornia LightGlue matches, scale from the causal previous motion), ``"monodepth2"`` (depth of
frame i, matches lifted to 3D, PnP). Every predictor falls back to const-vel where it
cannot predict and flags those anchors with the cause (``Prediction.fallback_cause``, one of
``FALLBACK_CAUSES``); :func:`fallback_table` tabulates the rates by cause.
"""

from .base import FALLBACK_CAUSES, Prediction, Predictor, fallback_counts, valid_anchors
from .cache import CacheEntryError, CacheEntryWarning, load_prediction, save_prediction, video_fingerprint
from .const_vel import ConstantVelocity
from .depth import MonoDepth2Predictor
from .matching import LightGluePredictor, SiftPredictor, TwoViewPredictor, match_frames
from .registry import REGISTRY as _REGISTRY  # noqa: F401  (the same dict: tests register stand-ins in it)
from .registry import get_predictor
from .run import predict_dataset
from .summary import fallback_table


__all__ = ["get_predictor", "Prediction", "Predictor", "ConstantVelocity", "valid_anchors",
           "predict_dataset", "video_fingerprint", "save_prediction", "load_prediction", "CacheEntryError",
           "CacheEntryWarning",
           "SiftPredictor", "LightGluePredictor", "TwoViewPredictor", "MonoDepth2Predictor", "match_frames",
           "FALLBACK_CAUSES", "fallback_counts", "fallback_table"]
