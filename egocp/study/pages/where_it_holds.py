"""Where each of the study's findings holds: on the synthetic world, on real head motion, and
which method to pick for forecasting and for tracking, in sentences regenerated from the tables.

One sentence per finding, each stating the synthetic world's counts and magnitudes and then
the real-motion arm's, head-worn sequences apart from hand-held ones and from the non-head
control (KITTI 00), every count with the three outcomes of :mod:`egocp.study.findings` (holds,
equivalent within the margin, cannot tell; Holm over each family):

- ``gap``: Table 1, one threshold under-covers the fastest calibration-edged displacement
  quartile (coverage below ``1 - alpha - margin``): ``results/gap.csv`` within participants;
  standard CP's quartile 4 of ``results/real_motion_coverage.csv`` per real cell;
- ``geo``: Table 2, the geodesic score's top quartile moves more than the raw-vector and the
  chordal score's (``results/geo_vs_euclidean.csv``); the real-motion arm scores with the
  geodesic score only, so the sentence says it is not tested there;
- ``adaptive``: Table 3, the Bridge raises standard CP's fastest quartile
  (``results/adaptive_effect.csv``); the Bridge needs images, which real trajectories lack;
- ``methods``: the recommended causal sigma and the displacement-Mondrian against standard
  CP (``results/adaptive_headline.csv``; every real-motion method): the cells that meet
  :func:`meets_aim`, the cells whose fastest quartile lies below the margin, the lowest
  quartile and the radius relative to standard CP's;
- ``pick``: "for forecasting pick X, for tracking pick Y" by :func:`pick_method`.

A table that is absent (``None`` or empty) gives a sentence that says so, never an error:
without real trajectories the real part says the real-motion arm did not run.
:func:`where_it_holds` takes the tables; :func:`where_it_holds_from` reads a ``results/``
folder. Coverages are fractions in [0, 1]; radii are compared as ratios to standard CP's in
the same cell (score units on the synthetic world, degrees on real motion).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from egocp.study.pages.real_motion import AIM_OVERALL, AIM_QUARTILE

__all__ = ["AIM_OVERALL", "AIM_QUARTILE", "MOTION_GROUPS", "CONTROL_KINDS", "WHERE_MACROS", "meets_aim", "Pick",
           "pick_method", "where_it_holds", "where_it_holds_from"]

#: How the sentences name each kind of real motion, in the order they are stated.
MOTION_GROUPS = {"head": "real head motion", "handheld": "hand-held cameras", "car": "the non-head control"}
#: Kinds of motion that are controls, never the motion a recommendation is for.
CONTROL_KINDS = ("car",)

#: The paper's macro of each sentence of :func:`where_it_holds`, by its key (``paper/main.tex``'s
#: "Where each finding holds" section; the site lists them in this order).
WHERE_MACROS = {"gap": "EgoHoldsGap", "geo": "EgoHoldsGeo", "adaptive": "EgoHoldsAdaptive",
                "methods": "EgoHoldsMethods", "pick": "EgoPick"}

_STD = "std-cp"


def meets_aim(overall: float, quartiles, radius: float, std_radius: float) -> bool:
    """The study's aim for one method in one cell (point estimates).

    Parameters
    ----------
    overall : float
        Overall test coverage; must lie in :data:`AIM_OVERALL`.
    quartiles : array_like of float, shape (4,)
        Coverage per calibration-edged displacement quartile; each at least
        :data:`AIM_QUARTILE` (a NaN fails).
    radius, std_radius : float
        The method's mean region radius and standard CP's in the same cell (same units); the
        first no larger than the second.
    """
    q = np.asarray(quartiles, dtype=float)
    return bool(math.isfinite(overall) and AIM_OVERALL[0] <= overall <= AIM_OVERALL[1] and q.size
                and np.isfinite(q).all() and (q >= AIM_QUARTILE).all() and radius <= std_radius + 1e-12)


def _label(method: str) -> str:
    from egocp.study.real_motion import METHOD_LABELS

    return METHOD_LABELS.get(method, method)


def _span(values, digits: int = 3) -> str:
    v = pd.Series(values, dtype=float).dropna()
    if v.empty:
        return "n/a"
    lo, hi = v.min(), v.max()
    return f"{lo:.{digits}f}" if np.isclose(lo, hi) else f"{lo:.{digits}f}-{hi:.{digits}f}"


def _q4_verdicts(estimate, lo, hi, alpha: float):
    """Three-outcome counts of "coverage below ``1 - alpha - margin``", one Holm family over
    the cells (standard errors from the 95% intervals: :func:`egocp.study.findings.interval_se`)."""
    from egocp.conformal.verdicts import count_verdicts, family_verdicts
    from egocp.study.findings import LEVEL, MARGIN, interval_se

    v = family_verdicts(np.asarray(estimate, dtype=float), interval_se(lo, hi), null=1 - alpha - MARGIN,
                        alternative="less", reference=1 - alpha, margin=MARGIN, level=LEVEL)
    return count_verdicts(v.outcomes)


def _q4_counts(estimate, lo, hi, alpha: float, unit: str) -> str:
    """:func:`_q4_verdicts` as ``"holds in 0 of 2 cells (equivalent in 0, cannot tell in 2)"``."""
    c = _q4_verdicts(estimate, lo, hi, alpha)
    return f"holds in {c.holds} of {c.total} {unit} (equivalent in {c.equivalent}, cannot tell in {c.cannot_tell})"


def _compare(cells: pd.DataFrame, name, alpha: float, n: int) -> str:
    """Per method of ``cells`` (one row per cell and method: ``meets_aim, q4, q4_lo, q4_hi,
    worst, radius_ratio``): the aim counts, the fastest quartile's verdict counts, the lowest
    quartile and the radius ratio, each a list over the methods."""
    from egocp.study.findings import MARGIN

    aim, below, worst, radius = [], [], [], []
    for method, g in cells.groupby("method", sort=False):
        label = name(method, g)
        aim.append(f"{label} {int(g['meets_aim'].sum())}")
        q4 = g[np.isfinite(g["q4"])]
        c = _q4_verdicts(q4["q4"], q4["q4_lo"], q4["q4_hi"], alpha)
        below.append(f"{label} {c.holds}/{c.equivalent}/{c.cannot_tell}")
        worst.append(f"{label} {_span(g['worst'])}")
        if method != _STD:
            radius.append(f"{label} {_span(g['radius_ratio'], 2)}")
    return (f"cells meeting the aim (of {n}): {', '.join(aim)}; the fastest quartile below {1 - alpha - MARGIN:g} "
            f"(holds/equivalent/cannot tell, Holm per method): {', '.join(below)}; the lowest quartile: "
            f"{', '.join(worst)}; the mean radius over standard CP's: {', '.join(radius) or 'n/a'}")


# ----------------------------------------------------------------------------- real motion


def _real_facts(real: pd.DataFrame | None, kinds: dict | None) -> pd.DataFrame:
    """:func:`egocp.study.pages.real_motion.real_motion_facts` as a frame, with ``std_radius``."""
    if real is None or real.empty:
        return pd.DataFrame()
    from egocp.study.pages.real_motion import real_motion_facts

    facts = pd.DataFrame(real_motion_facts(real, kinds))
    std = facts[facts["method"] == _STD].set_index(["sequence", "task", "k"])["radius_deg"]
    facts["std_radius"] = std.reindex(pd.MultiIndex.from_frame(facts[["sequence", "task", "k"]])).to_numpy()
    facts["radius_ratio"] = facts["radius_deg"] / facts["std_radius"]
    return facts


def _groups(facts: pd.DataFrame):
    """``(kind, name, rows)`` per kind of motion, :data:`MOTION_GROUPS` first, in their order."""
    kinds = list(dict.fromkeys(facts["kind"]))
    order = [k for k in MOTION_GROUPS if k in kinds and k not in CONTROL_KINDS]
    order += [k for k in kinds if k not in MOTION_GROUPS]
    order += [k for k in MOTION_GROUPS if k in kinds and k in CONTROL_KINDS]
    for kind in order:
        yield kind, MOTION_GROUPS.get(kind, f"{kind} sequences"), facts[facts["kind"] == kind]


def _where(rows: pd.DataFrame) -> str:
    cells = rows.drop_duplicates(["sequence", "task", "k"])
    return ", ".join(f"{seq}: " + ", ".join("tracking" if t == "tracking" else f"forecast k={k}"
                                             for t, k in zip(g["task"], g["k"]))
                     for seq, g in cells.groupby("sequence", sort=False))


def _no_real(why: str | None) -> str:
    return ("on real motion it is untested: the real-motion arm did not run"
            + (f" ({why})" if why else " (no real trajectories were found)"))


def _real_gap(facts: pd.DataFrame, alpha: float, why: str | None) -> str:
    if facts.empty:
        return _no_real(why)
    said = []
    for _, name, rows in _groups(facts):
        std = rows[(rows["method"] == _STD) & np.isfinite(rows["q4"])]
        if std.empty:
            continue
        worst = std.loc[std["worst"].idxmin()]
        said.append(f"on {name} ({_where(std)}) it {_q4_counts(std['q4'], std['q4_lo'], std['q4_hi'], alpha, 'cells')}, "
                    f"that quartile covered at {_span(std['q4'])} and standard CP's lowest quartile "
                    f"Q{worst['worst_quartile']} of {worst['sequence']} at {worst['worst']:.3f}")
    return "; ".join(said) if said else _no_real(why)


def _real_methods(facts: pd.DataFrame, alpha: float, why: str | None) -> str:
    if facts.empty:
        return _no_real(why)
    said = []
    for _, name, rows in _groups(facts):
        ran = rows[np.isfinite(rows["overall"])]
        n_cells = len(ran.drop_duplicates(["sequence", "task", "k"]))
        if n_cells:
            said.append(f"on {name} ({_where(ran)}) " + _compare(ran, lambda m, g: _label(m), alpha, n_cells))
    return "; ".join(said) if said else _no_real(why)


class Pick(NamedTuple):
    """What :func:`pick_method` chose for one task.

    Attributes
    ----------
    task : str
        ``"forecast"`` or ``"tracking"``.
    method : str or None
        The pick (None where the task has no cell).
    cells : int
        Cells the rule read.
    basis : str
        Which cells: ``"head-worn"``, or ``"non-control"`` where no head-worn sequence has
        the task.
    meets : int
        Of those cells, how many the pick meets the aim in.
    worst : float
        The pick's lowest quartile coverage over those cells.
    radius_ratio : float
        Its mean radius over standard CP's, averaged over the cells.
    radius_deg : float
        Its mean radius in degrees, averaged over the cells.
    """

    task: str
    method: str | None
    cells: int
    basis: str
    meets: int
    worst: float
    radius_ratio: float
    radius_deg: float


def pick_method(real: pd.DataFrame | None, task: str, kinds: dict | None = None) -> Pick:
    """The method to recommend for one task, by a rule stated before the table is read.

    **The rule.** Read the task's cells (sequence, k) of ``results/real_motion_coverage.csv``
    on head-worn sequences (kind ``head``); where no head-worn sequence has the task, on every
    sequence that is not a control (:data:`CONTROL_KINDS`: KITTI's car). Every method with
    rows there is a candidate (standard CP included). Candidates are ranked by

    1. the number of those cells where the method meets the aim (:func:`meets_aim`: overall
       coverage in :data:`AIM_OVERALL`, every calibration-edged displacement quartile at least
       :data:`AIM_QUARTILE`, mean radius in degrees no larger than standard CP's), most first;
    2. then its worst-quartile coverage, the lowest quartile coverage over those cells, highest
       first (a cell the method could not run in counts as the lowest possible);
    3. then its mean radius over standard CP's in the same cells, averaged, smallest first.

    The first is the pick; where it meets the aim in no cell, it is the method with the best
    worst quartile, and the sentence says that none meets the aim.

    Parameters
    ----------
    real : pandas.DataFrame or None
        ``results/real_motion_coverage.csv``.
    task : str
        ``"forecast"`` or ``"tracking"``.
    kinds : dict, optional
        Sequence -> kind of motion (``run.json``'s ``real_motion.sequences``); the project's
        known sequences' kinds by default.

    Returns
    -------
    Pick
        ``method`` None where the task has no cell (or no table).
    """
    facts = _real_facts(real, kinds)
    none = Pick(task, None, 0, "head-worn", 0, math.nan, math.nan, math.nan)
    if facts.empty:
        return none
    rows = facts[facts["task"] == task]
    basis = "head-worn"
    if not (rows["kind"] == "head").any():
        rows, basis = rows[~rows["kind"].isin(CONTROL_KINDS)], "non-control"
    else:
        rows = rows[rows["kind"] == "head"]
    cells = rows.drop_duplicates(["sequence", "k"])
    if cells.empty:
        return none._replace(basis=basis)
    ranked = []
    for method, g in rows.groupby("method", sort=False):
        worst = g["worst"].to_numpy(float)
        worst = -math.inf if (len(g) < len(cells) or not np.isfinite(worst).all()) else float(worst.min())
        ratio = float(np.nanmean(g["radius_ratio"])) if np.isfinite(g["radius_ratio"]).any() else math.inf
        deg = float(np.nanmean(g["radius_deg"])) if np.isfinite(g["radius_deg"]).any() else math.nan
        ranked.append((-int(g["meets_aim"].sum()), -worst, ratio, method, deg))
    ranked.sort(key=lambda r: r[:3])
    meets, worst, ratio, method, deg = ranked[0]
    return Pick(task, method, len(cells), basis, -meets, -worst, ratio, deg)


def _pick_sentence(pick: Pick, what: str) -> str:
    cells = f"{pick.cells} {pick.basis} {what} cells" if pick.cells != 1 else f"1 {pick.basis} {what} cell"
    if pick.method is None:
        return f"for {what} no method can be recommended: the real-motion table has no {pick.basis} {what} cell"
    worst = f"{pick.worst:.3f}" if math.isfinite(pick.worst) else "n/a"
    size = f"mean radius {pick.radius_ratio:.2f} times standard CP's ({pick.radius_deg:.2f} deg)"
    if pick.meets:
        return (f"for {what} pick {_label(pick.method)}: it meets the aim in {pick.meets} of the {cells}, worst "
                f"quartile {worst}, {size}")
    return (f"for {what} no method meets the aim in {'the' if pick.cells == 1 else 'any of the'} {cells}; the best worst quartile is "
            f"{_label(pick.method)}'s ({worst}), at {size}")


# ----------------------------------------------------------------------------- synthetic world


def _headline_cells(headline: pd.DataFrame) -> pd.DataFrame:
    """One row per (split, calibration, k, method) of the headline: its quartiles, overall,
    radius, standard CP's radius, the aim, the fastest quartile with its interval."""
    keys = ["split", "calibration", "k", "method"]
    rows = []
    for key, g in headline.groupby(keys, sort=False):
        q = g.assign(quartile=g["quartile"].astype(int)).set_index("quartile").sort_index()
        first = q.iloc[0]
        four = q.loc[4] if 4 in q.index else None
        rows.append({**dict(zip(keys, key)), "role": first["role"], "overall": float(first["overall"]),
                     "quartiles": q["coverage"].to_numpy(float), "worst": float(q["coverage"].min()),
                     "radius": float(first["overall_radius"]),
                     "q4": math.nan if four is None else float(four["coverage"]),
                     "q4_lo": math.nan if four is None else float(four["coverage_lo"]),
                     "q4_hi": math.nan if four is None else float(four["coverage_hi"])})
    cells = pd.DataFrame(rows)
    std = cells[cells["method"] == _STD].set_index(keys[:3])["radius"]
    cells["std_radius"] = std.reindex(pd.MultiIndex.from_frame(cells[keys[:3]])).to_numpy()
    cells["radius_ratio"] = cells["radius"] / cells["std_radius"]
    cells["meets_aim"] = [meets_aim(r.overall, r.quartiles, r.radius, r.std_radius) for r in cells.itertuples()]
    return cells


def _synthetic_methods(headline: pd.DataFrame | None, alpha: float) -> str:
    if headline is None or headline.empty:
        return "on the synthetic world it is untested: the run has no headline table"
    cells = _headline_cells(headline)
    n = len(cells.drop_duplicates(["split", "calibration", "k"]))

    per_cell = cells.assign(method=np.where(cells["method"] == _STD, _STD, cells["role"]))
    picked = cells[cells["role"] == "recommended causal sigma"]["method"].value_counts(sort=False)
    text = _compare(per_cell, lambda m, g: "standard CP" if m == _STD else m, alpha, n)
    where = ", ".join(dict.fromkeys(cells["calibration"]))
    return (f"on the synthetic world ({n} const-vel cells, {where}; the recommended causal sigma picked on the "
            f"calibration rows: {', '.join(f'{m} in {c}' for m, c in picked.items()) or 'none'}) {text}")


# ----------------------------------------------------------------------------- the sentences


def where_it_holds(gap=None, geo=None, effect=None, headline=None, real=None, kinds: dict | None = None,
                   alpha: float = 0.1, real_why: str | None = None) -> dict:
    """The write-up's sentences on where each finding holds, from the stored tables.

    Parameters
    ----------
    gap, geo, effect, headline, real : pandas.DataFrame or None
        ``results/gap.csv``, ``geo_vs_euclidean.csv``, ``adaptive_effect.csv``,
        ``adaptive_headline.csv`` and ``real_motion_coverage.csv``; None (or empty) where the
        run has none.
    kinds : dict, optional
        Sequence -> kind of motion (see :func:`pick_method`).
    alpha : float
        The target is ``1 - alpha``.
    real_why : str, optional
        Why the real-motion arm did not run (``run.json``'s ``real_motion.skipped``).

    Returns
    -------
    dict of str to str
        ``gap, geo, adaptive, methods, pick``: plain text (``±`` for the margin), one sentence
        each, ending with a full stop.
    """
    from egocp.study.findings import HALF_GAP_Q4, MARGIN, adaptive_verdicts, count_sentence, gap_verdicts, geo_verdicts

    facts = _real_facts(real, kinds)
    target = 1 - alpha
    if gap is not None and len(gap) and "q4c_displacement_se" in gap:
        v = gap_verdicts(gap, alpha)
        half = int((gap_verdicts(gap, alpha, line=HALF_GAP_Q4).verdict == "holds").sum())
        syn = (f"on the synthetic world it {count_sentence(v, unit='within-participant cells')}, that quartile "
               f"covered at {_span(v.estimate)} (at least half the paper's gap, below {HALF_GAP_Q4:g}, in {half})")
    else:
        syn = "on the synthetic world it is untested: the run has no Table 1 with standard errors"
    gap_text = (f"Table 1's coverage gap (one threshold covers the fastest calibration-edged displacement quartile "
                f"below {target - MARGIN:g}): {syn}; {_real_gap(facts, alpha, real_why)}.")

    said = []
    if geo is not None and len(geo) and "geodesic_displacement_ratio_se" in geo:
        for kind, name in (("vector", "raw-vector"), ("chordal", "chordal")):
            v = geo_verdicts(geo, against=(kind,))
            if len(v):
                said.append(f"against the {name} score it {count_sentence(v, unit='cross-participant cells')} "
                            f"(ratios {_span(v.estimate, 2)})")
    syn = ("on the synthetic world " + "; ".join(said)) if said else \
        "on the synthetic world it is untested: the run has no Table 2 with standard errors"
    geo_text = (f"Table 2's geodesic score (its top quartile's mean camera step above the other score's): {syn}; on "
                f"real motion it is not tested, as the real-motion arm scores every method with the geodesic score "
                f"only.")

    if effect is not None and len(effect) and "difference_se" in effect:
        v = adaptive_verdicts(effect[effect["predictor"] == "const-vel"], "bridge", "Q4")
        syn = (f"on the synthetic world it {count_sentence(v, unit='const-vel cross-participant cells')} "
               f"(differences {_span(v.estimate)})") if len(v) else "on the synthetic world it has no const-vel cell"
    else:
        syn = "on the synthetic world it is untested: the run has no Bridge effect table"
    adaptive_text = (f"Table 3's Bridge (it raises standard CP's coverage of the fastest calibration-edged displacement "
                     f"quartile): {syn}; on real motion it is not tested, as the Bridge needs images, which the real "
                     f"trajectories do not have (the causal methods that need none are judged next).")

    methods_text = (f"The causal methods against standard CP (the aim: overall coverage in [{AIM_OVERALL[0]:.2f}, "
                    f"{AIM_OVERALL[1]:.2f}], every calibration-edged displacement quartile at least {AIM_QUARTILE:.2f}, "
                    f"mean radius no larger than standard CP's; point estimates): {_synthetic_methods(headline, alpha)}"
                    f"; {_real_methods(facts, alpha, real_why)}.")

    if facts.empty:
        pick_text = ("Which method to pick on real motion cannot be said: the real-motion arm did not run"
                     + (f" ({real_why})." if real_why else "."))
    else:
        picks = [_pick_sentence(pick_method(real, task, kinds), what)
                 for task, what in (("forecast", "forecasting"), ("tracking", "tracking"))]
        text = "; ".join(picks)
        pick_text = (f"{text[0].upper()}{text[1:]} (the rule: the method meeting the aim in the most head-worn cells "
                     f"of the task, ties broken by the higher worst-quartile coverage, then by the smaller radius "
                     f"relative to standard CP's).")
    return {"gap": gap_text, "geo": geo_text, "adaptive": adaptive_text, "methods": methods_text, "pick": pick_text}


def where_it_holds_from(results_dir, alpha: float = 0.1) -> dict:
    """:func:`where_it_holds` of a run's ``results/`` folder: its tables where present, the
    sequences' kinds and the real-motion arm's skip reason from ``run.json``."""
    from egocp.study.real_motion import CSV

    results = Path(results_dir)

    def read(name, **kw):
        path = results / name
        return pd.read_csv(path, **kw) if path.is_file() else None

    try:
        record = json.loads((results / "run.json").read_text()).get("real_motion", {})
    except (OSError, ValueError):
        record = {}
    kinds = {n: s.get("kind", "user") for n, s in record.get("sequences", {}).items()}
    return where_it_holds(read("gap.csv"), read("geo_vs_euclidean.csv"), read("adaptive_effect.csv"),
                          read("adaptive_headline.csv"), read(CSV, dtype={"quartile": str, "note": str}),
                          kinds, alpha, record.get("skipped"))
