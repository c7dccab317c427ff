"""The world-motion stage: the synthetic participants' head motion beside real trajectories.

Writes ``results/world_motion.csv`` (:func:`egocp.study.world.head_motion_table`: per participant
and per real trajectory of :data:`egocp.study.world.REAL_TRAJECTORIES` found in the real-data
folder, p50/p90 angular and linear speed and rho(displacement, const-vel score) per horizon) and
the paper's ``paper/tables/table_world_motion.tex``. Poses only: a few seconds. Where the real-data
folder is absent the table has the participants only; on EPIC-Fields data (no synthetic metadata)
it is not computed and the LaTeX table says so.
"""

from __future__ import annotations

import time

from egocp.study.run.registry import stage

__all__ = ["world_motion_stage", "WORLD_MOTION_CSV"]

#: The table's file under ``results``.
WORLD_MOTION_CSV = "world_motion.csv"


def _key(run) -> dict:
    from egocp.study.run.stages.inputs import data_root
    from egocp.study.run.stages.real import real_folder

    folder = real_folder(run)
    files = sorted((p.name, p.stat().st_size) for p in folder.iterdir() if p.is_file()) if folder else None
    return {"data": str(data_root(run)), "folder": str(folder) if folder else None, "files": files,
            "horizons": list(run.profile.horizons)}


@stage("world-motion", after=("data",), key=_key,
       writes=(f"results/{WORLD_MOTION_CSV}?", "paper/tables/table_world_motion.tex"))
def world_motion_stage(run) -> None:
    """The participants' head motion beside real trajectories (``results/world_motion.csv``)."""
    from egocp.study.report.files import write_csv
    from egocp.study.report.world_latex import WORLD_MOTION_TEX, world_motion_latex
    from egocp.study.run.stages.real import real_folder
    from egocp.study.world import (HEAD_WORN_BAND, HEAD_WORN_P90_DEG_S, HEAD_WORN_REFERENCE, REAL_TRAJECTORIES,
                                   head_motion_table, motion_comparison, real_trajectories)

    t0 = time.perf_counter()
    path = run.layout.results / WORLD_MOTION_CSV
    tex = run.layout.output / "paper" / "tables" / WORLD_MOTION_TEX
    reference = REAL_TRAJECTORIES[HEAD_WORN_REFERENCE][0]
    meta = run.need("meta")
    if meta is None:
        path.unlink(missing_ok=True)
        world_motion_latex(None, tex, reference, HEAD_WORN_P90_DEG_S)
        run.record.entries.pop("world_motion", None)
        return
    horizons = tuple(int(k) for k in run.profile.horizons)
    folder = real_folder(run)
    real = real_trajectories(folder) if folder is not None else {}
    groups = {pid: info["group"] for pid, info in meta["participants"].items()}
    motion = motion_comparison(run.need("dataset"), groups, real, length_unit_mm=float(meta.get("score_unit_mm", 1.0)),
                               horizons=horizons)
    table = head_motion_table(motion, horizons)
    write_csv(table, path)
    world_motion_latex(table, tex, reference, HEAD_WORN_P90_DEG_S, HEAD_WORN_BAND, horizons)
    seconds = time.perf_counter() - t0
    run.record.entries["world_motion"] = {"csv": str(path), "real": list(real), "seconds": round(seconds, 2)}
    run.log(f"  world motion: {len(table)} sources ({len(real)} real) in {seconds:.1f} s -> {path}")
