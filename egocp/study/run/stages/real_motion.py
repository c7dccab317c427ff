"""The real-motion stage: adaptive CP on real camera trajectories, reported by coverage.

Reads the real-data folder (``--real-data``, default ``shared/data/real`` beside the project
folder; :func:`egocp.study.real_motion_inputs.find_sequences`) and writes
``results/real_motion_coverage.csv`` (:data:`egocp.study.real_motion.COLUMNS`) and the paper's
``paper/tables/table_real_motion.tex``. Where the folder is absent or holds no trajectory the CSV
an earlier run left is removed, the LaTeX table says why, ``run.json`` records it and the run
goes on. The profile sets the horizons and the resamples (``real_motion_horizons``,
``real_motion_resamples``: the quick profile runs k = 10 with 200 resamples).
"""

from __future__ import annotations

import time

from egocp.study.run.registry import stage

__all__ = ["real_motion_stage", "REAL_MOTION_TEX"]

#: The paper table's file under ``paper/tables``.
REAL_MOTION_TEX = "table_real_motion.tex"


def _key(run) -> dict:
    from egocp.study.run.stages.real import real_folder

    folder = real_folder(run)
    files = sorted((p.name, p.stat().st_size) for p in folder.iterdir() if p.is_file()) if folder else None
    return {"folder": str(folder) if folder else None, "files": files, "alpha": run.options.alpha,
            "seed": run.options.seed, "horizons": list(run.profile.real_motion_horizons),
            "resamples": int(run.profile.real_motion_resamples)}


@stage("real-motion", key=_key, writes=("results/real_motion_coverage.csv?", f"paper/tables/{REAL_MOTION_TEX}"))
def real_motion_stage(run) -> None:
    """Every method's coverage on the real trajectories' forecasting and tracking tasks (``results/real_motion_coverage.csv``)."""
    from threadpoolctl import threadpool_limits

    from egocp.study.real_motion import CSV, real_motion_rows, real_motion_table
    from egocp.study.report.files import write_csv
    from egocp.study.report.paper_tables import real_motion_latex
    from egocp.study.run.stages.real import real_folder

    path = run.layout.results / CSV
    tex = run.layout.output / "paper" / "tables" / REAL_MOTION_TEX
    folder = real_folder(run)
    t0 = time.perf_counter()
    horizons = tuple(int(k) for k in run.profile.real_motion_horizons)
    rows, facts = [], {}
    if folder is not None:
        with threadpool_limits(1):      # small problems: one BLAS thread is faster on busy cores
            rows, facts = real_motion_rows(folder, horizons, alpha=run.options.alpha,
                                           n_resamples=run.profile.real_motion_resamples, seed=run.options.seed,
                                           log=run.log)
    if not rows:
        why = ("no real-data folder (give --real-data DIR)" if folder is None
               else f"no <name>_groundtruth.<ext> trajectory under {folder}")
        path.unlink(missing_ok=True)
        real_motion_latex(None, tex, skipped=why)
        run.record.entries["real_motion"] = {"skipped": why}
        run.log(f"  real-motion arm skipped: {why}")
        return
    table = real_motion_table(rows)
    write_csv(table, path)
    real_motion_latex(table, tex, k=min(horizons))
    seconds = time.perf_counter() - t0
    run.record.entries["real_motion"] = {
        "csv": str(path), "folder": str(folder), "horizons": list(horizons),
        "resamples": int(run.profile.real_motion_resamples), "rows": int(len(table)),
        "notes": int((table["note"] != "").sum()), "sequences": facts, "seconds": round(seconds, 2)}
    run.log(f"  real-motion arm ({', '.join(facts)}; k = {', '.join(map(str, horizons))}): {len(table)} rows in "
            f"{seconds:.1f} s -> {path}")
