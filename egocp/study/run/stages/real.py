"""The stages on real trajectories: a real estimator's resplits and the sigma methods' ranks.

Both read the real-data folder (``--real-data``, default ``shared/data/real`` beside the
project folder); where it or its files are absent they write nothing, remove what an earlier
run left (so that no page reads a stale row) and leave a note in ``run.json``; they never fail
the run for missing data.
"""

from __future__ import annotations

import time
from pathlib import Path

from egocp.study.run.registry import stage

__all__ = ["real_folder", "real_estimator_stage", "real_ranks_stage", "real_rank_stage"]

#: The real estimator of the resplit check (TUM fr1/xyz with an RGBD-SLAM estimate).
TUM_FILES = ("tum_fr1_xyz_groundtruth.txt", "tum_fr1_xyz_rgbdslam_estimate.txt")
RESPLITS_CSV = "real_tum_resplits.csv"


def real_folder(run) -> Path | None:
    """The real-data folder of the run (None where it does not exist)."""
    folder = Path(run.options.real_data) if run.options.real_data else \
        Path(run.options.project).expanduser().resolve().parent / "shared" / "data" / "real"
    return folder if folder.is_dir() else None


def _real_key(run) -> dict:
    folder = real_folder(run)
    files = sorted((p.name, p.stat().st_size) for p in folder.iterdir() if p.is_file()) if folder else None
    return {"folder": str(folder) if folder else None, "files": files, "alpha": run.options.alpha,
            "seed": run.options.seed, "resplits": run.options.resplits, "horizons": list(run.profile.horizons)}


@stage("real-estimator", key=_real_key, writes=(f"results/{RESPLITS_CSV}?",))
def real_estimator_stage(run) -> None:
    """Random resplits of a real estimator's errors (TUM fr1/xyz RGBD-SLAM), where the files exist."""
    from egocp.data.trajectories import read_tum
    from egocp.pairing import paired_scores
    from egocp.study.protocol import resplit_coverage
    from egocp.study.report.files import write_csv

    path = run.layout.results / RESPLITS_CSV
    folder = real_folder(run)
    if folder is None or not all((folder / f).is_file() for f in TUM_FILES):
        path.unlink(missing_ok=True)
        run.record.entries["real_tum"] = {"skipped": f"trajectories {', '.join(TUM_FILES)} not found"
                                                     + (f" under {folder}" if folder else " (no real-data folder)")}
        return
    gt, est = (folder / f for f in TUM_FILES)
    pairs = paired_scores(read_tum(est), read_tum(gt), "geodesic", name=str(est))
    o = run.options
    table = resplit_coverage(pairs.scores, alpha=o.alpha, n_resplits=o.resplits, seed=o.seed, progress=True)
    write_csv(table, path)
    run.record.entries["real_tum"] = {"pairs": int(len(pairs.scores)), "resplits": int(len(table)),
                                      "mean_coverage": float(table.coverage.mean()),
                                      "expected_coverage": float(table.expected_coverage.iloc[0]), "csv": str(path)}
    run.log(f"  real estimator (TUM fr1/xyz RGBD-SLAM): {len(pairs.scores)} pairs, {len(table)} resplits, mean "
            f"coverage {table.coverage.mean():.4f} (exact expectation {table.expected_coverage.iloc[0]:.4f})")


@stage("real-ranks", after=("data",), key=_real_key,
       writes=("results/adaptive_sigma_ranks_real.csv?", "results/adaptive_sigma_quartiles_real.csv?"))
def real_ranks_stage(run) -> None:
    """The sigma methods on the real trajectories (``results/adaptive_sigma_ranks_real.csv``)."""
    run.record.entries["real_ranks"] = real_rank_stage(
        run.layout.results, real_folder(run), run.need("dataset"), run.need("meta"), horizons=run.profile.horizons,
        alpha=run.options.alpha, seed=run.options.seed, log=run.log)


def real_rank_stage(results, real_data, dataset: dict | None = None, meta: dict | None = None,
                    horizons=(10, 20, 30), alpha: float = 0.1, seed: int = 0, n_resamples: int | None = None,
                    log=None) -> dict:
    """Compute and write the real-data rank table, or say why not.

    Where ``real_data`` holds the ground-truth trajectories of
    :data:`egocp.study.world.REAL_TRAJECTORIES`, :func:`egocp.study.real_sigma.real_regions` (trained on
    the run's own synthetic ``P01``, its unit converted to metres, and on each sequence's first
    quarter) gives ``results/adaptive_sigma_ranks_real.csv`` (one row per split, k and sigma
    method) and ``results/adaptive_sigma_quartiles_real.csv`` (its sigma-quartile coverages).

    Parameters
    ----------
    results : str or Path
        The run's ``results/`` folder.
    real_data : str or Path or None
        The real-data folder; None or a folder without the trajectories: skipped.
    dataset : dict of str to Participant, optional
        The run's data; its ``P01`` trains the ``trained-P01`` models where ``meta`` gives
        its unit (``score_unit_mm``: a synthetic set). EPIC-Fields data (arbitrary scale per
        video) and data without ``P01`` give only the ``trained-first-quarter`` splits.
    meta : dict, optional
        The synthetic set's metadata.
    horizons, alpha, seed, n_resamples
        Horizons in frames, miscoverage level, the bootstrap's seed and resamples.
    log : callable, optional
        ``log(message)`` for progress lines.

    Returns
    -------
    dict
        For ``run.json``: ``skipped`` (a sentence) where nothing was computed; else ``csv``,
        ``quartiles_csv``, ``sequences``, ``splits``, ``rows``, ``seconds`` and ``note``
        (why ``trained-P01`` is absent, where it is).
    """
    from threadpoolctl import threadpool_limits

    from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV, SOURCE, real_rank_tables, real_regions, real_sequences
    from egocp.study.report.files import write_csv

    results = Path(results)
    paths = results / RANKS_CSV, results / QUARTILES_CSV
    say = log or (lambda msg: None)

    def skip(why: str) -> dict:
        for p in paths:
            p.unlink(missing_ok=True)
        say(f"  real-data rank table skipped: {why}")
        return {"skipped": why}

    if real_data is None:
        return skip("no real-data folder configured")
    folder = Path(real_data)
    if not folder.is_dir():
        return skip(f"real-data folder {folder} not found")
    t0 = time.perf_counter()
    real = real_sequences(folder)
    if not real:
        return skip(f"no real ground-truth trajectory under {folder}")
    source, unit, note = None, None, ""
    if dataset is None or SOURCE not in dataset:
        note = f"the data hold no {SOURCE}: trained on each sequence's first quarter only"
    elif meta is None or "score_unit_mm" not in meta:
        note = f"{SOURCE}'s length unit is unknown (not a synthetic set): trained on each sequence's first quarter only"
    else:
        source, unit = dataset[SOURCE], float(meta["score_unit_mm"])
    try:
        # small least-squares and neighbour problems: one BLAS/OpenMP thread is about twice as
        # fast as two on two busy cores (measured on the quick profile: 9.5 s against 18 s)
        with threadpool_limits(1):
            regions = real_regions(real, source, unit, horizons=horizons, alpha=alpha)
            ranks, quartiles = real_rank_tables(regions, n_resamples=n_resamples, seed=seed, alpha=alpha)
    except ValueError as exc:            # data too short to split or to train on: a note, not a failed run
        return skip(str(exc))
    write_csv(ranks, paths[0])
    write_csv(quartiles, paths[1])
    seconds = time.perf_counter() - t0
    say(f"  real-data rank table ({', '.join(real)}; k = {', '.join(map(str, horizons))}): {len(ranks)} rows "
        f"in {seconds:.1f} s -> {paths[0]}")
    return {"csv": str(paths[0]), "quartiles_csv": str(paths[1]), "sequences": list(real),
            "splits": sorted(ranks["split"].unique()), "rows": int(len(ranks)), "seconds": round(seconds, 2),
            "note": note}
