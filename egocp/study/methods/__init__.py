"""The adaptive CP methods of Table 3 as objects, one class each, registered by name.

Every method has the same three steps, in the manner of MAPIE's conformity-score objects:

1. ``fit(models, k=..., participants=..., backbone=..., stage1_stride=..., train=...)``: take
   what it learned on the training rows (the trained :class:`~egocp.difficulty.DifficultyModels`
   of the predictor, or ``train``, the source participant's :class:`SplitRows`, for the methods
   that fit their own model; standard CP learns nothing);
2. ``calibrate(cal)``: the calibration rows of one split, a :class:`SplitRows`;
3. ``predict(test)``: a :class:`Region` for the test rows: a radius per frame (score units,
   ``inf`` where the region is the whole space), the sigma it scaled, and the conformal
   object for its notes.

After ``calibrate`` (Stage 1: after ``predict``, where its images are embedded),
``calibration_positions`` and ``calibration_sigma`` say which calibration rows the method
used and the sigma it gave them (``None`` for unscaled methods): the stored regions keep them
as the ``"calibration"`` rows. ``provenance`` says what a method's sigma is made of (inputs,
training participants and rows).

Each class also carries its label, LaTeX name, table order, kind (method, ablation or
reference) and the flags ``causal``, ``learned`` and ``ranked``
(:mod:`egocp.study.methods.registry`). The tables ask the registry when they run:
:func:`method_names` (filtered by the flags, in table or rank order), :func:`method_labels`,
:func:`method_tex`. Adding a method is one class with :func:`register`. The names
``ADAPTIVE_METHODS`` (every method, table order), ``METHOD_LABELS``, ``METHOD_TEX``,
``RANKED_METHODS`` (rank order) and ``CAUSAL_METHODS`` are read from the registry whenever
they are looked up. The method the study recommends is picked by one rule on calibration rows
only (:mod:`egocp.study.methods.choice`: :func:`recommended_method`, among
:func:`candidate_methods`, the causal and ranked ones).

=========================  ==========================================================================
name                       sigma and calibration
=========================  ==========================================================================
``std-cp``                 none: one threshold (split CP)
``speed``                  the last step's centre speed, untrained (a baseline); normalized CP
``knn``                    the 25 nearest source anchors' log score (crepes-style); normalized CP
``loglinear``              a power law in the features, non-decreasing in the speeds; normalized CP
``leaky-loglinear``        the same on the target frame's motion, poses up to i+k (its ablation)
``conditional``            conditional calibration over (1, log speeds): the calibration quantile regression
``bridge``                 the Bridge (kinematics -> Stage 1's image target); normalized CP
``kinematic``              the kinematic model (kinematics -> log score); normalized CP
``pooled``                 the kinematic model on the source and the pooled participants
``quantile``               quantile regression of the score (pinball loss at 1 - alpha)
``weighted``               pooled (else kinematic) sigma and likelihood-ratio weights (covariate shift)
``stage1``                 Stage 1 on images at test time (anchors at every stride-th frame number)
``mondrian``               one threshold per quartile of the Bridge's sigma (calibration edges)
``mondrian-displacement``  one threshold per quartile of the camera displacement (calibration edges)
``oracle``                 the realised score itself (a reference, not a method)
``oracle-calibration``     one threshold per test participant from its own first half (a reference)
``leaky``                  the kinematic model on the target frame's motion, poses up to i+k (an ablation)
=========================  ==========================================================================
"""

from __future__ import annotations

from egocp.study.methods.registry import (KINDS, METHODS, AdaptiveMethod, Region, SplitRows, calibrate_quietly,
                                          get_method, method_labels, method_names, method_tex, register, unregister)
from egocp.study.methods.standard import (MondrianCP, MondrianDisplacementCP, OracleCalibrationCP, StandardCP,
                                          first_halves)
from egocp.study.methods.normalized import (BridgeCP, KinematicCP, LeakyCP, NormalizedCP, OracleCP, PooledCP,
                                            QuantileCP, SpeedCP, Stage1CP, WeightedCP)
from egocp.study.methods.trained import LeakyLogLinearCP, LogLinearCP, NeighbourCP, TrainedOnSourceCP
from egocp.study.methods.conditional import ConditionalMethod
from egocp.study.methods.choice import (RULE, calibration_spearman, candidate_methods, recommended_method,
                                        recommended_methods)

__all__ = ["SplitRows", "Region", "AdaptiveMethod", "METHODS", "KINDS", "register", "unregister", "get_method",
           "method_names", "method_labels", "method_tex", "calibrate_quietly", "first_halves",
           "StandardCP", "MondrianCP", "MondrianDisplacementCP", "OracleCalibrationCP", "NormalizedCP", "SpeedCP", "BridgeCP", "KinematicCP",
           "PooledCP", "QuantileCP", "LeakyCP", "OracleCP", "WeightedCP", "Stage1CP", "TrainedOnSourceCP",
           "LogLinearCP", "NeighbourCP", "LeakyLogLinearCP", "ConditionalMethod",
           "RULE", "candidate_methods", "recommended_method", "recommended_methods", "calibration_spearman",
           "ADAPTIVE_METHODS", "METHOD_LABELS", "METHOD_TEX", "RANKED_METHODS", "CAUSAL_METHODS"]

#: The registry-derived names, computed whenever they are looked up.
_DERIVED = {"ADAPTIVE_METHODS": method_names, "METHOD_LABELS": method_labels, "METHOD_TEX": method_tex,
            "RANKED_METHODS": lambda: method_names(ranked=True, order="ranks"),
            "CAUSAL_METHODS": lambda: method_names(causal=True)}


def __getattr__(name: str):
    if name in _DERIVED:
        return _DERIVED[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
