"""The real-data row of page 03: the sigma methods' rank correlations on real trajectories, as text.

:func:`real_rank_markdown` turns ``results/adaptive_sigma_ranks_real.csv``
(:func:`egocp.study.real_sigma.real_rank_tables`) and, where given, its sigma-quartile
coverages into Markdown for page 03: a table of every method's Spearman with its interval per
sequence, training and horizon, and per sequence and training the sentences that the paired
intervals support (which causal sigma ranks best, whether the recommended causal sigma ranks
at least as well as ``speed``, whether the leaky ablation ranks above it). Every comparative
word is chosen by :func:`egocp.study.findings.verdict` from a paired interval.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["real_rank_markdown", "real_rank_pivot", "leader_sentence", "real_rank_section"]

#: Methods in the table's order (those present are shown).
_ORDER = ("speed", "knn", "loglinear", "conditional", "leaky-loglinear")


def _ci(lo, hi, digits: int = 2) -> str:
    return f"[{lo:.{digits}f}, {hi:.{digits}f}]" if np.isfinite(lo) and np.isfinite(hi) else "[n/a]"


def _rho(r, digits: int = 2) -> str:
    return f"{r.spearman:.{digits}f} {_ci(r.spearman_lo, r.spearman_hi, digits)}" if np.isfinite(r.spearman) else "n/a"


def _pipe_table(df: pd.DataFrame) -> str:
    """A Markdown pipe table of ``df``'s cells as text (no optional dependency)."""
    cells = [[str(c) for c in df.columns]] + [["" if pd.isna(v) else str(v) for v in row] for row in df.to_numpy()]
    out = ["| " + " | ".join(cells[0]) + " |", "|" + "|".join("---" for _ in cells[0]) + "|"]
    return "\n".join(out + ["| " + " | ".join(r) + " |" for r in cells[1:]])


def _check(table: pd.DataFrame) -> None:
    need = {"split", "sequence", "training", "k", "method", "spearman", "spearman_lo", "spearman_hi", "n",
            "block_frames", "vs_baseline_lo", "vs_baseline_hi", "best_causal", "vs_best_causal",
            "vs_best_causal_lo", "vs_best_causal_hi", "leader", "vs_leader_lo", "vs_leader_hi"}
    missing = sorted(need - set(table.columns))
    if missing:
        raise ValueError(f"table: not a real-data rank table (adaptive_sigma_ranks_real.csv): missing {missing}")


def real_rank_pivot(table: pd.DataFrame) -> pd.DataFrame:
    """Spearman ``rho [lo, hi]`` per (sequence, training, method) row and horizon column.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/adaptive_sigma_ranks_real.csv``.

    Returns
    -------
    pandas.DataFrame
        Index ``sequence, training, method``; columns ``k = 10``, ... (text cells).
    """
    _check(table)
    order = {m: i for i, m in enumerate(_ORDER)}
    t = table.assign(cell=[_rho(r) for r in table.itertuples()],
                     _o=table["method"].map(lambda m: order.get(m, len(order))),
                     _s=table["sequence"].map({s: i for i, s in enumerate(dict.fromkeys(table["sequence"]))}))
    t = t.sort_values(["_s", "training", "_o", "k"], kind="stable")
    out = t.pivot_table(index=["_s", "sequence", "training", "_o", "method"], columns="k", values="cell",
                        aggfunc="first", sort=True)
    out = out.droplevel(["_s", "_o"])
    out.columns = [f"k = {k}" for k in out.columns]
    return out


def leader_sentence(cell: pd.DataFrame) -> str:
    """Which causal sigma ranks one cell's test frames best, as the paired intervals say.

    Parameters
    ----------
    cell : pandas.DataFrame
        The rows of one (split, k) of the rank table.

    Returns
    -------
    str
        ``"loglinear (0.55 [0.49, 0.62]), above speed, knn"`` where every other causal sigma's
        paired difference from the leader lies below zero; the tied ones are named
        (``"tied with conditional"``) where their interval reaches zero.
    """
    from egocp.study.findings import verdict

    here = cell.set_index("method")
    leader = str(here["leader"].iloc[0])
    if leader not in here.index:
        return "no causal sigma ranked"
    below, tied = [], []
    for m, r in here.iterrows():
        if m == leader or m.startswith("leaky") or not np.isfinite(r.spearman):
            continue
        said = verdict(r.vs_leader_lo, r.vs_leader_hi, 0.0, holds_below=True)
        (below if said == "holds" else tied).append(m)
    text = f"{leader} ({_rho(here.loc[leader])})"
    if below:
        text += ", above " + ", ".join(below)
    if tied:
        text += ", tied with " + ", ".join(tied) + " (paired interval containing 0)"
    return text


def _versus(r, prefix: str) -> str:
    from egocp.study.findings import verdict

    said = verdict(getattr(r, f"{prefix}_lo"), getattr(r, f"{prefix}_hi"), 0.0, holds_below=False)
    word = {"holds": "above", "inverts": "below", "cannot tell": "not told apart from"}[said]
    return f"{word} ({getattr(r, prefix):+.2f} {_ci(getattr(r, f'{prefix}_lo'), getattr(r, f'{prefix}_hi'))})"


def _quartile_text(quartiles: pd.DataFrame, split: str, k: int, method: str) -> str:
    q = quartiles[(quartiles["split"] == split) & (quartiles["k"] == k) & (quartiles["stratifier"] == method)
                  & (quartiles["quartile"] == "Q4")].set_index("method")
    if method not in q.index or "std-cp" not in q.index or not q.loc[method, "n"]:
        return ""
    own, ref = q.loc[method], q.loc["std-cp"]
    return (f"; in the top quartile of {method}'s sigma (calibration edges, {int(own.n)} test frames) it covers "
            f"{own.coverage:.2f} {_ci(own.coverage_lo, own.coverage_hi)}, one threshold {ref.coverage:.2f} "
            f"{_ci(ref.coverage_lo, ref.coverage_hi)}")


def real_rank_markdown(table: pd.DataFrame, quartiles: pd.DataFrame | None = None) -> str:
    """The real-data row of page 03 as Markdown, every comparison chosen from an interval.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/adaptive_sigma_ranks_real.csv`` (:func:`egocp.study.real_sigma.real_rank_tables`).
    quartiles : pandas.DataFrame, optional
        ``results/adaptive_sigma_quartiles_real.csv``: adds the top-quartile coverages of the
        recommended causal sigma against one threshold.

    Returns
    -------
    str
        A paragraph on the protocol, the rank table (Spearman of sigma with the held-out
        const-vel scores, 95% block-bootstrap intervals) and one bullet per sequence and
        training: per horizon the causal sigma that ranks best (:func:`leader_sentence`),
        the recommended causal sigma (:func:`egocp.study.methods.recommended_method`, picked
        on the calibration frames) against ``speed`` where it is not ``speed`` itself, and the
        leaky ablation against it.
    """
    _check(table)
    if table.empty:
        return "No real-data rank table: the real trajectories were not found."
    from egocp.study.real_sigma import PARTS

    seqs = list(dict.fromkeys(table["sequence"]))
    ks = sorted(int(k) for k in table["k"].unique())
    lo, hi = PARTS
    lines = [f"**Real trajectories** ({', '.join(seqs)}; ground truth at 30 frames/s, const-vel, "
             f"k = {', '.join(map(str, ks))} frames, scores in radians and metres). Each sequence in time order: "
             f"the first {lo:.0%} of its anchors trains (`trained-first-quarter`), the next {hi - lo:.0%} calibrates, "
             f"the last {1 - hi:.0%} tests, each part starting k frames after the previous part's last anchor; "
             "`trained-P01` fits the learned sigmas on the synthetic P01 instead (its unit converted to metres). "
             "Spearman of sigma with the held-out scores, 95% intervals from a block bootstrap of the test frames "
             f"(blocks of {int(table['block_frames'].iloc[0])} frames), the calibration fixed.", "",
             _pipe_table(real_rank_pivot(table).reset_index()), ""]
    for (seq, training), g in table.groupby(["sequence", "training"], sort=False):
        parts = []
        for k in ks:
            cell = g[g["k"] == k]
            if cell.empty:
                continue
            here = cell.set_index("method")
            text = f"k = {k}: best {leader_sentence(cell)}"
            best = str(here["best_causal"].iloc[0]) if isinstance(here["best_causal"].iloc[0], str) else ""
            if best == "speed":
                text += "; the recommended causal sigma (picked on the calibration frames) is speed itself"
            elif best in here.index and "speed" in here.index:
                text += f"; the recommended causal sigma (picked on the calibration frames), {best}, ranks {_versus(here.loc[best], 'vs_baseline')} speed"
                if quartiles is not None:
                    text += _quartile_text(quartiles, str(cell["split"].iloc[0]), k, best)
            leak = "leaky-loglinear"
            if leak in here.index and best in here.index:
                text += f"; the leaky ablation ranks {_versus(here.loc[leak], 'vs_best_causal')} it"
            parts.append(text)
        lines.append(f"- {seq}, {training}: " + ". ".join(parts) + ".")
    return "\n".join(lines)


def real_rank_section(results) -> str:
    """The real-data row of a run, ready for a page: :func:`real_rank_markdown` of the run's
    ``adaptive_sigma_ranks_real.csv`` and ``adaptive_sigma_quartiles_real.csv``, or the note
    that ``run.json`` records where the stage was skipped.

    Parameters
    ----------
    results : str or Path
        The run's ``results/`` folder.

    Returns
    -------
    str
        Markdown.
    """
    import json
    from pathlib import Path

    from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV

    results = Path(results)
    ranks, quartiles = results / RANKS_CSV, results / QUARTILES_CSV
    if ranks.is_file():
        return real_rank_markdown(pd.read_csv(ranks), pd.read_csv(quartiles) if quartiles.is_file() else None)
    try:
        why = json.loads((results / "run.json").read_text()).get("real_ranks", {}).get("skipped")
    except (OSError, ValueError):
        why = None
    return f"No real-data rank table in {results}" + (f": {why}." if why else " (the real trajectories were not found).")
