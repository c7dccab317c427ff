"""Pose predictors: estimate frame ``i + k`` from frame ``i`` and its history.

``get_predictor(name, **config)`` builds one by name. Available here: ``"const-vel"``;
the feature-matching and depth predictors join with the predictors issue.
"""

from .base import Prediction, Predictor, valid_anchors
from .cache import load_prediction, save_prediction, video_fingerprint
from .const_vel import ConstantVelocity
from .depth import MonoDepth2Predictor

_REGISTRY = {"const-vel": ConstantVelocity, "monodepth2": MonoDepth2Predictor}


def get_predictor(name: str, **config) -> Predictor:
    """A predictor by name (``"const-vel"``), configured with keyword arguments."""
    try:
        cls = _REGISTRY[name]
    except KeyError:
        raise ValueError(f"predictor: unknown name {name!r}; available: {sorted(_REGISTRY)}") from None
    return cls(**config)


from .run import predict_dataset  # noqa: E402  (uses get_predictor)


__all__ = ["get_predictor", "Prediction", "Predictor", "ConstantVelocity", "valid_anchors",
           "predict_dataset", "video_fingerprint", "save_prediction", "load_prediction"]
