"""The adaptive CP methods of Table 3 as objects, one class each, registered by name.

Every method has the same three steps, in the manner of MAPIE's conformity-score objects:

1. ``fit(models, k=..., participants=..., backbone=..., stage1_stride=...)``: take what it
   learned on the training rows (the trained :class:`~egocp.difficulty.DifficultyModels`
   of the predictor; standard CP learns nothing);
2. ``calibrate(cal)``: the calibration rows of one split (scores and features);
3. ``predict(test)``: a :class:`Region` for the test rows: a radius per frame (score units,
   ``inf`` where the region is the whole space), the sigma it scaled, and the conformal
   object for its notes.

After ``calibrate`` (Stage 1: after ``predict``, where its images are embedded),
``calibration_positions`` and ``calibration_sigma`` say which calibration rows the method
used and the sigma it gave them (``None`` for unscaled methods): the stored regions keep them
as the ``"calibration"`` rows.

``provenance`` says what a method's sigma is made of (inputs, training participants and
rows). :data:`METHODS` maps names to classes; :func:`get_method` builds one. Adding a method
is one class with :func:`register`.

The rows are the dicts of :func:`egocp.study.experiments._split_arrays`: ``score`` (N,) the
non-conformity scores, ``feat`` (N, 20) the causal kinematic features, ``leaky`` (N, 54) the
leakage ablation's features, ``rows`` the anchor-table rows (for the images of Stage 1).

=============  ==================================================================
name           sigma and calibration
=============  ==================================================================
``std-cp``     none: one threshold (split CP)
``speed``      the last step's centre speed, untrained (a baseline); normalized CP
``knn``        the 25 nearest source anchors' log score (crepes-style); normalized CP
``loglinear``  a power law in the features, non-decreasing in the speeds; normalized CP
``leaky-loglinear``  the same on features that see the future (its ablation)
``conditional`` conditional calibration over (1, log speeds): the calibration quantile regression
``bridge``     the Bridge (kinematics -> Stage 1's image target); normalized CP
``kinematic``  the kinematic model (kinematics -> log score); normalized CP
``pooled``     the kinematic model on the source and the pooled participants
``quantile``   quantile regression of the score (pinball loss at 1 - alpha)
``weighted``   pooled (else kinematic) sigma and likelihood-ratio weights (covariate shift)
``stage1``     Stage 1 on images at test time (anchors at every stride-th frame number)
``mondrian``   one threshold per quartile of the Bridge's sigma (calibration edges)
``oracle``     the realised score itself (a reference, not a method)
``oracle-calibration``  one threshold per test participant from its own first half (a reference)
``leaky``      the kinematic model on features that see the future (an ablation)
=============  ==================================================================
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from egocp.conformal import SplitCP
from egocp.difficulty.features import FEATURE_NAMES

__all__ = ["Region", "AdaptiveMethod", "METHODS", "register", "get_method", "calibrate_quietly"]


@dataclass
class Region:
    """One method's regions for the test rows of a split.

    Attributes
    ----------
    positions : numpy.ndarray of int, shape (M,)
        The test rows the regions are for (every row, or Stage 1's strided subset).
    radius : numpy.ndarray, shape (M,)
        Threshold on the score of each of those rows (score units; ``inf``: unbounded).
    sigma : numpy.ndarray, shape (M,), or None
        The difficulty that scaled the radius (None for unscaled methods).
    cp : SplitCP
        The calibrated conformal object (its infinite-threshold note).
    n_cal : int
        Calibration rows used.
    extra : dict
        Method-specific facts for the table (``mondrian_bins``).
    """

    positions: np.ndarray
    radius: np.ndarray
    sigma: np.ndarray | None
    cp: SplitCP
    n_cal: int
    extra: dict = field(default_factory=dict)


#: ``{name: class}`` of every registered method.
METHODS: dict[str, type] = {}


def register(cls):
    """Class decorator: add ``cls`` to :data:`METHODS` under ``cls.name``."""
    METHODS[cls.name] = cls
    return cls


def get_method(name: str, alpha: float = 0.1) -> "AdaptiveMethod":
    """A new method object by name (``ValueError`` naming the known ones otherwise)."""
    if name not in METHODS:
        raise ValueError(f"methods: unknown method {name!r} (known: {', '.join(METHODS)})")
    return METHODS[name](alpha)


def calibrate_quietly(cp: SplitCP, *args, **kwargs) -> SplitCP:
    """``cp.calibrate(*args, **kwargs)`` with its small-sample warnings silenced: an infinite
    threshold is reported in the table row's note, not on stderr."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return cp.calibrate(*args, **kwargs)


_calibrate = calibrate_quietly


class AdaptiveMethod:
    """The interface every method implements (see the module docstring).

    Parameters
    ----------
    alpha : float
        Miscoverage level in (0, 1).
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: What the sigma is computed from.
    inputs: ClassVar[str] = ""

    def __init__(self, alpha: float = 0.1):
        self.alpha = alpha
        self.models = None
        #: Calibration rows used (positions into ``cal``) and their sigma (None: unscaled).
        self.calibration_positions: np.ndarray | None = None
        self.calibration_sigma: np.ndarray | None = None

    def fit(self, models, k: int | None = None, participants=None, backbone=None, stage1_stride: int = 1,
            train: dict | None = None):
        """Take the difficulty models trained on the training rows (and what else the method
        needs: the horizon, the data and backbone for images, and ``train``, the source
        participant's rows of this predictor and horizon, for the methods that fit their own
        model); returns ``self``."""
        self.models, self.k = models, k
        self.participants, self.backbone, self.stage1_stride = participants, backbone, int(stage1_stride)
        return self

    def calibrate(self, cal: dict):
        """Calibrate on one split's calibration rows; returns ``self``."""
        raise NotImplementedError

    def predict(self, test: dict) -> Region:
        """Regions for the split's test rows."""
        raise NotImplementedError

    @property
    def provenance(self) -> dict:
        """What the sigma is made of: ``method``, ``inputs``, ``trained_on`` (participants),
        ``training_rows`` and the ``predictor`` whose scores it learned."""
        m = self.models
        out = {"method": self.name, "inputs": self.inputs, "trained_on": [], "training_rows": 0,
               "predictor": getattr(m, "predictor", None)}
        if m is not None and self._trained():
            out.update(trained_on=[m.source], training_rows=int(m.n_stage1))
        return out

    def _trained(self) -> bool:
        return True


@register
class StandardCP(AdaptiveMethod):
    """Split CP: one threshold for every frame."""

    name, inputs = "std-cp", "none (one threshold)"

    def calibrate(self, cal):
        self.cp, self.n_cal = _calibrate(SplitCP(self.alpha), cal["score"]), len(cal["score"])
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        n = len(test["score"])
        return Region(np.arange(n), self.cp.threshold(n=n), None, self.cp, self.n_cal)

    def _trained(self):
        return False


class NormalizedCP(AdaptiveMethod):
    """Normalized CP on ``score / sigma`` with a sigma model of the rows' features."""

    #: Which features of the rows the model reads.
    feature: ClassVar[str] = "feat"

    def model(self):
        """The sigma model (a :class:`~egocp.difficulty.DifficultyRegressor`)."""
        raise NotImplementedError

    def sigma(self, rows: dict) -> np.ndarray:
        return self.model().sigma(rows[self.feature])

    def calibrate(self, cal):
        self.calibration_sigma = self.sigma(cal)
        self.cp = _calibrate(SplitCP(self.alpha), cal["score"], sigma=self.calibration_sigma)
        self.n_cal = len(cal["score"])
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        sig = self.sigma(test)
        return Region(np.arange(len(test["score"])), self.cp.threshold(sigma=sig), sig, self.cp, self.n_cal)


@register
class SpeedCP(NormalizedCP):
    """Normalized CP with one raw causal feature as sigma, no training: the camera centre's
    speed over the last step, ``||c_i - c_{i-1}||`` per frame (the baseline a learned sigma has
    to beat). Speeds are floored at the 5th percentile of the calibration frames' positive
    speeds, so that a still camera gets a small region, not an empty one."""

    name, inputs = "speed", "one causal feature: the last step's centre speed (no training)"

    #: Column of the kinematic features (:data:`egocp.difficulty.FEATURE_NAMES`).
    column: ClassVar[int] = FEATURE_NAMES.index("trans_vel")

    def calibrate(self, cal):
        v = np.asarray(cal["feat"][:, self.column], dtype=float)
        positive = v[v > 0]
        self.floor = float(np.quantile(positive, 0.05)) if positive.size else 1.0
        return super().calibrate(cal)

    def sigma(self, rows):
        return np.maximum(np.asarray(rows["feat"][:, self.column], dtype=float), self.floor)

    def _trained(self):
        return False


class TrainedOnSourceCP(NormalizedCP):
    """Normalized CP with a sigma model fitted by the method itself on every source anchor of
    the predictor and horizon it runs on (``train``: the source participant's rows, none of
    which calibrates or tests)."""

    def make_model(self):
        """An unfitted model with ``fit(X, scores)`` and ``sigma(X)``."""
        raise NotImplementedError

    def fit(self, models, k=None, participants=None, backbone=None, stage1_stride=1, train=None):
        super().fit(models, k=k, participants=participants, backbone=backbone, stage1_stride=stage1_stride)
        if train is None or not len(train.get("score", ())):
            raise ValueError(f"the {self.name} method needs the source participant's rows (train=)")
        self.train_rows = len(train["score"])
        self.source = str(train["rows"]["participant"].iloc[0]) if "rows" in train else getattr(models, "source", "")
        self.fitted = self.make_model().fit(train["feat"], train["score"])
        return self

    def sigma(self, rows):
        return self.fitted.sigma(rows["feat"])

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

    def make_model(self):
        from egocp.difficulty.simple import LogLinearDifficulty

        return LogLinearDifficulty()


@register
class NeighbourCP(TrainedOnSourceCP):
    """Sigma from the 25 nearest source anchors in the causal kinematic features
    (:class:`egocp.difficulty.simple.NeighbourDifficulty`, as crepes' ``DifficultyEstimator``)."""

    name, inputs = "knn", "20 causal kinematic features, 25 nearest source anchors"

    def make_model(self):
        from egocp.difficulty.simple import NeighbourDifficulty

        return NeighbourDifficulty()


@register
class LeakyLogLinearCP(TrainedOnSourceCP):
    """The leakage ablation of ``loglinear``: the same model class and source rows, on the
    features that see poses up to ``i + k`` (no sign constraint: what peeking buys)."""

    name, inputs = "leaky-loglinear", "54 features that see the future, log-linear (an ablation)"
    feature = "leaky"

    def make_model(self):
        from egocp.difficulty.simple import LogLinearDifficulty

        return LogLinearDifficulty(monotone=())

    def fit(self, models, k=None, participants=None, backbone=None, stage1_stride=1, train=None):
        if train is not None and "leaky" in train:
            train = {**train, "feat": train["leaky"]}
        return super().fit(models, k=k, participants=participants, backbone=backbone, stage1_stride=stage1_stride,
                           train=train)

    def sigma(self, rows):
        return self.fitted.sigma(rows["leaky"])


@register
class ConditionalMethod(AdaptiveMethod):
    """Conditional calibration (Gibbs, Cherian and Candes 2023) over the class spanned by an
    intercept and the logs of the last step's centre and rotation speeds
    (:class:`egocp.conformal.conditional.ConditionalCP`): the calibration scores' 1 - alpha
    quantile regression on those features is each test frame's threshold, no training."""

    name, inputs = "conditional", "intercept, log centre and rotation speed of the last step (quantile regression)"

    #: Feature columns of the class, besides the intercept.
    columns: ClassVar[tuple] = (FEATURE_NAMES.index("trans_vel"), FEATURE_NAMES.index("rot_vel"))

    def _phi(self, feat) -> np.ndarray:
        f = np.asarray(feat, dtype=float)[:, list(self.columns)]
        return np.c_[np.ones(len(f)), np.log(np.maximum(f, 0.0) + self.offsets)]

    def calibrate(self, cal):
        from egocp.conformal.conditional import ConditionalCP
        from egocp.difficulty.simple import log_offsets

        # keeps the log finite for a still camera
        self.offsets = log_offsets(np.asarray(cal["feat"], dtype=float)[:, list(self.columns)])
        self.cp = calibrate_quietly(SplitCP(self.alpha), cal["score"])   # for the table's infinite-threshold note
        self.conditional = ConditionalCP(self.alpha).calibrate(self._phi(cal["feat"]), cal["score"])
        self.n_cal = len(cal["score"])
        self.calibration_positions = np.arange(self.n_cal)
        self.calibration_sigma = self.conditional.threshold(self._phi(cal["feat"]))
        return self

    def predict(self, test):
        radius = self.conditional.threshold(self._phi(test["feat"]))
        return Region(np.arange(len(test["score"])), radius, radius, self.cp, self.n_cal,
                      {"conditional_slack": self.conditional.slack})

    def _trained(self):
        return False


@register
class BridgeCP(NormalizedCP):
    """The paper's DINOv2-Bridge: kinematics regressed on Stage 1's image-based target."""

    name, inputs = "bridge", "20 causal kinematic features (target: Stage 1 on images)"

    def model(self):
        return self.models.bridge


@register
class KinematicCP(NormalizedCP):
    """The kinematic model: the same features regressed on the log score directly."""

    name, inputs = "kinematic", "20 causal kinematic features (target: log score)"

    def model(self):
        return self.models.kinematic


@register
class PooledCP(NormalizedCP):
    """The kinematic model trained on the source and the pooled participants."""

    name, inputs = "pooled", "20 causal kinematic features, several participants"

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
    """The leakage ablation: the kinematic model on features that see poses up to i + k."""

    name, inputs = "leaky", "54 features that see the future (an ablation)"
    feature = "leaky"

    def model(self):
        if self.k not in self.models.leaky:
            raise ValueError(f"the leakage ablation has no model for k={self.k} "
                             f"(trained for {sorted(self.models.leaky)})")
        return self.models.leaky[self.k]


@register
class OracleCP(NormalizedCP):
    """The realised score as sigma (floored): what a perfect difficulty model would give."""

    name, inputs = "oracle", "the frame's own realised score (a reference)"

    def sigma(self, rows):
        return np.maximum(rows["score"], self.models.sigma_floor)

    def _trained(self):
        return False


def first_halves(rows, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Split each participant's rows in time into a first half and a guarded second half.

    Parameters
    ----------
    rows : pandas.DataFrame, shape (N, ...)
        Anchor rows with ``participant``, ``video`` and ``anchor``, in time order within each
        video (the order of the anchor table).
    k : int
        Horizon in frames: second-half rows of the video where the first half ends, up to
        the first half's last target frame (its last anchor + ``k``), are left out, as the
        anchor table's within-participant guard does (no first-half target frame is a
        second-half anchor).

    Returns
    -------
    first, second : numpy.ndarray of int
        Positions into ``rows``: the first ``n // 2`` rows of each participant, and the rows
        after them beyond the guard.
    """
    participant = rows["participant"].to_numpy()
    video = rows["video"].to_numpy()
    anchor = rows["anchor"].to_numpy(np.int64)
    first, second = [], []
    for pid in dict.fromkeys(participant):
        pos = np.flatnonzero(participant == pid)
        if len(pos) < 2:
            continue
        head, tail = pos[: len(pos) // 2], pos[len(pos) // 2:]
        last = head[-1]
        guard = (video[tail] == video[last]) & (anchor[tail] <= anchor[last] + int(k))
        first.append(head)
        second.append(tail[~guard])
    empty = np.zeros(0, np.int64)
    return (np.concatenate(first) if first else empty), (np.concatenate(second) if second else empty)


@register
class OracleCalibrationCP(AdaptiveMethod):
    """A reference, not a method: standard split CP calibrated on the first half (in time) of
    each test participant's own frames, one threshold per participant, with regions for the
    guarded second halves only (:func:`first_halves`).

    It shows what one threshold would do without the shift between participants: the
    calibration participant is replaced by earlier frames of the same person. Every method
    is compared with it on the same second halves
    (:func:`egocp.study.halves.second_half_table`). The split's calibration participant is
    not used; its calibration rows are the first halves, which are test frames, so it stores
    no calibration rows.
    """

    name, inputs = "oracle-calibration", "none (one threshold per test participant, from its first half)"

    def calibrate(self, cal):
        self.n_cal = 0
        self.calibration_positions = np.zeros(0, np.int64)
        return self

    def predict(self, test):
        first, second = first_halves(test["rows"], self.k)
        participant = test["rows"]["participant"].to_numpy()
        radius = np.empty(len(second))
        cps = []
        for pid in dict.fromkeys(participant[second]):
            cp = _calibrate(SplitCP(self.alpha), test["score"][first[participant[first] == pid]])
            at = participant[second] == pid
            radius[at] = cp.threshold(n=int(at.sum()))
            cps.append(cp)
        self.n_cal = len(first)
        # the notes report an infinite threshold (a participant with too short a first half)
        shown = next((c for c in cps if np.isinf(c.q_hat_)), cps[0] if cps else SplitCP(self.alpha))
        return Region(second, radius, None, shown, self.n_cal)

    def _trained(self):
        return False


@register
class WeightedCP(AdaptiveMethod):
    """Weighted split CP under covariate shift: likelihood ratios of the test frames' features
    (never their scores) against the calibration frames', on pooled (else kinematic) sigma."""

    name, inputs = "weighted", "20 causal kinematic features and log sigma (classifier weights)"

    def model(self):
        return self.models.pooled if self.models.pooled is not None else self.models.kinematic

    def calibrate(self, cal):
        self.sig_cal = self.model().sigma(cal["feat"])
        self.cal = cal
        self.cp = _calibrate(SplitCP(self.alpha), cal["score"], sigma=self.sig_cal)
        self.n_cal = len(cal["score"])
        self.calibration_positions, self.calibration_sigma = np.arange(self.n_cal), self.sig_cal
        return self

    def predict(self, test):
        from egocp.conformal.weighted import shift_weights, weighted_thresholds

        cal, sig_cal = self.cal, self.sig_cal
        sig_test = self.model().sigma(test["feat"])
        w_cal, w_test = shift_weights(np.c_[cal["feat"], np.log(sig_cal)], np.c_[test["feat"], np.log(sig_test)])
        q = weighted_thresholds(cal["score"] / sig_cal, w_cal, w_test, self.alpha)
        return Region(np.arange(len(test["score"])), q * sig_test, sig_test, self.cp, self.n_cal)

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

    def subset(self, rows: dict) -> np.ndarray:
        """Positions of the rows whose anchor frame is a multiple of ``stage1_stride``; where
        no anchor is (a predictor whose anchors all sit off that grid), every
        ``stage1_stride``-th row instead, so that the method never loses a split."""
        grid = np.flatnonzero(rows["rows"]["anchor"].to_numpy(np.int64) % self.stage1_stride == 0)
        return grid if len(grid) or not len(rows["score"]) else np.arange(0, len(rows["score"]), self.stage1_stride)

    def _sigma_of(self, rows: dict, positions: np.ndarray) -> np.ndarray:
        from egocp.difficulty.pipeline import _embed, prepare_embeddings
        from egocp.study.anchors import anchor_refs

        refs = anchor_refs(self.participants, rows["rows"].iloc[positions])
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
        cp = _calibrate(SplitCP(self.alpha), self.cal["score"][self.cal_positions], sigma=sig_cal)
        return Region(ti, cp.threshold(sigma=sig_test), sig_test, cp, self.n_cal)


@register
class MondrianCP(AdaptiveMethod):
    """One threshold per quartile of the Bridge's sigma (edges from the calibration frames);
    a test frame in a quartile that no calibration frame fills joins the nearest one below."""

    name, inputs = "mondrian", "quartiles of the Bridge's sigma"

    def calibrate(self, cal):
        from egocp.conformal import assign_bins, fit_bin_edges

        sig_cal = self.models.bridge.sigma(cal["feat"])
        self.edges = fit_bin_edges(sig_cal, 4)
        b_cal = assign_bins(sig_cal, self.edges)
        self.present = np.unique(b_cal)
        self.cp = _calibrate(SplitCP(self.alpha), cal["score"], sigma=None, bins=b_cal)
        self.n_cal = len(cal["score"])
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        from egocp.conformal import assign_bins

        b_test = assign_bins(self.models.bridge.sigma(test["feat"]), self.edges)
        # tied sigmas (many at the floor) leave calibration bins empty: merged, never dropped
        b_test = self.present[np.clip(np.searchsorted(self.present, b_test, side="right") - 1, 0, None)]
        return Region(np.arange(len(test["score"])), self.cp.threshold(bins=b_test), None, self.cp, self.n_cal,
                      {"mondrian_bins": int(len(self.present))})
