"""The facts every page, caption and table stage states about a run's data: participants,
predictors and their labels, the length unit and how the data are named.

Built from the stored per-anchor table (``results/anchors.parquet``) and the data's metadata,
so the stage that writes a table and the notebook that shows it say the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

__all__ = ["StudyFacts"]


@dataclass(frozen=True)
class StudyFacts:
    """What the run's per-anchor table holds and how its units are named.

    Attributes
    ----------
    anchors : pandas.DataFrame
        The per-anchor table (:func:`egocp.study.anchors.anchor_table`), kept to the
        predictors, horizons and participants asked for.
    root : str
        Where the data lives.
    meta : dict or None
        The synthetic set's metadata (None for EPIC-Fields data).
    skipped : dict of str to str
        Predictors asked for that did not run, with why.
    participants, predictors : list of str
        Those the table holds, in its order.
    labels, backends : dict of str to str
        Per predictor: its label for figures (naming a stand-in backend) and its backends.
    """

    anchors: pd.DataFrame
    root: str
    meta: dict | None
    skipped: dict = field(default_factory=dict)
    participants: list = field(default_factory=list)
    predictors: list = field(default_factory=list)
    labels: dict = field(default_factory=dict)
    backends: dict = field(default_factory=dict)

    @classmethod
    def from_anchors(cls, anchors: pd.DataFrame, root, meta: dict | None, skipped: dict | None = None,
                     predictors=None, horizons=None, participants=None) -> "StudyFacts":
        """The facts of ``anchors`` kept to ``predictors``, ``horizons`` and ``participants``
        (each None: all of the table's)."""
        from egocp.study.labels import predictor_label

        keep = pd.Series(True, index=anchors.index)
        if predictors is not None:
            keep &= anchors["predictor"].isin(list(predictors))
        if horizons is not None:
            keep &= anchors["k"].isin([int(k) for k in horizons])
        if participants:
            keep &= anchors["participant"].isin(list(participants))
        table = anchors[keep].reset_index(drop=True)
        backends = {n: sorted(set(map(str, g))) for n, g in table.groupby("predictor", sort=False)["backend"]}
        return cls(table, str(root), meta, dict(skipped or {}), [str(p) for p in pd.unique(table["participant"])],
                   [str(p) for p in pd.unique(table["predictor"])],
                   {n: predictor_label(n, set(b)) for n, b in backends.items()},
                   {n: ", ".join(b) for n, b in backends.items()})

    @property
    def synthetic(self) -> bool:
        return self.meta is not None

    @property
    def unit_mm(self) -> float | None:
        """Millimetres per scene unit on the synthetic set (1 before generator 2.0); None on
        EPIC-Fields, whose COLMAP units have no scale."""
        return float(self.meta.get("score_unit_mm", 1.0)) if self.synthetic else None

    @property
    def score_unit(self) -> str:
        """The unit of scores, centres and radii, as the captions name it."""
        return f"scene units of {self.unit_mm:g} mm" if self.synthetic else "COLMAP units"

    @property
    def length(self) -> tuple:
        """``(scale, unit)``: scene units times ``scale`` are ``unit`` (metres on the synthetic set)."""
        return (self.unit_mm * 1e-3, "m") if self.synthetic else (1.0, "COLMAP units")

    @property
    def data_label(self) -> str:
        return ("the synthetic egocentric kitchens (not EPIC-Fields)" if self.synthetic
                else f"EPIC-Fields data from {self.root}")
