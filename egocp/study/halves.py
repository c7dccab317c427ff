"""Every adaptive method against the oracle calibration, on the same second halves.

The ``oracle-calibration`` reference (:class:`egocp.study.methods.OracleCalibrationCP`)
calibrates one threshold per test participant on the first half of its own frames, so its
regions exist only for the (guarded) second halves. This module restricts every method's
stored regions to exactly those frames and compares them there, with block-bootstrap
intervals and the paired difference against the reference from the same resamples: a
group-by over ``results/regions.parquet``, nothing recomputed.

Where standard CP from another participant under-covers a test participant and the oracle
calibration covers it, the gap is the shift between participants, not the threshold rule.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["REFERENCE", "HALVES_COLUMNS", "SHIFT_COLUMNS", "second_half_table", "shift_table"]

#: The method the others are compared with.
REFERENCE = "oracle-calibration"

#: Columns of :func:`second_half_table`.
HALVES_COLUMNS = ("split", "predictor", "k", "score", "method", "n_test", "coverage", "coverage_lo", "coverage_hi",
                  "q4c_displacement", "q4c_displacement_lo", "q4c_displacement_hi", "radius_median",
                  "vs_reference_coverage", "vs_reference_coverage_lo", "vs_reference_coverage_hi",
                  "vs_reference_q4c_displacement", "vs_reference_q4c_displacement_lo",
                  "vs_reference_q4c_displacement_hi", "block_frames")

_CELL = ["split", "predictor", "k", "score"]


def _frame_keys(videos: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """One int64 per (video, anchor) of one cell's rows."""
    codes = pd.factorize(videos)[0].astype(np.int64)
    return codes * (int(anchors.max()) + 1 if len(anchors) else 1) + anchors.astype(np.int64)


def second_half_table(regions: pd.DataFrame) -> pd.DataFrame:
    """Coverage of every method on the frames the oracle calibration covers, per cell.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (:func:`egocp.study.tables.adaptive.adaptive_study`), with the
        ``oracle-calibration`` method's test rows; cells without them are left out.

    Returns
    -------
    pandas.DataFrame
        One row per (split, predictor, k, score, method), columns :data:`HALVES_COLUMNS`:
        ``n_test`` second-half frames where both the method and the reference have a region
        (Stage 1: its strided subset of them); ``coverage`` and ``q4c_displacement``
        (frames above the 75th percentile of the split's calibration frames' displacement)
        with their 95% block-bootstrap intervals; ``radius_median`` (score units);
        ``vs_reference_<stat>`` the method minus the reference on the same frames with the
        paired interval (the same resamples). The reference's own row has differences 0.
    """
    from egocp.study.uncertainty import CellResamples

    test = regions[regions["role"] == "test"]
    cal = regions[(regions["role"] == "calibration") & (regions["method"] == "std-cp")]
    cal_displacement = {c: g["displacement"].to_numpy(float) for c, g in cal.groupby(_CELL, sort=False)}
    out = []
    for cell, rows in test.groupby(_CELL, sort=False):
        method = rows["method"].to_numpy()
        if not (method == REFERENCE).any():
            continue
        video, anchor = rows["video"].to_numpy(), rows["anchor"].to_numpy(np.int64)
        keys = _frame_keys(video, anchor)
        covered_all = rows["covered"].to_numpy(bool)
        disp, radius = rows["displacement"].to_numpy(float), rows["radius"].to_numpy(float)
        is_ref = method == REFERENCE
        order = np.argsort(keys[is_ref], kind="stable")
        ref_keys, ref_covered = keys[is_ref][order], covered_all[is_ref][order]
        cal_disp = cal_displacement.get(cell)
        edges = {} if cal_disp is None or not len(cal_disp) else {"displacement": float(np.quantile(cal_disp, 0.75))}
        shared = {}
        for name, pos in rows.groupby("method", sort=False).indices.items():
            pos = pos[np.isin(keys[pos], ref_keys)]
            if not len(pos):
                continue
            key = keys[pos].tobytes()
            if key not in shared:
                shared[key] = CellResamples(anchor[pos], video[pos], {"displacement": disp[pos]}, edges)
            res = shared[key]
            covered = covered_all[pos]
            reference = ref_covered[np.searchsorted(ref_keys, keys[pos])]
            ci = res.intervals(covered)
            diff = res.differences(covered, reference)
            out.append({**dict(zip(_CELL, cell)), "method": name, "n_test": len(pos),
                        "coverage": float(covered.mean()), "coverage_lo": ci["coverage_lo"],
                        "coverage_hi": ci["coverage_hi"],
                        **{f"q4c_displacement{e}": ci.get(f"q4c_displacement{e}", float("nan"))
                           for e in ("", "_lo", "_hi")},
                        "radius_median": float(np.median(radius[pos])),
                        **{f"vs_reference_{stat}{e}": diff.get(f"{stat}{e}", float("nan"))
                           for stat in ("coverage", "q4c_displacement") for e in ("", "_lo", "_hi")},
                        "block_frames": res.block_frames})
    return pd.DataFrame(out, columns=list(HALVES_COLUMNS))


#: Columns of :func:`shift_table`.
SHIFT_COLUMNS = ("split", "predictor", "k", "score", "role", "participant", "n", "threshold", "displacement_median",
                 "std_coverage", "std_coverage_lo", "std_coverage_hi", "oracle_coverage", "oracle_coverage_lo",
                 "oracle_coverage_hi", "block_frames")


def shift_table(regions: pd.DataFrame, alpha: float = 0.1) -> pd.DataFrame:
    """Why one threshold from another participant over- or under-covers: each participant's
    own threshold beside the calibration participant's, per cell.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (:func:`egocp.study.tables.adaptive.adaptive_study`) with standard CP
        (``std-cp``) rows; the ``oracle-calibration`` rows where present.
    alpha : float
        The miscoverage of the thresholds.

    Returns
    -------
    pandas.DataFrame
        One row per (split, predictor, k, score, participant), columns :data:`SHIFT_COLUMNS`:
        ``role`` (``"calibration"`` or ``"test"``), ``n`` rows, ``threshold`` the split-conformal
        threshold of the participant's own scores at ``alpha`` (score units; for the
        calibration participant, standard CP's), ``displacement_median`` the median camera
        step ``||c_i - c_{i-1}||`` (scene units), and for test participants standard CP's
        coverage of them (calibrated on the split's calibration participant) and the oracle
        calibration's coverage of their second half, each with its 95% block-bootstrap
        interval (blocks of ``block_frames`` video frames).
    """
    from egocp.conformal import conformal_quantile
    from egocp.conformal.intervals import coverage_interval
    from egocp.study.uncertainty import BLOCK_FRAMES, block_rows

    std = regions[regions["method"] == "std-cp"]
    oracle = regions[(regions["method"] == REFERENCE) & (regions["role"] == "test")]
    oracle_by = {c: g for c, g in oracle.groupby([*_CELL, "participant"], sort=False)}

    def interval(rows):
        if rows is None or rows.empty:
            return (float("nan"),) * 3
        block = block_rows(rows["anchor"].to_numpy(), rows["video"].to_numpy())
        ci = coverage_interval(rows["covered"].to_numpy(bool), block=block, groups=rows["video"].to_numpy())
        return ci.estimate, ci.lo, ci.hi

    out = []
    for (*cell, role, pid), rows in std.groupby([*_CELL, "role", "participant"], sort=False):
        scores = rows["score_value"].to_numpy(float)
        test = role == "test"
        std_cov = interval(rows) if test else (float("nan"),) * 3
        orc_cov = interval(oracle_by.get((*cell, pid))) if test else (float("nan"),) * 3
        out.append({**dict(zip(_CELL, cell)), "role": role, "participant": pid, "n": len(rows),
                    "threshold": float(conformal_quantile(scores, alpha)),
                    "displacement_median": float(np.median(rows["displacement"].to_numpy(float))),
                    "std_coverage": std_cov[0], "std_coverage_lo": std_cov[1], "std_coverage_hi": std_cov[2],
                    "oracle_coverage": orc_cov[0], "oracle_coverage_lo": orc_cov[1],
                    "oracle_coverage_hi": orc_cov[2], "block_frames": BLOCK_FRAMES})
    return pd.DataFrame(out, columns=list(SHIFT_COLUMNS))
