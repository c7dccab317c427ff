"""Normalized CP with a sigma model that the method fits itself on the source participant's
rows of the predictor and horizon it runs on: log-linear, nearest neighbours, and the
log-linear model's leakage ablation (:mod:`egocp.difficulty.simple`)."""

from __future__ import annotations

from dataclasses import replace

from egocp.difficulty.features import LEAKY_FEATURE_NAMES

from egocp.study.methods.normalized import NormalizedCP
from egocp.study.methods.registry import register

__all__ = ["TrainedOnSourceCP", "LogLinearCP", "NeighbourCP", "LeakyLogLinearCP"]


class TrainedOnSourceCP(NormalizedCP):
    """Normalized CP with a sigma model fitted by the method itself on every source anchor of
    the predictor and horizon it runs on (``train``: the source participant's rows, none of
    which calibrates or tests)."""

    def make_model(self):
        """An unfitted model with ``fit(X, scores)`` and ``sigma(X)``."""
        raise NotImplementedError

    def fit(self, models, k=None, participants=None, backbone=None, stage1_stride=1, train=None):
        super().fit(models, k=k, participants=participants, backbone=backbone, stage1_stride=stage1_stride)
        if train is None or not len(train):
            raise ValueError(f"the {self.name} method needs the source participant's rows (train=)")
        self.train_rows = len(train.score)
        self.source = (str(train.rows["participant"].iloc[0]) if train.rows is not None
                       else getattr(models, "source", ""))
        self.fitted = self.make_model().fit(train.feat, train.score)
        return self

    def sigma(self, rows):
        return self.fitted.sigma(rows.feat)

    @property
    def provenance(self):
        return {"method": self.name, "inputs": self.inputs, "trained_on": [self.source],
                "training_rows": int(self.train_rows), "predictor": "own scores at this k"}


@register
class LogLinearCP(TrainedOnSourceCP):
    """Sigma from a power law in the causal kinematic features, non-decreasing in the speeds
    (:class:`egocp.difficulty.simple.LogLinearDifficulty`), fitted on every source anchor of
    this predictor and horizon."""

    name, inputs = "loglinear", "20 causal kinematic features, log-linear, non-decreasing in the speeds"
    label = ('normalized CP, sigma = a power law in the causal features, non-decreasing in the speeds, fitted on every source anchor of this predictor and k (extrapolates monotonically)')
    tex = 'Log-linear, monotone'
    order = 40
    causal = True

    def make_model(self):
        from egocp.difficulty.simple import LogLinearDifficulty

        return LogLinearDifficulty()


@register
class NeighbourCP(TrainedOnSourceCP):
    """Sigma from the 25 nearest source anchors in the causal kinematic features
    (:class:`egocp.difficulty.simple.NeighbourDifficulty`, as crepes' ``DifficultyEstimator``)."""

    name, inputs = "knn", "20 causal kinematic features, 25 nearest source anchors"
    label = ("normalized CP, sigma = the mean log score of the 25 nearest source anchors in the causal features (a nearest-neighbour difficulty estimate, as crepes' DifficultyEstimator), this predictor and k")
    tex = 'Nearest neighbours'
    order = 30
    causal = True

    def make_model(self):
        from egocp.difficulty.simple import NeighbourDifficulty

        return NeighbourDifficulty()


@register
class LeakyLogLinearCP(TrainedOnSourceCP):
    """The leakage ablation of ``loglinear``: the same model class and source rows, on the
    local motion of the target frame ``i + k`` (:data:`input_names`; no residual, forecast or
    score; no sign constraint: what seeing future motion buys)."""

    name, inputs = "leaky-loglinear", "18 kinematic features of the target frame i+k, log-linear (an ablation)"
    label = ('ABLATION: the log-linear model on the target frame\'s own motion (the causal features at i+k without the residuals), fitted on the same rows')
    tex = 'Log-linear, leaky (ablation)'
    order = 50
    kind = 'ablation'
    feature = "leaky"
    #: The names of its input columns (:func:`egocp.difficulty.leaky_features`).
    input_names = LEAKY_FEATURE_NAMES

    def make_model(self):
        from egocp.difficulty.simple import LogLinearDifficulty

        return LogLinearDifficulty(monotone=())

    def fit(self, models, k=None, participants=None, backbone=None, stage1_stride=1, train=None):
        if train is not None and train.leaky is not None:
            train = replace(train, feat=train.leaky)
        return super().fit(models, k=k, participants=participants, backbone=backbone, stage1_stride=stage1_stride,
                           train=train)

    def sigma(self, rows):
        return self.fitted.sigma(rows.leaky)
