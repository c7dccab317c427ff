"""Conditional calibration over a class of features (Gibbs, Cherian and Candes 2023)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from egocp.conformal import SplitCP
from egocp.difficulty.features import FEATURE_NAMES
from egocp.study.methods.registry import AdaptiveMethod, Region, calibrate_quietly, register

__all__ = ["ConditionalMethod"]


@register
class ConditionalMethod(AdaptiveMethod):
    """Conditional calibration (Gibbs, Cherian and Candes 2023) over the class spanned by an
    intercept and the logs of the last step's centre and rotation speeds
    (:class:`egocp.conformal.conditional.ConditionalCP`): the calibration scores' 1 - alpha
    quantile regression on those features is each test frame's threshold, no training."""

    name, inputs = "conditional", "intercept, log centre and rotation speed of the last step (quantile regression)"
    label = ("conditional calibration (Gibbs, Cherian and Candes 2023) over (1, log centre speed, log rotation speed): each frame's threshold is the calibration scores' 0.9-quantile regression on them")
    tex = 'Conditional (Gibbs et al.)'
    order = 60
    causal = True
    learned = False
    ranked = True
    #: Its sigma is the threshold fitted on the calibration scores themselves.
    sigma_from_calibration = True

    #: Feature columns of the class, besides the intercept.
    columns: ClassVar[tuple] = (FEATURE_NAMES.index("trans_vel"), FEATURE_NAMES.index("rot_vel"))

    def _phi(self, feat) -> np.ndarray:
        f = np.asarray(feat, dtype=float)[:, list(self.columns)]
        return np.c_[np.ones(len(f)), np.log(np.maximum(f, 0.0) + self.offsets)]

    def calibrate(self, cal):
        from egocp.conformal.conditional import ConditionalCP
        from egocp.difficulty.simple import log_offsets

        # keeps the log finite for a still camera
        self.offsets = log_offsets(np.asarray(cal.feat, dtype=float)[:, list(self.columns)])
        self.cp = calibrate_quietly(SplitCP(self.alpha), cal.score)   # for the table's infinite-threshold note
        self.conditional = ConditionalCP(self.alpha).calibrate(self._phi(cal.feat), cal.score)
        self.n_cal = len(cal.score)
        self.calibration_positions = np.arange(self.n_cal)
        self.calibration_sigma = self.conditional.threshold(self._phi(cal.feat))
        return self

    def predict(self, test):
        radius = self.conditional.threshold(self._phi(test.feat))
        return Region(np.arange(len(test.score)), radius, radius, self.cp, self.n_cal,
                      {"conditional_slack": self.conditional.slack})
