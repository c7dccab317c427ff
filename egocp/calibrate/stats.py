"""Error statistics of the pairs, as ``evo_ape`` prints them: RMSE, mean, median, std, min, max.

``egocp calibrate`` prints this table on every run (and writes it to ``--json`` under
``"error_statistics"``): the camera-centre error (the ground truth's units) and the rotation
error (degrees) of every pair, calibration and test together, before the alignment and,
where one was fitted (on the calibration pairs only), after it.

=========  ===============================================================================
statistic  definition over the N errors ``e_i`` (as evo's ``APE.get_all_statistics``)
=========  ===============================================================================
rmse       ``sqrt(mean(e_i^2))`` (evo's APE RMSE for the centre error after ``-as``)
mean       ``mean(e_i)``
median     ``median(e_i)``
std        ``std(e_i)``, the population standard deviation (``ddof = 0``, as numpy and evo)
min, max   smallest and largest ``e_i``
=========  ===============================================================================

numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STATISTICS", "statistics", "pair_error_statistics", "statistics_table"]

#: The statistics, in the order of the printed table and of each JSON object.
STATISTICS = ("rmse", "mean", "median", "std", "min", "max")


def statistics(errors) -> dict:
    """The :data:`STATISTICS` of a set of non-negative errors.

    Parameters
    ----------
    errors : array_like, shape (N,)
        Errors (N >= 1), in any one unit.

    Returns
    -------
    dict
        ``{"rmse": ..., "mean": ..., "median": ..., "std": ..., "min": ..., "max": ...}``
        as Python floats.

    Examples
    --------
    >>> statistics([3.0, 4.0])["rmse"] == (12.5) ** 0.5, statistics([3.0, 4.0])["std"]
    (True, 0.5)
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    if e.size == 0:
        raise ValueError("errors: need at least one error to summarise")
    return {"rmse": float(np.sqrt(np.mean(e * e))), "mean": float(np.mean(e)), "median": float(np.median(e)),
            "std": float(np.std(e)), "min": float(np.min(e)), "max": float(np.max(e))}


def pair_error_statistics(unaligned: tuple, aligned: tuple | None, alignment: str, unit: str) -> dict:
    """The JSON summary's ``"error_statistics"`` object.

    Parameters
    ----------
    unaligned : (centre_error, rotation_error_deg)
        Per-pair errors before the alignment, arrays of shape (N,).
    aligned : (centre_error, rotation_error_deg) or None
        The same pairs after the alignment; None where ``alignment`` is ``"none"``.
    alignment : str
        The alignment method (``none``, ``origin``, ``se3``, ``sim3``).
    unit : str
        The centre error's unit (``metres``, ``scene units``, ``file units``).

    Returns
    -------
    dict
        ``{"pairs": "all", "n": N, "alignment": ..., "centre_error": {"unit": unit,
        "unaligned": {...}, "aligned": {...}}, "rotation_error_deg": {"unaligned": {...},
        "aligned": {...}}}``; the ``aligned`` entries only where an alignment ran.
    """
    centre, rotation = {"unit": unit, "unaligned": statistics(unaligned[0])}, {"unaligned": statistics(unaligned[1])}
    if aligned is not None:
        centre["aligned"], rotation["aligned"] = statistics(aligned[0]), statistics(aligned[1])
    return {"pairs": "all (calibration and test)", "n": int(len(unaligned[0])), "alignment": alignment,
            "centre_error": centre, "rotation_error_deg": rotation}


def statistics_table(stats: dict) -> list[str]:
    """The printed lines of an ``"error_statistics"`` object: a header and one row per error and alignment.

    Examples
    --------
    >>> s = pair_error_statistics(([0.1, 0.2], [1.0, 3.0]), None, "none", "metres")
    >>> print("\\n".join(statistics_table(s)))
    error statistics of all 2 pairs       rmse      mean    median       std       min       max
    centre error (metres), unaligned    0.1581      0.15      0.15      0.05       0.1       0.2
    rotation error (deg), unaligned      2.236         2         2         1         1         3
    """
    rows = []
    aligned = f"{stats['alignment']}-aligned"
    for label, entry in ((f"centre error ({stats['centre_error']['unit']})", stats["centre_error"]),
                         ("rotation error (deg)", stats["rotation_error_deg"])):
        for key, name in (("unaligned", "unaligned"), ("aligned", aligned)):
            if key in entry:
                rows.append((f"{label}, {name}", [entry[key][k] for k in STATISTICS]))
    width = max(len(r[0]) for r in rows + [(f"error statistics of all {stats['n']} pairs", [])])
    lines = [f"{'error statistics of all ' + str(stats['n']) + ' pairs':<{width}}"
             + "".join(f"{k:>10}" for k in STATISTICS)]
    lines += [f"{label:<{width}}" + "".join(f"{v:>10.4g}" for v in values) for label, values in rows]
    return lines
