"""The paper's reported numbers beside this run's: Table 1 (page 01) and Table 3 (page 03).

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
==============================  ==============================================================

Coverages are fractions in [0, 1].
"""

from __future__ import annotations

import pandas as pd

__all__ = ["reported_table1", "merge_reported", "compare_reported", "reported_comparison"]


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
