"""Normalized CP (``score / sigma``) with a sigma from a difficulty model or a raw feature:
the speed baseline, the Bridge, the kinematic, pooled, quantile and leaky models, the oracle,
weighted CP under covariate shift, and Stage 1 on images."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from egocp.conformal import SplitCP
from egocp.difficulty.features import FEATURE_NAMES, LEAKY_FEATURE_NAMES
from egocp.study.methods.registry import AdaptiveMethod, Region, SplitRows, calibrate_quietly, register

__all__ = ["NormalizedCP", "SpeedCP", "BridgeCP", "KinematicCP", "PooledCP", "QuantileCP", "LeakyCP", "OracleCP",
           "WeightedCP", "Stage1CP"]

_calibrate = calibrate_quietly


class NormalizedCP(AdaptiveMethod):
    """Normalized CP on ``score / sigma`` with a sigma model of the rows' features."""

    ranked = True
    #: Which features of the rows the model reads.
    feature: ClassVar[str] = "feat"

    def model(self):
        """The sigma model (a :class:`~egocp.difficulty.DifficultyRegressor`)."""
        raise NotImplementedError

    def sigma(self, rows: SplitRows) -> np.ndarray:
        return self.model().sigma(getattr(rows, self.feature))

    def calibrate(self, cal):
        self.calibration_sigma = self.sigma(cal)
        self.cp = _calibrate(SplitCP(self.alpha), cal.score, sigma=self.calibration_sigma)
        self.n_cal = len(cal.score)
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        sig = self.sigma(test)
        return Region(np.arange(len(test.score)), self.cp.threshold(sigma=sig), sig, self.cp, self.n_cal)


@register
class SpeedCP(NormalizedCP):
    """Normalized CP with one raw causal feature as sigma, no training: the camera centre's
    speed over the last step, ``||c_i - c_{i-1}||`` per frame (the baseline a learned sigma has
    to beat). Speeds are floored at the 5th percentile of the calibration frames' positive
    speeds, so that a still camera gets a small region, not an empty one."""

    name, inputs = "speed", "one causal feature: the last step's centre speed (no training)"
    label = ("normalized CP, sigma = the camera's speed over the last step (one causal feature, no training: the baseline)")
    tex = 'Speed $\\sigma$ (untrained baseline)'
    order = 20
    causal = True
    learned = False

    #: Column of the kinematic features (:data:`egocp.difficulty.FEATURE_NAMES`).
    column: ClassVar[int] = FEATURE_NAMES.index("trans_vel")

    def calibrate(self, cal):
        v = np.asarray(cal.feat[:, self.column], dtype=float)
        positive = v[v > 0]
        self.floor = float(np.quantile(positive, 0.05)) if positive.size else 1.0
        return super().calibrate(cal)

    def sigma(self, rows):
        return np.maximum(np.asarray(rows.feat[:, self.column], dtype=float), self.floor)


@register
class BridgeCP(NormalizedCP):
    """The paper's DINOv2-Bridge: kinematics regressed on Stage 1's image-based target."""

    name, inputs = "bridge", "20 causal kinematic features (target: Stage 1 on images)"
    label = ('normalized CP, sigma from the Bridge (kinematics only at test time)')
    tex = 'Bridge'
    order = 70
    causal = True

    def model(self):
        return self.models.bridge


@register
class KinematicCP(NormalizedCP):
    """The kinematic model: the same features regressed on the log score directly."""

    name, inputs = "kinematic", "20 causal kinematic features (target: log score)"
    label = ('normalized CP, sigma regressed on source scores from kinematics (no images)')
    tex = 'Kinematic (no images)'
    order = 80
    causal = True

    def model(self):
        return self.models.kinematic


@register
class PooledCP(NormalizedCP):
    """The kinematic model trained on the source and the pooled participants."""

    name, inputs = "pooled", "20 causal kinematic features, several participants"
    label = ('normalized CP, the kinematic sigma trained on the source and the participants no split uses')
    tex = 'Kinematic, pooled sources'
    order = 90
    causal = True

    def model(self):
        if self.models.pooled is None:
            raise ValueError("the pooled method needs models trained with pooled_sources")
        return self.models.pooled

    @property
    def provenance(self):
        m = self.models
        return {**super().provenance, "trained_on": [m.source, *m.pooled_from], "training_rows": int(m.n_pooled)}


@register
class QuantileCP(PooledCP):
    """Quantile regression of the score (pinball loss at 1 - alpha) on the pooled rows."""

    name, inputs = "quantile", "20 causal kinematic features, pinball loss"
    label = ('normalized CP with sigma = the 0.9-quantile of the score regressed on kinematics (pinball loss; conformalized quantile regression, Romano et al. 2019), on the pooled rows where there are some')
    tex = 'Quantile regression'
    order = 100
    causal = True

    def model(self):
        if getattr(self.models, "quantile", None) is None:
            raise ValueError("the quantile method needs models trained with a quantile_level")
        return self.models.quantile

    @property
    def provenance(self):
        m = self.models
        out = super().provenance
        return {**out, "trained_on": [m.source, *getattr(m, "quantile_from", m.pooled_from)]}


@register
class LeakyCP(NormalizedCP):
    """The leakage ablation: the kinematic model on the local motion of the target frame
    ``i + k`` (:data:`input_names`: the causal features evaluated there, without the
    constant-velocity residuals; poses up to ``i + k``, never a forecast, a residual or a score)."""

    name, inputs = "leaky", "18 kinematic features of the target frame i+k (future motion only; an ablation)"
    label = ('ABLATION: the kinematic model on the target frame\'s own motion (speeds, accelerations, jerks, windows, direction changes at i+k; no residual or score): what seeing future motion buys')
    tex = 'Kinematic, leaky (ablation)'
    order = 160
    kind = 'ablation'
    feature = "leaky"
    #: The names of its input columns (:func:`egocp.difficulty.leaky_features`).
    input_names: ClassVar[tuple] = LEAKY_FEATURE_NAMES

    def model(self):
        if self.k not in self.models.leaky:
            raise ValueError(f"the leakage ablation has no model for k={self.k} "
                             f"(trained for {sorted(self.models.leaky)})")
        return self.models.leaky[self.k]


@register
class OracleCP(NormalizedCP):
    """The realised score as sigma (floored): what a perfect difficulty model would give."""

    name, inputs = "oracle", "the frame's own realised score (a reference)"
    label = ('normalized CP with sigma = the true score (an upper bound, not a method)')
    tex = 'Oracle $\\sigma=s$ (upper bound)'
    order = 140
    kind = 'reference'
    learned = False

    def sigma(self, rows):
        return np.maximum(rows.score, self.models.sigma_floor)


@register
class WeightedCP(AdaptiveMethod):
    """Weighted split CP under covariate shift: likelihood ratios of the test frames' features
    (never their scores) against the calibration frames', on pooled (else kinematic) sigma."""

    name, inputs = "weighted", "20 causal kinematic features and log sigma (classifier weights)"
    label = ("weighted normalized CP for covariate shift (Tibshirani et al. 2019): the pooled (else kinematic) sigma, calibration scores weighted by a classifier's estimate of dP_test/dP_cal from the features")
    tex = 'Weighted (covariate shift)'
    order = 110
    causal = True

    def model(self):
        return self.models.pooled if self.models.pooled is not None else self.models.kinematic

    def calibrate(self, cal):
        self.sig_cal = self.model().sigma(cal.feat)
        self.cal = cal
        self.cp = _calibrate(SplitCP(self.alpha), cal.score, sigma=self.sig_cal)
        self.n_cal = len(cal.score)
        self.calibration_positions, self.calibration_sigma = np.arange(self.n_cal), self.sig_cal
        return self

    def predict(self, test):
        from egocp.conformal.weighted import shift_weights, weighted_thresholds

        cal, sig_cal = self.cal, self.sig_cal
        sig_test = self.model().sigma(test.feat)
        w_cal, w_test = shift_weights(np.c_[cal.feat, np.log(sig_cal)], np.c_[test.feat, np.log(sig_test)])
        q = weighted_thresholds(cal.score / sig_cal, w_cal, w_test, self.alpha)
        return Region(np.arange(len(test.score)), q * sig_test, sig_test, self.cp, self.n_cal)

    @property
    def provenance(self):
        m = self.models
        if m.pooled is None:
            return super().provenance
        return {**super().provenance, "trained_on": [m.source, *m.pooled_from], "training_rows": int(m.n_pooled)}


@register
class Stage1CP(AdaptiveMethod):
    """Stage 1 on the frames' images at test time, on the anchors whose frame number is a
    multiple of ``stage1_stride``.

    Choosing the subset by frame number (not by row position) gives every horizon and score
    kind the same frames wherever they have anchors there, so each frame is rendered and
    embedded once per run (the backbone remembers its embeddings by video and frame).
    """

    name, inputs = "stage1", "image embeddings (the backbone's)"
    label = ('normalized CP, sigma from Stage 1 (images at test time)')
    tex = 'Stage 1 (images at test)'
    order = 120
    ranked = True
    rank_order = 65   # the sigma-rank table lists Stage 1 before the Bridge, whose target it is

    def subset(self, rows: SplitRows) -> np.ndarray:
        """Positions of the rows whose anchor frame is a multiple of ``stage1_stride``; where
        no anchor is (a predictor whose anchors all sit off that grid), every
        ``stage1_stride``-th row instead, so that the method never loses a split."""
        grid = np.flatnonzero(rows.rows["anchor"].to_numpy(np.int64) % self.stage1_stride == 0)
        return grid if len(grid) or not len(rows.score) else np.arange(0, len(rows.score), self.stage1_stride)

    def _sigma_of(self, rows: SplitRows, positions: np.ndarray) -> np.ndarray:
        from egocp.difficulty.pipeline import _embed, prepare_embeddings
        from egocp.study.anchors import anchor_refs

        refs = anchor_refs(self.participants, rows.rows.iloc[positions])
        return self.models.stage1.sigma(prepare_embeddings(_embed(self.backbone, refs), self.backbone.name))

    def calibrate(self, cal):
        self.cal, self.cal_positions = cal, self.subset(cal)
        self.n_cal = len(self.cal_positions)
        self.calibration_positions = self.cal_positions
        return self

    def predict(self, test):
        ti = self.subset(test)
        sig_cal = self._sigma_of(self.cal, self.cal_positions)
        sig_test = self._sigma_of(test, ti)
        self.calibration_sigma = sig_cal
        cp = _calibrate(SplitCP(self.alpha), self.cal.score[self.cal_positions], sigma=sig_cal)
        return Region(ti, cp.threshold(sigma=sig_test), sig_test, cp, self.n_cal)
