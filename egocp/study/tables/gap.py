"""Table 1: the coverage gap of one threshold within each participant, and its regions.

- :func:`gap_table`: within-participant standard CP, one row per (participant, predictor,
  k), a group-by over the anchor table's roles (``results/gap.csv``);
- :func:`within_participant_regions`: every anchor with its cell's threshold and covered flag
  (the regions Table 1 summarises);
- :func:`block_sensitivity_table`: each cell's coverage and calibration-edged displacement
  Q4 with the interval of :func:`egocp.study.uncertainty.recalibrated_cell` at fixed blocks of
  100 / 300 / 1000 video frames instead of the calibration-chosen one
  (``results/block_sensitivity.csv``);
- :func:`egocp.study.quartiles.quartile_coverage` (re-exported): the coverage per quartile of
  the own score and the displacement (:data:`egocp.study.protocol.STRATA`).
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from egocp.study.anchors import anchor_cell, anchor_cells, anchor_table
from egocp.study.protocol import ALPHA, HORIZONS
from egocp.study.quartiles import quartile_coverage
from egocp.study.tables.common import (cell_backends, calibrate_quietly, infinite_note, names_in, nan_row,
                                        no_fallback_coverage, join_notes, quartile_note, unusable)

__all__ = ["gap_table", "within_participant_regions", "quartile_coverage", "block_sensitivity_table",
           "SENSITIVITY_COLUMNS"]

_calibrate = calibrate_quietly

_GAP_METRICS = ("threshold", "coverage", "q4_own", "q4_identity", "q4_displacement", "radius_trans")


def gap_table(participants, predictions, ks=HORIZONS, alpha: float = ALPHA,
              progress: bool = True, anchors: pd.DataFrame | None = None) -> pd.DataFrame:
    """Within-participant standard CP: one row per (participant, predictor, k).

    ``participants`` and ``predictions`` may be names only (or ``None``: every one the table
    holds) where ``anchors`` is given: the table then is a group-by over the stored spine,
    the backends read from its ``backend`` column.

    Each participant's anchors in chronological order (videos in id order); the first half
    calibrates, the second half tests, with the test anchors within ``k`` frames
    of the last calibration anchor left out (``role == "guard"``, counted in ``n_guard``): the
    ``role`` column of the anchor table, which ``anchors`` passes in when the caller has it
    (computed otherwise, with the guard).

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, backend, k, n_cal, n_test, n_fallback, threshold,
        coverage, q4_own, q4_identity, q4_displacement, radius_trans`` (the region's
        translation bound, scene units), ..., ``radius_deg`` (its rotation bound, degrees; with
        the paper's weights 180 wherever the threshold exceeds pi scene units): ``q4_own`` is the
        paper's Q4 (top quartile of test frames by their own score; for standard CP it
        equals ``q4_identity``), ``q4_displacement`` the honest conditional coverage in the
        top quartile of true camera displacement, known before the outcome. ``note`` is empty,
        or says why values are NaN (``"no calibration anchors"``, ``"no test anchors"``) or
        that the threshold is infinite (a coverage of 1 that means nothing).
        ``fallback_rate`` is the fraction of the cell's anchors where the predictor fell back
        to const-vel, ``coverage_no_fallback`` the test coverage over the frames where it did
        not (what the predictor's own estimates achieve). ``coverage`` and
        ``q4c_displacement`` (the coverage of the test frames above the calibration frames'
        75th percentile of displacement: edges known before any test outcome) have
        ``_lo``/``_hi`` (95% interval) and ``_se`` (bootstrap standard error) from
        :func:`recalibrated_cell`: calibration and test resampled together, the threshold and
        the edges recomputed in every replicate, whole videos where a half has at least
        :data:`~egocp.conformal.resampled.MIN_UNITS` of them and else blocks of ``block``
        rows within each video, the length chosen on the calibration half (``block_source``:
        the series that chose it; ``capped``: whether it reached a quarter of the shorter
        half). ``q4_own`` and ``q4_displacement`` rank the test frames themselves (the paper's
        Q4, not a stratum known before the outcome): their ``_lo``/``_hi`` resample the test
        half in blocks of ``block_frames`` video frames with the calibration fixed
        (:class:`egocp.study.uncertainty.CellResamples`). ``coverage_resplit_mean/_lo/_hi`` and
        ``q4c_displacement_resplit_mean/_lo/_hi``: the mean and the central 95% of the same
        statistics over ``n_resplits`` random halves made of whole blocks of video frames
        (:func:`egocp.study.uncertainty.block_resplits`, a ``k``-frame guard at every
        boundary between the halves): how much the one chronological split's numbers depend
        on where the halves fall.
    """
    from egocp.conformal import SplitCP, q4_identity, region_size, stratified_coverage
    from egocp.study.uncertainty import CellResamples, cell_interval_columns, recalibrated_cell, resplit_spread

    anchors = anchor_table(participants, predictions, ks) if anchors is None else anchors
    cells, backends = anchor_cells(anchors), cell_backends(predictions, anchors)
    rows = []
    names = names_in(predictions, anchors, "predictor")
    jobs = [(pid, name, int(k)) for pid in names_in(participants, anchors, "participant") for name in names for k in ks]
    for pid, name, k in tqdm(jobs, desc="gap table", disable=not progress):
        cell = anchor_cell(cells, pid, name, k)
        is_cal = (cell["role"] == "calibration").to_numpy()
        is_test = (cell["role"] == "test").to_numpy()          # guard anchors are in neither half
        s = cell["score_geodesic"].to_numpy(float)
        disp = cell["displacement"].to_numpy(float)
        fb = cell["fallback"].to_numpy(bool)
        n_fallback = int(fb.sum())
        cal, test = s[is_cal], s[is_test]
        backend = backends.get((name, k))
        why = unusable(len(cal), len(test))
        if why:
            rows.append(nan_row(_GAP_METRICS, participant=pid, predictor=name, backend=backend, k=k,
                                 n_cal=len(cal), n_test=len(test), n_fallback=n_fallback,
                                 note=why, fallback_rate=n_fallback / max(len(s), 1),
                                 coverage_no_fallback=float("nan"), n_guard=int((~is_cal & ~is_test).sum())))
            continue
        cp = _calibrate(SplitCP(alpha), cal)
        covered = cp.covers(test)
        cov = float(covered.mean())
        video = cell["video"].to_numpy()
        spread = CellResamples(cell["anchor"].to_numpy()[is_test], video[is_test],
                               {"own": test, "displacement": disp[is_test]})
        test_edged = {c: v for c, v in spread.intervals(covered).items() if c.startswith(("q4_own", "q4_displacement"))}
        both = recalibrated_cell(cal, test, alpha, cal_difficulty=disp[is_cal], test_difficulty=disp[is_test],
                                 cal_videos=video[is_cal], test_videos=video[is_test])
        rows.append({
            "participant": pid, "predictor": name, "backend": backend, "k": k, "n_cal": len(cal),
            "n_test": len(test), "n_fallback": n_fallback, "threshold": cp.q_hat_,
            "coverage": cov, "q4_own": float(stratified_coverage(covered, test).coverage.iloc[-1]),
            "q4_identity": q4_identity(cov),
            "q4_displacement": float(stratified_coverage(covered, disp[is_test]).coverage.iloc[-1]),
            "radius_trans": float(region_size(cp.q_hat_).translation),
            "note": join_notes(infinite_note(cp, alpha), quartile_note(len(test))),
            "fallback_rate": n_fallback / max(len(s), 1),
            "coverage_no_fallback": no_fallback_coverage(covered, fb[is_test]),
            "n_guard": int((~is_cal & ~is_test).sum()),
            "radius_deg": float(region_size(cp.q_hat_).rotation_deg),
            **test_edged, "block_frames": spread.block_frames, **cell_interval_columns(both, {4: "q4c_displacement"}),
            **resplit_spread(s, disp, cell["anchor"].to_numpy(), cell["video"].to_numpy(), k, alpha),
        })
    table = pd.DataFrame(rows)
    if "radius_deg" not in table:
        table["radius_deg"] = np.nan
    return table


def within_participant_regions(anchors: pd.DataFrame, alpha: float = ALPHA) -> pd.DataFrame:
    """Every anchor with the threshold of its within-participant standard CP and its covered flag.

    Parameters
    ----------
    anchors : pandas.DataFrame
        An anchor table (:func:`anchor_table`).
    alpha : float

    Returns
    -------
    pandas.DataFrame
        ``anchors`` plus ``threshold`` (the cell's conformal threshold on the geodesic score,
        calibrated on its ``role == "calibration"`` rows; ``inf`` where they are too few, NaN
        where there are none) and ``covered`` (``score_geodesic <= threshold``; meaningful on
        the test rows, which :func:`gap_table` summarises).
    """
    from egocp.conformal import SplitCP

    out = anchors.copy()
    out["threshold"] = np.nan
    for _, rows in anchors.groupby(["participant", "predictor", "k"], sort=False):
        cal = rows.loc[rows.role == "calibration", "score_geodesic"].to_numpy(float)
        if len(cal):
            with warnings.catch_warnings():   # an infinite threshold is reported by the tables' notes
                warnings.simplefilter("ignore")
                out.loc[rows.index, "threshold"] = SplitCP(alpha).calibrate(cal).q_hat_
    out["covered"] = out["score_geodesic"] <= out["threshold"]
    return out


#: Columns of :func:`block_sensitivity_table`.
SENSITIVITY_COLUMNS = ["participant", "predictor", "k", "stratum", "block_frames", "block", "cal_scheme",
                       "test_scheme", "n", "estimate", "lo", "hi", "se"]


def block_sensitivity_table(anchors: pd.DataFrame, alpha: float = ALPHA, block_frames=(100, 300, 1000),
                            predictors=None, n_resamples: int | None = None) -> pd.DataFrame:
    """How Table 1's intervals depend on the block: each within-participant cell's overall
    coverage and calibration-edged displacement Q4 with the interval of
    :func:`egocp.study.uncertainty.recalibrated_cell` at fixed blocks of video frames.

    Parameters
    ----------
    anchors : pandas.DataFrame
        The anchor table with its ``role`` column (:func:`anchor_table`).
    alpha : float
    block_frames : sequence of int
        Video frames per block; :func:`egocp.study.uncertainty.block_rows` turns them into rows
        of each cell (a strided predictor's rows are fewer frames apart).
    predictors : sequence of str, optional
        Default every predictor of the table.
    n_resamples : int, optional
        Default :data:`egocp.study.uncertainty.RESAMPLES`.

    Returns
    -------
    pandas.DataFrame
        :data:`SENSITIVITY_COLUMNS`, per cell and block: ``stratum`` ``"all"`` (overall
        coverage) or ``"Q4"`` (test frames above the calibration frames' 75th percentile of
        displacement), ``block`` the rows per block (used where a half is resampled by blocks;
        ``cal_scheme``/``test_scheme`` say which halves resampled whole videos instead),
        ``estimate`` (the same at every block), ``lo``/``hi`` (95%) and ``se``. Cells without
        calibration or test rows are left out.
    """
    from egocp.study.uncertainty import RESAMPLES, block_rows, recalibrated_cell

    keep = anchors if predictors is None else anchors[anchors["predictor"].isin(list(predictors))]
    out = []
    for (pid, name, k), cell in keep.groupby(["participant", "predictor", "k"], sort=False):
        cell = cell.sort_values("order", kind="stable") if "order" in cell else cell
        is_cal = (cell["role"] == "calibration").to_numpy()
        is_test = (cell["role"] == "test").to_numpy()
        if unusable(int(is_cal.sum()), int(is_test.sum())):
            continue
        s, disp = cell["score_geodesic"].to_numpy(float), cell["displacement"].to_numpy(float)
        video, anchor = cell["video"].to_numpy(), cell["anchor"].to_numpy()
        for frames in block_frames:
            rows = block_rows(anchor, video, int(frames))
            res = recalibrated_cell(s[is_cal], s[is_test], alpha, cal_difficulty=disp[is_cal],
                                    test_difficulty=disp[is_test], cal_videos=video[is_cal],
                                    test_videos=video[is_test], block=rows,
                                    n_resamples=RESAMPLES if n_resamples is None else n_resamples)
            for stratum, stat in (("all", res.overall), ("Q4", res.strata[-1])):
                out.append({"participant": pid, "predictor": name, "k": int(k), "stratum": stratum,
                            "block_frames": int(frames), "block": rows, "cal_scheme": res.cal.scheme,
                            "test_scheme": res.test.scheme, "n": stat.n, "estimate": stat.estimate,
                            "lo": stat.lo, "hi": stat.hi, "se": stat.se})
    return pd.DataFrame(out, columns=SENSITIVITY_COLUMNS)
