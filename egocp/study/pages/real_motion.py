"""Page 03's real-motion section: adaptive CP on real camera motion, from ``results/real_motion_coverage.csv``.

:func:`real_motion_facts` reads the numbers a sentence states from the table (never typed into
a page), :func:`real_motion_markdown` words them and shows the table, and
:func:`real_motion_section` is what the notebook calls: the section of a run's results, or the
reason ``run.json`` records for its absence.

A cell (sequence, task, horizon) *meets the aim* for a method where its overall test coverage
lies in :data:`AIM_OVERALL`, its coverage in every calibration-edged displacement quartile is at
least :data:`AIM_QUARTILE`, and its mean radius (degrees) is no larger than standard CP's: the
aim the study sets a causal method (point estimates; the intervals are shown beside them).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

__all__ = ["AIM_OVERALL", "AIM_QUARTILE", "real_motion_facts", "real_motion_pivot", "real_motion_markdown",
           "real_motion_section"]

#: The overall coverage a method should reach (1 - alpha within 0.02 at alpha = 0.1).
AIM_OVERALL = (0.88, 0.92)
#: The coverage every calibration-edged displacement quartile should reach.
AIM_QUARTILE = 0.85


def _ci(v, lo, hi) -> str:
    if not (isinstance(v, float) and math.isfinite(v)):
        return "--"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{v:.2f}"
    return f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def _cell_name(task: str, k: int) -> str:
    return "tracking" if task == "tracking" else f"forecast k={int(k)}"


def real_motion_facts(table: pd.DataFrame, kinds: dict | None = None) -> list[dict]:
    """One fact per (sequence, task, k, method): its overall and Q4 coverage with intervals, the
    worst quartile, the mean radius, whether it meets the aim, and the note where it has none.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/real_motion_coverage.csv``.
    kinds : dict of str to str, optional
        Sequence -> kind of motion (``run.json``'s ``real_motion.sequences``); default
        :data:`egocp.study.real_motion_inputs.KNOWN_SEQUENCES`'s, else ``user``.

    Returns
    -------
    list of dict
        Keys ``sequence``, ``kind``, ``task``, ``k``, ``method``, ``overall``, ``overall_lo``,
        ``overall_hi``, ``q4``, ``q4_lo``, ``q4_hi``, ``worst_quartile``, ``worst``,
        ``radius_deg``, ``radius_m``, ``meets_aim`` (bool), ``note``.
    """
    from egocp.study.real_motion_inputs import KNOWN_SEQUENCES

    kinds = {**{n: e["kind"] for n, e in KNOWN_SEQUENCES.items()}, **(kinds or {})}
    t = table.copy()
    t["quartile"] = t["quartile"].astype(str)
    t["note"] = [n if isinstance(n, str) else "" for n in t["note"]]   # read back as NaN where none
    out = []
    for (seq, task, k), cell in t.groupby(["sequence", "task", "k"], sort=False):
        std = cell[(cell["method"] == "std-cp") & (cell["quartile"] == "all")]
        std_radius = float(std["radius_deg"].iloc[0]) if len(std) else math.nan
        for method, g in cell.groupby("method", sort=False):
            q = g.set_index("quartile")
            allrow = q.loc["all"]
            quarts = q.loc[[c for c in ("1", "2", "3", "4") if c in q.index], "coverage"].astype(float)
            worst = quarts.idxmin() if quarts.notna().any() else None
            cov = float(allrow["coverage"])
            meets = (math.isfinite(cov) and AIM_OVERALL[0] <= cov <= AIM_OVERALL[1] and quarts.notna().all()
                     and bool((quarts >= AIM_QUARTILE).all())
                     and float(allrow["radius_deg"]) <= std_radius + 1e-12)
            q4 = q.loc["4"] if "4" in q.index else None
            out.append({"sequence": seq, "kind": kinds.get(seq, "user"), "task": task, "k": int(k), "method": method,
                        "overall": cov, "overall_lo": float(allrow["lo"]), "overall_hi": float(allrow["hi"]),
                        "q4": math.nan if q4 is None else float(q4["coverage"]),
                        "q4_lo": math.nan if q4 is None else float(q4["lo"]),
                        "q4_hi": math.nan if q4 is None else float(q4["hi"]),
                        "worst_quartile": worst, "worst": math.nan if worst is None else float(quarts[worst]),
                        "radius_deg": float(allrow["radius_deg"]), "radius_m": float(allrow["radius_m"]),
                        "meets_aim": bool(meets), "note": str(allrow["note"])})
    return out


def real_motion_pivot(table: pd.DataFrame) -> pd.DataFrame:
    """The table as a page shows it: one row per (sequence, cell, method), coverage with its
    interval overall and per displacement quartile, mean radius, block (``*``: capped), note."""
    from egocp.study.real_motion import METHOD_LABELS

    t = table.copy()
    t["quartile"] = t["quartile"].astype(str)
    rows = []
    for (seq, task, k, method), g in t.groupby(["sequence", "task", "k", "method"], sort=False):
        q = g.set_index("quartile")
        a = q.loc["all"]
        block = "" if pd.isna(a["block"]) else f"{int(a['block'])}{'*' if bool(a['capped']) else ''}"
        row = {"sequence": seq, "cell": _cell_name(task, k), "method": METHOD_LABELS.get(method, method),
               "overall": _ci(float(a["coverage"]), float(a["lo"]), float(a["hi"]))}
        for c in ("1", "2", "3", "4"):
            r = q.loc[c] if c in q.index else None
            row[f"Q{c}"] = "--" if r is None else _ci(float(r["coverage"]), float(r["lo"]), float(r["hi"]))
        row["radius deg"] = "--" if not math.isfinite(float(a["radius_deg"])) else f"{float(a['radius_deg']):.2f}"
        row["radius m"] = "--" if not math.isfinite(float(a["radius_m"])) else f"{float(a['radius_m']):.3f}"
        row["block"] = block
        row["note"] = "" if pd.isna(a["note"]) else str(a["note"])
        rows.append(row)
    return pd.DataFrame(rows)


def _pipe(df: pd.DataFrame) -> str:
    head = "| " + " | ".join(df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    return "\n".join([head, rule] + ["| " + " | ".join(str(v) for v in r) + " |" for r in df.itertuples(index=False)])


def real_motion_markdown(table: pd.DataFrame, kinds: dict | None = None) -> str:
    """The section as Markdown: where adaptive CP holds on real head motion, in sentences whose
    numbers come from :func:`real_motion_facts`, then :func:`real_motion_pivot`.

    Parameters
    ----------
    table : pandas.DataFrame
        ``results/real_motion_coverage.csv``.
    kinds : dict, optional
        As :func:`real_motion_facts`.
    """
    from egocp.study.real_motion import METHOD_LABELS

    if table.empty:
        return "No real-motion table: the real trajectories were not found."
    facts = real_motion_facts(table, kinds)
    name = lambda f: METHOD_LABELS.get(f["method"], f["method"])                     # noqa: E731
    lines = [f"**Aim** (per cell): overall coverage in [{AIM_OVERALL[0]:.2f}, {AIM_OVERALL[1]:.2f}], at least "
             f"{AIM_QUARTILE:.2f} in every calibration-edged displacement quartile, mean radius no larger than "
             "standard CP's. Intervals: 95%, calibration and test resampled together.", ""]
    cells = list(dict.fromkeys((f["sequence"], f["kind"], f["task"], f["k"]) for f in facts))
    for seq, kind, task, k in cells:
        here = [f for f in facts if (f["sequence"], f["task"], f["k"]) == (seq, task, k)]
        ran = [f for f in here if math.isfinite(f["overall"])]
        met = [name(f) for f in ran if f["meets_aim"]]
        parts = [f"{name(f)} {_ci(f['overall'], f['overall_lo'], f['overall_hi'])} overall, Q4 "
                 f"{_ci(f['q4'], f['q4_lo'], f['q4_hi'])}, worst quartile Q{f['worst_quartile']} "
                 f"{f['worst']:.2f}, {f['radius_deg']:.2f} deg" for f in ran]
        notes = [f"{name(f)}: {f['note']}" for f in here if not math.isfinite(f["overall"])]
        verdict = (f"meets the aim: {', '.join(met)}" if met else "no method meets the aim")
        lines.append(f"- {seq} ({kind}), {_cell_name(task, k)}: {verdict}. " + "; ".join(parts)
                     + (f". Not computed: {'; '.join(notes)}" if notes else "") + ".")
    head = [f for f in facts if f["kind"] == "head" and math.isfinite(f["overall"])]
    if head:
        n_cells = len({(f["sequence"], f["task"], f["k"]) for f in head})
        by_method = {}
        for f in head:
            by_method.setdefault(name(f), []).append(f["meets_aim"])
        counts = ", ".join(f"{m} {sum(v)}" for m, v in by_method.items())
        lines += ["", f"On real head motion ({n_cells} cells: forecasting and the headset's own tracking), "
                      f"the cells that meet the aim per method: {counts} of {n_cells}."]
    lines += ["", _pipe(real_motion_pivot(table))]
    return "\n".join(lines)


def real_motion_section(results) -> str:
    """The real-motion section of a run's ``results/`` folder (Markdown), or why it is absent."""
    from egocp.study.real_motion import CSV

    results = Path(results)
    try:
        record = json.loads((results / "run.json").read_text()).get("real_motion", {})
    except (OSError, ValueError):
        record = {}
    path = results / CSV
    if path.is_file():
        kinds = {n: s.get("kind", "user") for n, s in record.get("sequences", {}).items()}
        return real_motion_markdown(pd.read_csv(path, dtype={"quartile": str, "note": str}), kinds)
    why = record.get("skipped")
    return f"No real-motion table in {results}" + (f": {why}." if why else " (the real-motion stage has not run).")
