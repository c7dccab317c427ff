"""The computation behind ``egocp calibrate``: a conformal region for a user's own estimator.

:func:`run_calibrate` takes one :class:`CalibrateOptions` record (:mod:`egocp.calibrate.options`:
the files, score, split and alignment, with a :class:`ReadOptions` for how the files are
read; checked when made, errors naming the field) and chains the steps, one function each in
:mod:`egocp.calibrate.steps`, into a :class:`CalibrationResult` of named fields
(:mod:`egocp.calibrate.result`); :mod:`egocp.calibrate.outputs` writes its JSON
(:meth:`CalibrationResult.to_json`), the per-pair CSV and the figure:

====  ==========================  ==============================================================
step  function                    what it does
====  ==========================  ==============================================================
1     :func:`read_input`          read an estimate or ground-truth file (TUM, KITTI, EuRoC,
                                  Aria MPS, a CSV with named columns, EPIC-Fields; detected
                                  from the file where unambiguous)
2     :func:`pair_poses`          pair estimate and ground-truth poses (nearest timestamp, index
                                  for KITTI, equal frame number for EPIC-Fields); keeps the
                                  paired :class:`~egocp.geometry.Poses`, not only their scores
3     :func:`split_pairs`         calibration/test pairs: from separate files, or one pair of
                                  files split ``random`` | ``time`` | ``sequence`` | ``group``
                                  | ``none`` (:mod:`egocp.calibrate.splits`); with
                                  ``relation="relative"`` the relative pose pairs of
                                  :mod:`egocp.calibrate.relative` instead; a random split is
                                  checked against block splits
                                  (:mod:`egocp.calibrate.exchangeability`)
4     :func:`align_estimates`     the alignment (``none`` | ``origin`` | ``se3`` | ``sim3``,
                                  :func:`egocp.geometry.align`) fitted on the calibration pairs
                                  only, applied to every estimate pose (calibration and test);
                                  with ``none``, a warning where the pairs look like two frames
5     :func:`score_pairs`         non-conformity scores of the (aligned) pairs
6     :func:`run_calibrate`       split CP on the calibration scores: threshold, region size,
                                  coverage of the test pairs, one row per pair, the error
                                  statistics (:mod:`egocp.calibrate.stats`) and the checks
                                  (:mod:`egocp.calibrate.checks`); :mod:`egocp.calibrate.run`
7     :func:`run_calibrate`       the test coverage per quartile of the estimate's causal
                                  speed, edged on the calibration pairs, with block-bootstrap
                                  intervals, per region (:mod:`egocp.calibrate.conditional`)
====  ==========================  ==============================================================

:mod:`egocp.calibrate.compare` reads saved JSON summaries back (checking their
``schema_version``) and tabulates them side by side (``egocp compare``).

Why the split matters: split CP's guarantee needs calibration and test pairs that are
exchangeable. A ``random`` split makes them so. A ``time`` split (first part calibrates,
the rest tests) need not be: the error distribution drifts along a trajectory, and on TUM
fr1/xyz (RGBD-SLAM estimate) the time split covers 0.865 against 0.902 averaged over 1000
random splits at ``alpha = 0.1``. A ``sequence`` split assigns whole contiguous blocks at
random, so it tests on stretches the calibration never saw (blocks are exchangeable, frames
within a block are not: the guarantee holds for blocks, only roughly for frames).

Why alignment matters: an estimator that reports poses in its own world frame (ORB-SLAM
starts at the identity; monocular methods have no scale) has "errors" that are mostly the
frame difference: on TUM fr2/desk with ORB-SLAM the unaligned region is 180 deg / 5.3 m,
the Sim(3)-aligned one 1.3 deg / 23 mm. The alignment belongs to the predictor, so it is
fitted on calibration pairs only and the test pairs stay exchangeable with them.

Units: rotation errors are degrees; translations (centre errors, the region's translation
bound) are in the ground truth's units (metres for TUM, KITTI, EuRoC and Aria, scene units
for EPIC-Fields, whose COLMAP scale is arbitrary, the file's own for a CSV); the score is in
"score units" (see :func:`units`).
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "FORMATS": "egocp.calibrate.steps",
        "ALIGN_METHODS": "egocp.calibrate.steps",
        "TRANSLATION_UNITS": "egocp.calibrate.steps",
        "SPLITS": "egocp.calibrate.steps",
        "PER_FRAME_COLUMNS": "egocp.calibrate.steps",
        "PosePairs": "egocp.calibrate.steps",
        "Split": "egocp.calibrate.steps",
        "CalibrationResult": "egocp.calibrate.result",
        "read_input": "egocp.calibrate.steps",
        "pair_poses": "egocp.calibrate.steps",
        "split_pairs": "egocp.calibrate.steps",
        "align_estimates": "egocp.calibrate.steps",
        "score_pairs": "egocp.calibrate.steps",
        "units": "egocp.calibrate.steps",
        "run_calibrate": "egocp.calibrate.run",
        "CalibrateOptions": "egocp.calibrate.options",
        "ReadOptions": "egocp.calibrate.options",
        "REGIONS": "egocp.calibrate.options",
        "SCHEMA_VERSION": "egocp.calibrate.result",
        "check_input_path": "egocp.calibrate.steps",
        "statistics_table": "egocp.calibrate.stats",
        "pair_error_statistics": "egocp.calibrate.stats",
        "is_timed": "egocp.calibrate.steps",
        "pairing_format": "egocp.calibrate.steps",
        "cal_blocks": "egocp.calibrate.steps",
        "frame_gap_note": "egocp.calibrate.steps",
        "split_mask": "egocp.calibrate.splits",
        "read_group_input": "egocp.calibrate.steps",
        "RELATIONS": "egocp.calibrate.relative",
        "relative_split": "egocp.calibrate.relative",
        "relative_pairs": "egocp.calibrate.relative",
        "block_split_coverage": "egocp.calibrate.exchangeability",
        "per_frame_table": "egocp.calibrate.outputs",
        "summary_json": "egocp.calibrate.outputs",
        "calibration_figure": "egocp.calibrate.outputs",
        "trailing_mean": "egocp.calibrate.outputs",
        "FrameTable": "egocp.calibrate.frames",
        "read_summary": "egocp.calibrate.compare",
        "compare_table": "egocp.calibrate.compare",
    },
)
