"""The paper's reported numbers beside this run's: Table 1 (page 01), Table 3 (page 03) and
every number of Tables 1-3 (the report stage's ``results/reported_vs_reproduced.csv``).

The reported numbers are those :func:`egocp.study.notebook.reported_numbers` reads (one row per
``table, setting, participant, predictor, k, method, metric, value``; the paper's EPIC-Fields
results, quoted as data). Under the Q4 identity, standard CP's Q4 coverage by own score is
``(c - 0.75) / 0.25`` of its test coverage ``c``, so a reported Q4 implies a coverage
``0.75 + 0.25 Q4``; the tables here give both.

==============================  ==============================================================
function                        what it gives
==============================  ==============================================================
:func:`reported_table1`         the paper's Table 1 for the participants and horizons at hand
:func:`merge_reported`          that beside the gap table, per (participant, predictor, k)
:func:`compare_reported`        the merge and its means per (predictor, k)
:func:`reported_comparison`     the paper's Table 3 beside the adaptive table's cells
:func:`reported_vs_reproduced`  every number of Tables 1-3 beside the same cell of this run
==============================  ==============================================================

Coverages are fractions in [0, 1].
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

__all__ = ["reported_table1", "merge_reported", "compare_reported", "reported_comparison",
           "reported_vs_reproduced", "EUCLIDEAN_STAND_INS"]


def reported_table1(paper: pd.DataFrame, participants, horizons) -> pd.DataFrame:
    """The paper's Table 1 (Q4 by own score) for the participants and horizons at hand.

    Parameters
    ----------
    paper : pandas.DataFrame
        The paper's numbers (:func:`egocp.study.notebook.reported_numbers`): ``table, metric, participant,
        predictor, k, value``.
    participants : iterable of str
        Participant ids loaded here.
    horizons : iterable of int
        Horizons in frames.

    Returns
    -------
    pandas.DataFrame
        ``participant, predictor, k, reported_q4, implied_coverage`` (``0.75 + 0.25 Q4``, the test
        coverage that the Q4 identity implies).
    """
    reported = paper[(paper["table"].astype(str) == "1") & (paper.metric == "q4_coverage_by_own_score")]
    reported = reported[["participant", "predictor", "k", "value"]].rename(columns={"value": "reported_q4"})
    reported = reported[reported.participant.isin(list(participants)) & reported.k.isin(list(horizons))]
    return reported.assign(implied_coverage=0.75 + 0.25 * reported.reported_q4)


def merge_reported(reported: pd.DataFrame, gap: pd.DataFrame) -> pd.DataFrame:
    """:func:`reported_table1` outer-joined with the gap table's ``coverage, q4_own`` on
    ``participant, predictor, k``."""
    return reported.merge(gap[["participant", "predictor", "k", "coverage", "q4_own"]],
                          on=["participant", "predictor", "k"], how="outer")


def compare_reported(reported: pd.DataFrame, gap: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The paper's Table 1 next to this run's.

    Parameters
    ----------
    reported : pandas.DataFrame
        :func:`reported_table1`.
    gap : pandas.DataFrame
        The gap table: ``participant, predictor, k, coverage, q4_own``.

    Returns
    -------
    both : pandas.DataFrame
        Outer join on ``participant, predictor, k``: ``reported_q4, implied_coverage, coverage, q4_own``.
    compare : pandas.DataFrame
        One row per (predictor, k): ``participants, reported_q4, reproduced_q4`` (means),
        ``implied_coverage_min, implied_coverage_max, reproduced_coverage`` (mean).
    """
    both = merge_reported(reported, gap)
    compare = (both.groupby(["predictor", "k"]).agg(
        participants=("participant", "nunique"), reported_q4=("reported_q4", "mean"),
        reproduced_q4=("q4_own", "mean"), implied_coverage_min=("implied_coverage", "min"),
        implied_coverage_max=("implied_coverage", "max"), reproduced_coverage=("coverage", "mean")).reset_index())
    return both, compare


def reported_comparison(paper: pd.DataFrame, adaptive: pd.DataFrame, splits, horizons) -> pd.DataFrame:
    """The paper's Table 3 beside this run's cells.

    Parameters
    ----------
    paper : pandas.DataFrame
        The reported numbers (:func:`egocp.study.notebook.reported_numbers`): ``table, setting``
        (``"cal=P06 ..."``), ``predictor, k, method, metric, value``.
    adaptive : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_table`.
    splits : iterable of str
        The splits of this run; reported cells of other splits or horizons are left out.
    horizons : sequence of int

    Returns
    -------
    pandas.DataFrame
        ``split, predictor, k, method, paper_coverage, paper_q4_own, paper_q4_identity`` (what
        the identity (c - 0.75)/0.25 makes of the reported coverage; standard CP only),
        ``here_coverage, here_q4_own, here_q4_sigma`` (NaN where this run has no such cell).
    """
    t3 = paper[paper["table"].astype(str) == "3"].copy()
    t3["split"] = "cal-" + t3.setting.str.extract(r"cal=(P\d+)", expand=False)
    t3 = t3[t3.k.isin(horizons) & t3.split.isin(list(splits))]
    rep = t3.pivot_table(index=["split", "predictor", "k", "method"], columns="metric", values="value")
    rep = rep.rename(columns={"overall_coverage": "paper_coverage", "q4_coverage_by_own_score": "paper_q4_own"})
    ident = ((rep.paper_coverage - 0.75) / 0.25).clip(0, 1)
    rep["paper_q4_identity"] = ident.where(rep.index.get_level_values("method") == "std-cp")
    ours = adaptive.set_index(["split", "predictor", "k", "method"])[["coverage", "q4_own", "q4_sigma"]]
    ours.columns = ["here_coverage", "here_q4_own", "here_q4_sigma"]
    return rep.join(ours, how="left").reset_index()


#: Which score of ours stands for the paper's "Euclidean" score in Table 2.
EUCLIDEAN_STAND_INS = ("vector", "chordal")


def reported_vs_reproduced(reported: pd.DataFrame, gap: pd.DataFrame | None = None,
                           geo: pd.DataFrame | None = None, adaptive: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every number of the paper's Tables 1-3 next to the same cell computed here.

    Parameters
    ----------
    reported : pandas.DataFrame
        ``data/paper_reported.csv``: ``table, setting, participant, predictor, k, method,
        metric, value``.
    gap, geo, adaptive : pandas.DataFrame, optional
        ``results/gap.csv``, ``results/geo_vs_euclidean.csv``, ``results/adaptive.csv``;
        a table that is missing leaves its ``here`` values NaN.

    Returns
    -------
    pandas.DataFrame
        One row per reported value (Table 2's Euclidean rows once per stand-in score,
        ``vector`` and ``chordal``): ``table, setting, participant, predictor, k, method,
        metric, here_score, paper, here, difference`` (here - paper). A cell the run did
        not compute (a predictor that was skipped) has ``here`` NaN, never a made-up value.
    """
    rows = []
    metric_col = {"q4_coverage_by_own_score": "q4_own", "overall_coverage": "coverage"}

    def lookup(df, where: dict, col: str) -> float:
        if df is None or col not in df:
            return float("nan")
        m = np.ones(len(df), bool)
        for key, value in where.items():
            m &= (df[key].astype(str) == str(value)).to_numpy()
        return float(df.loc[m, col].iloc[0]) if m.any() else float("nan")

    for r in reported.itertuples(index=False):
        base = {"table": int(r.table), "setting": r.setting, "participant": r.participant, "predictor": r.predictor,
                "k": int(r.k), "method": r.method, "metric": r.metric, "paper": float(r.value)}
        col = metric_col.get(r.metric)
        if int(r.table) == 1:
            here = [("geodesic", lookup(gap, {"participant": r.participant, "predictor": r.predictor, "k": r.k}, col))]
        elif int(r.table) == 2:
            score = str(r.method).split("/")[-1]
            kinds = ("geodesic",) if score == "geodesic" else EUCLIDEAN_STAND_INS
            here = [(kind, lookup(geo, {"predictor": r.predictor, "k": r.k, "score": kind}, col)) for kind in kinds]
        else:
            cal = re.search(r"cal=(P\d+)", str(r.setting))
            split = f"cal-{cal.group(1)}" if cal else str(r.setting)
            here = [("geodesic", lookup(adaptive, {"split": split, "predictor": r.predictor, "k": r.k,
                                                   "method": r.method}, col))]
        for kind, value in here:
            rows.append({**base, "here_score": kind, "here": value, "difference": value - base["paper"]})
    return pd.DataFrame(rows)
