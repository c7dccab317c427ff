"""The predictors by name: where ``get_predictor("lightglue", ...)`` looks a class up.

A new predictor is a :class:`~egocp.predictors.base.Predictor` subclass added to
:data:`REGISTRY`; the prediction runner, the cache and the profiles then know it by its name.
"""

from __future__ import annotations

from egocp.predictors.base import Predictor
from egocp.predictors.const_vel import ConstantVelocity
from egocp.predictors.depth import MonoDepth2Predictor
from egocp.predictors.matching import LightGluePredictor, SiftPredictor

__all__ = ["REGISTRY", "get_predictor"]

#: Predictor classes by name.
REGISTRY = {"const-vel": ConstantVelocity, "monodepth2": MonoDepth2Predictor, "sift": SiftPredictor,
            "lightglue": LightGluePredictor}


def get_predictor(name: str, **config) -> Predictor:
    """A predictor by name (``"const-vel"``, ``"sift"``, ``"lightglue"``, ``"monodepth2"``),
    configured with keyword arguments."""
    try:
        cls = REGISTRY[name]
    except KeyError:
        raise ValueError(f"predictor: unknown name {name!r}; available: {sorted(REGISTRY)}") from None
    return cls(**config)
