"""The registry of adaptive methods and what every method receives and returns.

A method is one class (:class:`AdaptiveMethod`) that carries, besides its three steps, what
the tables and the paper say about it:

==============  ===============================================================================
attribute       meaning
==============  ===============================================================================
``name``        registry name (the ``method`` column of every table)
``label``       what it is, for captions, the index page and the method table of docs/study.md
``tex``         its row name in the LaTeX Table 3
``order``       its position in Table 3 (smaller first; ties in registration order)
``kind``        ``"method"``, ``"ablation"`` (sees the future) or ``"reference"`` (not a method)
``causal``      its region's size comes from a difficulty of its own known at the anchor (frames
                up to ``i``, no images, never the outcome): the candidates of "the best causal
                sigma"
``learned``     its sigma (or bins) come from a model trained on source rows
``ranked``      its sigma is ranked against the held-out scores (the sigma-rank table)
``rank_order``  its position in the sigma-rank table (None: ``order``)
``sigma_from_calibration``  its sigma is fitted on the calibration rows' scores (so its rank on
                them is in-sample: not a candidate of the recommended method,
                :mod:`egocp.study.methods.choice`)
==============  ===============================================================================

Tables read the registry when they run (:func:`method_names`, :func:`method_labels`,
:func:`method_tex`), so a method registered after import is in Table 3, the sigma-rank table
and the LaTeX without any other edit.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from egocp.conformal import SplitCP

__all__ = ["SplitRows", "Region", "AdaptiveMethod", "METHODS", "register", "unregister", "get_method",
           "method_names", "method_labels", "method_tex", "calibrate_quietly", "KINDS"]

#: What a registered class may be.
KINDS = ("method", "ablation", "reference")


@dataclass(frozen=True, eq=False)
class SplitRows:
    """The rows of one side of a split (calibration, test or training) that a method sees.

    Attributes
    ----------
    score : numpy.ndarray of float, shape (N,)
        The non-conformity score of each row (score units: the geodesic score, or the kind a
        table asked for).
    feat : numpy.ndarray of float, shape (N, 20), or None
        The causal kinematic features (:data:`egocp.difficulty.FEATURE_NAMES`; frames up to
        the anchor).
    leaky : numpy.ndarray of float, shape (N, 18), or None
        The leakage ablation's features: the target frame's local motion
        (:data:`egocp.difficulty.LEAKY_FEATURE_NAMES`; poses up to ``i + k``, no residual or
        score).
    disp : numpy.ndarray of float, shape (N,), or None
        The true camera displacement ``||c_i - c_{i-1}||`` (scene units; known at the anchor).
    rows : pandas.DataFrame, or None
        The N anchor-table rows themselves (``participant, video, anchor, ...``), in time
        order within each video: what Stage 1 embeds and the oracle calibration halves.
    """

    score: np.ndarray
    feat: np.ndarray | None = None
    leaky: np.ndarray | None = None
    disp: np.ndarray | None = None
    rows: object = None

    def __post_init__(self):
        score = np.asarray(self.score, dtype=float)
        if score.ndim != 1:
            raise ValueError(f"score: expected shape (N,), got {score.shape}")
        object.__setattr__(self, "score", score)
        for name in ("feat", "leaky"):
            value = getattr(self, name)
            if value is not None and (np.ndim(value) != 2 or len(value) != len(score)):
                raise ValueError(f"{name}: expected shape ({len(score)}, F), got {np.shape(value)}")
        if self.disp is not None and np.shape(self.disp) != score.shape:
            raise ValueError(f"disp: expected shape ({len(score)},), got {np.shape(self.disp)}")
        if self.rows is not None and len(self.rows) != len(score):
            raise ValueError(f"rows: expected {len(score)} rows, got {len(self.rows)}")

    def __len__(self) -> int:
        return len(self.score)

    def with_score(self, score) -> "SplitRows":
        """The same rows with another score of each (the balanced score, say)."""
        return replace(self, score=score)

    @classmethod
    def from_anchors(cls, participants: dict, rows, features: bool = True) -> "SplitRows":
        """The rows of an anchor-table slice: ``score`` the geodesic score, ``disp`` the
        displacement and, with ``features``, ``feat`` and ``leaky`` from the participants'
        poses (:func:`egocp.study.anchors.anchor_features`)."""
        from egocp.study.anchors import anchor_features

        feat = anchor_features(participants, rows) if features else None
        leaky = anchor_features(participants, rows, leaky=True) if features else None
        return cls(rows["score_geodesic"].to_numpy(float), feat, leaky, rows["displacement"].to_numpy(float), rows)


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


#: ``{name: class}`` of every registered method, in registration order.
METHODS: dict[str, type] = {}


def register(cls):
    """Class decorator: add ``cls`` to :data:`METHODS` under ``cls.name`` (its ``name``,
    ``label``, ``tex`` and ``kind`` checked)."""
    if not cls.name or not isinstance(cls.name, str):
        raise ValueError(f"register: {cls.__name__} has no name")
    if not cls.label or not cls.tex:
        raise ValueError(f"register: method {cls.name!r} needs a label and a tex name")
    if cls.kind not in KINDS:
        raise ValueError(f"register: method {cls.name!r} has kind {cls.kind!r}, expected one of {KINDS}")
    METHODS[cls.name] = cls
    return cls


def unregister(name: str) -> type:
    """Remove a method from the registry (``KeyError`` naming it where it is not there)."""
    if name not in METHODS:
        raise KeyError(f"unregister: no method {name!r} is registered")
    return METHODS.pop(name)


def get_method(name: str, alpha: float = 0.1) -> "AdaptiveMethod":
    """A new method object by name (``ValueError`` naming the known ones otherwise)."""
    if name not in METHODS:
        raise ValueError(f"methods: unknown method {name!r} (known: {', '.join(method_names())})")
    return METHODS[name](alpha)


def method_names(*, causal: bool | None = None, learned: bool | None = None, ranked: bool | None = None,
                 kind: str | None = None, order: str = "table") -> tuple:
    """The registered methods' names, filtered by their flags, in table or rank order.

    Parameters
    ----------
    causal, learned, ranked : bool, optional
        Keep the methods whose flag has this value (None: either).
    kind : str, optional
        Keep one kind of :data:`KINDS`.
    order : {"table", "ranks"}
        Table 3's order (``order``) or the sigma-rank table's (``rank_order``, else ``order``);
        ties in registration order.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> method_names(causal=True, ranked=True, learned=True)
    ('knn', 'loglinear', 'bridge', 'kinematic', 'pooled', 'quantile')
    """
    if order not in ("table", "ranks"):
        raise ValueError(f"order: expected 'table' or 'ranks', got {order!r}")
    wanted = {"causal": causal, "learned": learned, "ranked": ranked, "kind": kind}
    keep = [(i, cls) for i, cls in enumerate(METHODS.values())
            if all(v is None or getattr(cls, k) == v for k, v in wanted.items())]

    def key(item):
        i, cls = item
        at = cls.rank_order if order == "ranks" and cls.rank_order is not None else cls.order
        return float(at), i

    return tuple(cls.name for _, cls in sorted(keep, key=key))


def method_labels() -> dict:
    """``{name: label}`` of every registered method, in table order."""
    return {m: METHODS[m].label for m in method_names()}


def method_tex() -> dict:
    """``{name: LaTeX row name}`` of every registered method, in table order."""
    return {m: METHODS[m].tex for m in method_names()}


def calibrate_quietly(cp: SplitCP, *args, **kwargs) -> SplitCP:
    """``cp.calibrate(*args, **kwargs)`` with its small-sample warnings silenced: an infinite
    threshold is reported in the table row's note, not on stderr."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return cp.calibrate(*args, **kwargs)


class AdaptiveMethod:
    """The interface every method implements (see :mod:`egocp.study.methods`).

    Parameters
    ----------
    alpha : float
        Miscoverage level in (0, 1).
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: What the sigma is computed from (the stored provenance's ``inputs``).
    inputs: ClassVar[str] = ""
    #: What the method is, for captions and the method tables.
    label: ClassVar[str] = ""
    #: Its row name in the LaTeX Table 3.
    tex: ClassVar[str] = ""
    #: Position in Table 3 (smaller first); a new method goes last by default.
    order: ClassVar[float] = 1000.0
    #: ``"method"``, ``"ablation"`` or ``"reference"``.
    kind: ClassVar[str] = "method"
    #: Its difficulty is known at the anchor without images or the outcome (module docstring).
    causal: ClassVar[bool] = False
    #: Its sigma (or bins) come from a model trained on source rows.
    learned: ClassVar[bool] = True
    #: Its sigma is ranked against the held-out scores.
    ranked: ClassVar[bool] = False
    #: Position in the sigma-rank table (None: :attr:`order`).
    rank_order: ClassVar[float | None] = None
    #: Its sigma is fitted on the calibration rows' scores (its calibration rank is in-sample).
    sigma_from_calibration: ClassVar[bool] = False

    def __init__(self, alpha: float = 0.1):
        self.alpha = alpha
        self.models = None
        #: Calibration rows used (positions into ``cal``) and their sigma (None: unscaled).
        self.calibration_positions: np.ndarray | None = None
        self.calibration_sigma: np.ndarray | None = None

    def fit(self, models, k: int | None = None, participants=None, backbone=None, stage1_stride: int = 1,
            train: SplitRows | None = None):
        """Take the difficulty models trained on the training rows (and what else the method
        needs: the horizon, the data and backbone for images, and ``train``, the source
        participant's rows of this predictor and horizon, for the methods that fit their own
        model); returns ``self``."""
        self.models, self.k = models, k
        self.participants, self.backbone, self.stage1_stride = participants, backbone, int(stage1_stride)
        return self

    def calibrate(self, cal: SplitRows):
        """Calibrate on one split's calibration rows; returns ``self``."""
        raise NotImplementedError

    def predict(self, test: SplitRows) -> Region:
        """Regions for the split's test rows."""
        raise NotImplementedError

    @property
    def provenance(self) -> dict:
        """What the sigma is made of: ``method``, ``inputs``, ``trained_on`` (participants),
        ``training_rows`` and the ``predictor`` whose scores it learned."""
        m = self.models
        out = {"method": self.name, "inputs": self.inputs, "trained_on": [], "training_rows": 0,
               "predictor": getattr(m, "predictor", None)}
        if m is not None and self.learned:
            out.update(trained_on=[m.source], training_rows=int(m.n_stage1))
        return out
