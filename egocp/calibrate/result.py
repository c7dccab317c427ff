"""What :func:`~egocp.calibrate.run.run_calibrate` computed, as named fields, and its JSON summary.

:class:`CalibrationResult` is shaped after evo's ``Result``: the numbers and the per-pair
arrays in one record, written by separate tools (:mod:`egocp.calibrate.outputs`) and
compared by another (:mod:`egocp.calibrate.compare`). :meth:`CalibrationResult.to_json` is
the summary that ``egocp calibrate --json`` writes, in the layout of :data:`SCHEMA_VERSION`.

Standard library only (the per-pair table holds numpy columns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from egocp.calibrate.frames import FrameTable
from egocp.calibrate.steps import Split, units

__all__ = ["CalibrationResult", "SCHEMA_VERSION"]

#: Version of the JSON summary's layout; ``egocp compare`` refuses files of another version.
#: 1: ``schema_version``, ``pairing``, ``weights``, ``error_statistics`` and ``outputs`` added
#: (files without a ``schema_version`` come from before).
SCHEMA_VERSION = 1


@dataclass(eq=False)
class CalibrationResult:
    """A conformal region calibrated on (estimate, ground truth) pairs, and how it was made.

    Translations (the region's bound, centre errors) are in the ground truth's units
    (:attr:`units`); rotations in degrees; the threshold in score units.

    Attributes
    ----------
    alpha : float
        Miscoverage level, as given.
    kind : str
        The score (``geodesic``, ``chordal``, ``vector``); the JSON's ``"score"``.
    w_rot, w_trans : float
        The score's weights (``w_rot`` fitted where :attr:`w_rot_method` is ``"balanced"``).
    w_rot_method : {"fixed", "balanced"}
    balanced_length_scale : float or None
        ``l`` of a balanced weight (``w_rot = w_trans * l^2``; translation units per radian
        for ``geodesic``); None for a fixed weight.
    format : str
        The calibration ground truth's format (it fixes the translation unit).
    formats : dict
        ``{"cal_est": format, "cal_gt": ..., "test_est": ..., "test_gt": ...}``: the format
        each file was read as (test files only where given).
    files : dict
        ``{"cal_est": path, "cal_gt": path[, "test_est": ..., "test_gt": ...]}`` as strings
        (``cal_gt`` is ``cal_est`` for one file holding both).
    pairing : dict
        How the poses were paired: ``method`` (``time``, ``index``, ``frame``, ``row``),
        ``description``, ``max_diff_s`` (by time) and ``n_competing`` (per pair of files,
        estimate poses that lost their ground-truth pose to a nearer one).
    split : Split
        Which calibration/test split ran (``method`` ``files`` for separate test files).
    alignment : dict
        ``{"method": "none"}``, or the fitted transform, the pairs it used and the RMS centre
        and median rotation errors of the calibration pairs before and after it
        (:func:`~egocp.calibrate.steps.align_estimates`).
    n_pairs : int
        Pairs made from the files (calibration and test files together where separate).
    n_cal, n_test : int, int or None
        Calibration and test pairs (``n_test`` None without a test set).
    n_cal_unmatched : int
        Estimate poses of the calibration files without a ground-truth partner.
    n_test_unmatched : int or None
        The same of separate test files (None for a split).
    threshold : float
        The split-CP radius ``q_hat`` in score units (``inf`` with too few calibration pairs).
    region_rotation_deg, region_translation : float or None
        The region's bounds: the largest rotation error covered with an exact centre
        (degrees) and the largest centre error covered with an exact rotation; None for the
        ``vector`` score, which has no such bounds.
    cal_coverage : float
        Share of calibration pairs inside their region.
    test_coverage : float or None
        Share of test pairs inside their region (None without a test set).
    error_statistics : dict
        RMSE, mean, median, std, min and max of the centre and rotation errors of all pairs,
        before and after the alignment (:func:`~egocp.calibrate.stats.pair_error_statistics`).
    relation : dict
        What each pair scores: ``{"kind": "absolute"}``, or for relative pose errors the
        ``delta`` and ``delta_unit``, the relative pairs of each set (``n_relative_pairs``)
        and those dropped for straddling a cut (``n_dropped_straddling``)
        (:mod:`egocp.calibrate.relative`); the JSON's ``"relation"``.
    block_split_coverage : dict or None
        For a random split, the test coverage of the block split rerun over 20 seeds (mean,
        min, max, each seed's) (:mod:`egocp.calibrate.exchangeability`); None otherwise.
    warnings : list of str
        What the user must know (a split that is not exchangeable, an infinite threshold).
    frames : FrameTable
        One row per pair, calibration rows first (each set in time order): the columns of
        :data:`~egocp.calibrate.steps.PER_FRAME_COLUMNS` plus ``gt_x, gt_y, gt_z``
        (ground-truth centre); ``frames["score"]`` is a numpy column,
        ``frames.to_pandas()`` a DataFrame where pandas is installed.
    egocp_version : str
        The egocp that computed it.
    region : {"ball", "box"}
        The regions reported: the score's ball alone, or also the box (:attr:`box`). The
        top-level ``threshold``, bounds and ``test_coverage`` and the per-frame ``radius`` and
        ``covered`` are always the ball's.
    box : dict or None
        With ``region="box"``: the joint rotation and centre bounds
        (:func:`~egocp.calibrate.box_region.box_region`: ``m_rot_deg``, ``m_trans``,
        ``threshold``, ``rotation_deg``, ``translation``, ``cal_coverage``, ``test_coverage``,
        the ball's numbers beside them and which per-frame columns belong to which region);
        the frames then hold ``box_score`` and ``box_covered``.
    difficulty : dict
        The causal difficulty the frames are stratified by
        (:meth:`egocp.difficulty.causal.CausalSpeed.definition`, with the clock it ran on);
        each pair's value and quartile are the ``difficulty`` and ``quartile`` columns of
        :attr:`frames` (quartile 0: no difficulty).
    difficulty_edges : tuple of float or None
        The interior quartile edges, fitted on the calibration pairs' difficulty alone (None
        where none could be: :attr:`conditional_note`).
    conditional_coverage : dict of str to ConditionalCoverage
        Region name (``"standard"`` first) to its test coverage per quartile with
        block-bootstrap intervals (:mod:`egocp.calibrate.conditional`); empty without a test set.
    conditional_note : str or None
        Why there is no report, where there is none.
    adaptive : AdaptiveRegion or None
        The adaptive region beside the standard one (``CalibrateOptions(adaptive=...)``): its
        fitting and calibrating parts, threshold and per-pair radii
        (:class:`egocp.calibrate.adaptive.AdaptiveRegion`; its conditional coverage is
        :attr:`conditional_coverage` under its method's name); None without ``adaptive``. The
        JSON's ``"adaptive"``.
    """

    alpha: float
    kind: str
    w_rot: float
    w_trans: float
    w_rot_method: str
    format: str
    formats: dict
    files: dict
    pairing: dict
    split: Split
    alignment: dict
    n_pairs: int
    n_cal: int
    n_cal_unmatched: int
    threshold: float
    cal_coverage: float
    error_statistics: dict
    frames: FrameTable
    egocp_version: str
    balanced_length_scale: float | None = None
    n_test: int | None = None
    n_test_unmatched: int | None = None
    region_rotation_deg: float | None = None
    region_translation: float | None = None
    test_coverage: float | None = None
    relation: dict = field(default_factory=lambda: {"kind": "absolute"})
    block_split_coverage: dict | None = None
    warnings: list = field(default_factory=list)
    region: str = "ball"
    box: dict | None = None
    difficulty: dict = field(default_factory=dict)
    difficulty_edges: tuple | None = None
    conditional_coverage: dict = field(default_factory=dict)
    conditional_note: str | None = None
    adaptive: object = None

    @property
    def threshold_infinite(self) -> bool:
        """Whether the threshold is infinite (too few calibration pairs for ``alpha``)."""
        return math.isinf(self.threshold)

    @property
    def n_cal_min(self) -> int:
        """Fewest calibration pairs that give a finite threshold at :attr:`alpha`."""
        from egocp.conformal import min_calibration_size

        return min_calibration_size(self.alpha)

    @property
    def units(self) -> dict:
        """``{"translation": ..., "rotation": "deg", "score": ...}``: the units of the numbers."""
        return units(self.format, self.kind)

    def to_json(self, outputs: dict | None = None) -> dict:
        """The JSON summary (schema :data:`SCHEMA_VERSION`), as ``egocp calibrate --json`` writes it.

        Parameters
        ----------
        outputs : dict, optional
            ``{"per_frame": {"path", "sha256"}, "plot": ...}``: the files written with it,
            added as ``"outputs"`` (the command line's ``--per-frame`` and ``--plot``).

        Returns
        -------
        dict
            Plain JSON types; the threshold and the region bounds may be ``inf``
            (:func:`~egocp.calibrate.outputs.summary_json` writes those as ``null`` with a
            ``<key>_infinite: true`` flag).
        """
        weights = {"w_rot": self.w_rot, "w_trans": self.w_trans, "w_rot_method": self.w_rot_method}
        if self.balanced_length_scale is not None:
            weights["balanced_length_scale"] = self.balanced_length_scale
        out = {
            "schema_version": SCHEMA_VERSION,
            "egocp_version": self.egocp_version,
            "alpha": self.alpha,
            "score": self.kind,
            **weights,
            "format": self.format,
            "formats": dict(self.formats),
            "units": self.units,
            "files": dict(self.files),
            "pairing": self.pairing,
            "split": self.split.to_json(),
            "alignment": self.alignment,
            "n_pairs": self.n_pairs,
            "n_cal": self.n_cal,
        }
        method = self.split.method
        if method == "files":
            out["n_cal_unmatched"] = self.n_cal_unmatched
        else:
            out["n_unmatched"] = self.n_cal_unmatched
            if method == "none":
                out["n_cal_unmatched"] = self.n_cal_unmatched
        out["threshold"] = self.threshold
        out["threshold_infinite"] = self.threshold_infinite
        out["n_cal_min"] = self.n_cal_min
        if self.region_rotation_deg is not None:
            out["region_rotation_deg"] = self.region_rotation_deg
            out["region_translation"] = self.region_translation
        out["cal_coverage"] = self.cal_coverage
        if self.n_test is not None:
            out["n_test"] = self.n_test
            if self.n_test_unmatched is not None:
                out["n_test_unmatched"] = self.n_test_unmatched
            out["test_coverage"] = self.test_coverage
        out["relation"] = dict(self.relation)
        if self.block_split_coverage is not None:
            out["block_split_coverage"] = dict(self.block_split_coverage)
        out["region"] = self.region
        if self.box is not None:
            out["box"] = _finite_or_flagged(self.box)
        if self.difficulty:
            from egocp.calibrate.conditional import conditional_json

            out["conditional_coverage"] = conditional_json(self)
        out["error_statistics"] = self.error_statistics
        if self.adaptive is not None:
            out["adaptive"] = self.adaptive.to_json()
        out["warnings"] = list(self.warnings)
        if outputs is not None:
            out["outputs"] = outputs
        return out

    @property
    def summary(self) -> dict:
        """:meth:`to_json` (deprecated: read the fields, or call :meth:`to_json`; kept for one
        release, then removed)."""
        return self.to_json()


def _finite_or_flagged(block: dict) -> dict:
    """``block`` (and the dicts inside it) with each infinite number as None plus ``<key>_infinite: true``,
    as :func:`~egocp.calibrate.outputs.summary_json` writes the top level's (strict JSON has no ``inf``)."""
    out = {}
    for key, value in block.items():
        if isinstance(value, dict):
            out[key] = _finite_or_flagged(value)
        elif isinstance(value, float) and math.isinf(value):
            out[key], out[f"{key}_infinite"] = None, True
        else:
            out[key] = value
    return out
