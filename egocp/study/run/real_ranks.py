"""The reproduce stage of the real-data row: the sigma methods on real trajectories.

Where the real-data folder (``shared/data/real`` beside the project, or ``--real-data``)
holds the ground-truth trajectories of :data:`egocp.study.world.REAL_TRAJECTORIES`,
:func:`real_rank_stage` computes :func:`egocp.study.real_ranks.real_regions` (trained on the
run's own synthetic ``P01``, its unit converted to metres, and on each sequence's first
quarter) and writes

- ``results/adaptive_sigma_ranks_real.csv``: :func:`egocp.study.real_ranks.real_rank_tables`'s
  rank table (one row per split, k and sigma method);
- ``results/adaptive_sigma_quartiles_real.csv``: its sigma-quartile coverages.

Elsewhere it writes nothing, removes the files an earlier run left (so that no page reads a
stale row) and returns a note for ``run.json``; it never fails the run for missing data.
"""

from __future__ import annotations

import time
from pathlib import Path

from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV

__all__ = ["RANKS_CSV", "QUARTILES_CSV", "real_rank_stage"]


def real_rank_stage(results, real_data, dataset: dict | None = None, meta: dict | None = None,
                    horizons=(10, 20, 30), alpha: float = 0.1, seed: int = 0, n_resamples: int | None = None,
                    log=None) -> dict:
    """Compute and write the real-data rank table, or say why not.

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
    from egocp.study.real_sigma import SOURCE, real_rank_tables, real_regions, real_sequences
    from egocp.study.report.writers import write_csv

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
    from threadpoolctl import threadpool_limits

    try:
        # small least-squares and neighbour problems: one BLAS/OpenMP thread is about twice as
        # fast as two on two busy cores (measured on the quick profile: 9.5 s against 18 s)
        with threadpool_limits(1):
            regions = real_regions(real, source, unit, horizons=horizons, alpha=alpha)
            ranks, quartiles = real_rank_tables(regions, n_resamples=n_resamples, seed=seed)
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
