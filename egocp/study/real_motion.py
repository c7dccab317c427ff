"""The real-motion arm: adaptive CP on real camera trajectories, reported by coverage.

For every sequence of a real-data folder (:func:`egocp.study.real_motion_inputs.find_sequences`)
and every task (:mod:`egocp.study.real_motion_tasks`: const-vel forecasting at each horizon,
and tracking where the sequence has an estimate), every method of :data:`METHODS` is fitted on
the fit part, calibrated on the calibration part and tested on the test part:

==========================  =====================================================================
method                      region
==========================  =====================================================================
``std-cp``                  one threshold (split CP)
``speed``                   ``q * sigma``, sigma affine in the causal angular speed
                            (:class:`egocp.difficulty.adaptive.AffineSpeedSigma`, fitted on the fit part)
``model``                   ``q * sigma``, sigma a ridge model of the log score on causal kinematics
                            (:class:`~egocp.difficulty.adaptive.KinematicModelSigma`, the fit part;
                            needs scikit-learn, else a note row)
``mondrian``                one threshold per calibration-edged quartile of the causal speed
                            (:class:`~egocp.difficulty.adaptive.MondrianBins` edged on the
                            calibration part; the bins fixed in every bootstrap replicate)
``mondrian-displacement``   one threshold per calibration-edged quartile of the displacement known
                            before the outcome (refitted with the edges in every replicate)
==========================  =====================================================================

Each method's coverage, overall and per calibration-edged displacement quartile (the study's
stratifier: :func:`egocp.conformal.strata.calibration_edges` of the calibration part's
displacement, a value on an edge in the lower quartile, as
:func:`egocp.study.quartiles.quartile_bins` with calibration edges), comes with the interval of
:func:`egocp.conformal.resampled.recalibrated_coverage_interval` (calibration and test
resampled together, the threshold recomputed, the block chosen on the calibration part; every
method of a cell on the same seed) and with the mean radius of the test regions in degrees and
metres (:func:`egocp.geometry.scores.radius_to_extent`: the largest pure rotation and pure centre
error the geodesic radius admits). A method whose part is too short (fewer calibration rows than
a finite threshold needs, per bin for a Mondrian method; fewer fit rows than its model needs)
gives rows with NaN numbers and a ``note``: no cell is dropped.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METHODS", "METHOD_LABELS", "COLUMNS", "QUARTILES", "N_STRATA", "RESAMPLES", "CSV", "method_needs", "evaluate_task",
           "real_motion_rows", "real_motion_table"]

#: The methods, in table order.
#: ``calibrate-*`` are ``egocp calibrate --adaptive``'s methods (:mod:`egocp.difficulty.adaptive`), named apart
#: from the study's registered ``speed`` and ``mondrian``, which are other methods.
METHODS = ("std-cp", "calibrate-speed", "calibrate-model", "calibrate-mondrian", "mondrian-displacement")
#: How tables and pages name the methods.
METHOD_LABELS = {"std-cp": "standard CP", "calibrate-speed": "speed sigma", "calibrate-model": "kinematic-model sigma",
                 "calibrate-mondrian": "Mondrian (speed)", "mondrian-displacement": "Mondrian (displacement)"}
#: Columns of :func:`real_motion_table` (``results/real_motion_coverage.csv``).
COLUMNS = ["sequence", "task", "k", "method", "quartile", "coverage", "lo", "hi", "radius_deg", "radius_m", "block",
           "capped", "n_cal", "n_test", "note"]
#: The ``quartile`` labels: displacement quartiles (lowest first), then every test row.
QUARTILES = ("1", "2", "3", "4", "all")
#: Displacement strata (quartiles).
N_STRATA = 4
#: Bootstrap resamples of each interval (the default profile's).
RESAMPLES = 1000
#: File name under a run's ``results/``.
CSV = "real_motion_coverage.csv"


def method_needs(method: str, alpha: float) -> dict:
    """The fewest rows a method needs: ``{"cal": n, "fit": n}``.

    A finite split-CP threshold needs :func:`egocp.conformal.split.min_calibration_size`
    calibration rows (9 at ``alpha = 0.1``), a Mondrian method as many in each of its
    :data:`N_STRATA` bins; ``calibrate-speed`` and ``calibrate-model`` fit on the fit part
    (``AffineSpeedSigma.min_fit``, ``KinematicModelSigma.min_fit``).
    """
    from egocp.conformal.split import min_calibration_size
    from egocp.difficulty.adaptive import AffineSpeedSigma, KinematicModelSigma

    per = min_calibration_size(alpha)
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    cal = per * N_STRATA if "mondrian" in method else per
    fit = {"calibrate-speed": AffineSpeedSigma.min_fit, "calibrate-model": KinematicModelSigma.min_fit}.get(method, 0)
    return {"cal": cal, "fit": fit}


def _strata(d: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """1 + the edges below each value (0 where NaN): the stratum under calibration edges."""
    s = 1 + (d[:, None] > edges[None, :]).sum(axis=1)
    s[~np.isfinite(d)] = 0
    return s


def _extent(radius: np.ndarray) -> tuple[float, float]:
    from egocp.geometry.scores import radius_to_extent

    if radius.size == 0:
        return math.nan, math.nan
    deg, metres = radius_to_extent(radius, "geodesic", 1.0, 1.0)
    return float(np.mean(deg)), float(np.mean(metres))


def _base(task, method: str) -> dict:
    return {"sequence": task.sequence, "task": task.task, "k": int(task.k), "method": method}


def _note_rows(task, method: str, note: str, n_cal: int, n_test: int) -> list[dict]:
    nan = math.nan
    return [{**_base(task, method), "quartile": q, "coverage": nan, "lo": nan, "hi": nan, "radius_deg": nan,
             "radius_m": nan, "block": None, "capped": None, "n_cal": int(n_cal) if q == "all" else None,
             "n_test": int(n_test) if q == "all" else None, "note": note} for q in QUARTILES]


def _prepare(task, method: str, alpha: float):
    """``(interval keyword arguments, test radii)`` of one method, or a note (str) why it cannot run."""
    from egocp.conformal.split import SplitCP
    from egocp.difficulty.adaptive import AffineSpeedSigma, KinematicModelSigma, MondrianBins

    s, fit, cal, test = task.scores, task.fit, task.cal, task.test
    need = method_needs(method, alpha)
    if len(cal) < need["cal"]:
        per = f" ({need['cal'] // N_STRATA} per quartile bin)" if "mondrian" in method else ""
        return f"calibration part has {len(cal)} rows; {method} needs at least {need['cal']}{per}"
    if len(fit) < need["fit"]:
        return f"fit part has {len(fit)} rows; {method} needs at least {need['fit']} to fit its sigma"
    if len(test) == 0:
        return "test part has no rows"
    kw = {}
    cp = SplitCP(alpha)
    try:
        if method == "std-cp":
            radius = np.full(len(test), float(cp.calibrate(s[cal]).q_hat_))
        elif method in ("calibrate-speed", "calibrate-model"):
            if method == "calibrate-model":
                try:
                    import sklearn  # noqa: F401
                except ImportError:
                    return "scikit-learn is not installed (pip install 'egocp[learn]'): no model sigma"
                obj, x = KinematicModelSigma(), task.features
            else:
                obj, x = AffineSpeedSigma(), task.speed
            obj.fit(x[fit], s[fit])
            kw = {"cal_sigma": obj.sigma(x[cal]), "test_sigma": obj.sigma(x[test])}
            radius = cp.calibrate(s[cal], sigma=kw["cal_sigma"]).threshold(sigma=kw["test_sigma"])
        elif method == "calibrate-mondrian":
            bins = MondrianBins(n_bins=N_STRATA).fit(task.speed[cal])
            kw = {"cal_bins": bins.bins(task.speed[cal]), "test_bins": bins.bins(task.speed[test])}
            radius = cp.calibrate(s[cal], bins=kw["cal_bins"]).threshold(bins=kw["test_bins"])
        else:                                                     # mondrian-displacement
            kw = {"mondrian_strata": True}
            d = task.displacement
            from egocp.conformal.strata import calibration_edges

            edges = calibration_edges(d[cal], N_STRATA)
            cal_b, test_b = _strata(d[cal], edges), _strata(d[test], edges)
            cp.calibrate(s[cal], bins=cal_b)
            radius = np.full(len(test), np.inf)
            seen = np.isin(test_b, list(cp.q_by_bin_))
            radius[seen] = cp.threshold(bins=test_b[seen])
    except ValueError as exc:
        return f"{method} cannot be fitted: {exc}"
    return kw, np.asarray(radius, dtype=float)


def evaluate_task(task, alpha: float = 0.1, n_resamples: int = RESAMPLES, seed: int = 0, methods=METHODS,
                  level: float = 0.95) -> list[dict]:
    """The rows of :data:`COLUMNS` of every method on one task.

    Parameters
    ----------
    task : egocp.study.real_motion_tasks.MotionTask
    alpha : float
        Miscoverage level.
    n_resamples, seed, level
        The calibration-and-test bootstrap (:func:`~egocp.conformal.resampled.recalibrated_coverage_interval`);
        every method on the same seed.
    methods : sequence of str
        Of :data:`METHODS`.

    Returns
    -------
    list of dict
        Five rows per method (quartiles ``"1"``..``"4"`` of the calibration-edged displacement,
        then ``"all"``); ``n_cal`` and ``n_test`` count the rows of the part in that quartile.
    """
    from egocp.conformal.resampled import recalibrated_coverage_interval
    from egocp.conformal.strata import calibration_edges

    s, d, cal, test = task.scores, task.displacement, task.cal, task.test
    rows: list[dict] = []
    edges = None
    if len(cal) and np.isfinite(d[cal]).any():
        edges = calibration_edges(d[cal], N_STRATA)
    for method in methods:
        prepared = _prepare(task, method, alpha) if edges is not None else \
            "calibration part has no row with a displacement"
        if isinstance(prepared, str):
            rows += _note_rows(task, method, prepared, len(cal), len(test))
            continue
        kw, radius = prepared
        res = recalibrated_coverage_interval(s[cal], s[test], alpha, cal_difficulty=d[cal], test_difficulty=d[test],
                                             n_strata=N_STRATA, n_resamples=n_resamples, level=level, seed=seed, **kw)
        choice = res.block_choice
        block = None if choice is None else int(choice.length)
        capped = None if choice is None else bool(choice.capped)
        cal_q, test_q = _strata(d[cal], edges), _strata(d[test], edges)
        finite = np.isfinite(radius)
        note_all = "" if finite.all() else f"{int((~finite).sum())} test rows with an unbounded region (inf radius)"
        for q, stat in zip(QUARTILES, list(res.strata) + [res.overall]):
            member = np.ones(len(test), dtype=bool) if q == "all" else test_q == int(q)
            deg, metres = _extent(radius[member])
            rows.append({**_base(task, method), "quartile": q, "coverage": stat.estimate, "lo": stat.lo,
                         "hi": stat.hi, "radius_deg": deg, "radius_m": metres, "block": block, "capped": capped,
                         "n_cal": int(len(cal) if q == "all" else (cal_q == int(q)).sum()),
                         "n_test": int(member.sum()),
                         "note": note_all if q == "all" else ("" if member.any() else "no test row in this quartile")})
    return rows


def real_motion_rows(folder, horizons=(10, 20, 30), alpha: float = 0.1, n_resamples: int = RESAMPLES,
                     seed: int = 0, methods=METHODS, log=None) -> tuple[list[dict], dict]:
    """Every sequence of a real-data folder, every task, every method: :func:`evaluate_task` rows.

    Parameters
    ----------
    folder : str or Path
        A real-data folder (:func:`egocp.study.real_motion_inputs.find_sequences`).
    horizons : sequence of int
        Const-vel horizons in frames at each sequence's forecasting rate.
    alpha, n_resamples, seed, methods
        As :func:`evaluate_task`.
    log : callable, optional
        Progress lines.

    Returns
    -------
    rows : list of dict
    sequences : dict
        Per sequence: ``label``, ``kind``, ``forecast_fps``, the files, and each task's facts
        (parts' sizes, boundaries, the tracking alignment).

    Raises
    ------
    ValueError
        Naming the file where the folder, its manifest or a file is bad.
    """
    from egocp.study.real_motion_inputs import find_sequences, load_sequence
    from egocp.study.real_motion_tasks import forecast_task, tracking_task

    say = log or (lambda msg: None)
    rows, facts = [], {}
    for seq in find_sequences(folder):
        gt, est = load_sequence(seq)
        tasks = []
        info = {"label": seq.label, "kind": seq.kind, "forecast_fps": seq.forecast_fps,
                "groundtruth": seq.groundtruth.name, "estimate": None if seq.estimate is None else seq.estimate.name,
                "tasks": {}}
        for k in horizons:
            tasks.append(forecast_task(seq.name, gt, int(k), seq.forecast_fps, untimed=seq.fps is not None))
        if est is not None:
            try:
                tasks.append(tracking_task(seq.name, gt, est))
            except ValueError as exc:
                info["tasks"]["tracking"] = {"note": str(exc)}
                rows += [{**r, "task": "tracking", "k": 0} for m in methods
                         for r in _note_rows(_Stub(seq.name), m, str(exc), 0, 0)]
        for task in tasks:
            rows += evaluate_task(task, alpha, n_resamples, seed, methods)
            key = "tracking" if task.task == "tracking" else f"forecast k={task.k}"
            info["tasks"][key] = {**task.info, "fit": int(len(task.fit)), "cal": int(len(task.cal)),
                                  "test": int(len(task.test))}
        facts[seq.name] = info
        say(f"  real motion {seq.name}: {len(tasks)} task(s)")
    return rows, facts


class _Stub:
    """The identity of a task that could not be built (its rows carry a note)."""

    def __init__(self, sequence: str):
        self.sequence, self.task, self.k = sequence, "tracking", 0


def real_motion_table(rows: list[dict]):
    """:data:`COLUMNS` as a pandas DataFrame (``quartile`` a string, ``note`` '' where none)."""
    import pandas as pd

    table = pd.DataFrame(rows, columns=COLUMNS)
    table["quartile"] = table["quartile"].astype(str)
    table["note"] = table["note"].fillna("").astype(str)
    for col in ("block", "n_cal", "n_test"):
        table[col] = table[col].astype("Int64")
    table["capped"] = table["capped"].astype("boolean")
    return table
