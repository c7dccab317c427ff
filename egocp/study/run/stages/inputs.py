"""The stages the study computes from: models, data, predictions and the world check."""

from __future__ import annotations

from pathlib import Path

from egocp.study.run.registry import StageFailure, stage

__all__ = ["models_stage", "data_stage", "predictions_stage", "world_stage", "data_root"]


def _models_key(run) -> dict:
    from egocp.predictors.weights import lightglue_weights_status

    o = run.options
    wanted = "lightglue" in run.profile.predictor_configs
    return {"backbone": o.backbone, "dinov2": o.dinov2, "lightglue": wanted,
            "lightglue_weights": bool(lightglue_weights_status().get("disk")) if wanted else None}


@stage("models", key=_models_key, provides=("backbone",))
def models_stage(run) -> None:
    """The LightGlue weights (installed where absent) and the Stage-1 backbone."""
    from egocp.study.run.pipeline import ensure_lightglue, resolve_backbone

    entries = run.record.entries
    if "lightglue" in run.profile.predictor_configs:
        entries["lightglue_weights"] = ensure_lightglue(run.options.install_weights)
    entries["backbone"] = resolve_backbone(run.options.backbone, run.options.dinov2)
    run.memory["backbone"] = entries["backbone"]["backbone"]
    weights = entries.get("lightglue_weights")
    state = "not needed" if weights is None else "present" if weights.get("available") else "absent"
    run.log(f"models: LightGlue weights {state}, Stage-1 backbone "
            f"{entries['backbone']['backbone']} ({entries['backbone']['note']})")


def data_root(run) -> Path:
    """Where the run's data lives: the synthetic set of the profile (``data/synthetic/<profile>``
    under the output folder, or the folder a notebook chose: ``overrides["synthetic_root"]``), or
    the EPIC-Fields root."""
    if run.options.data == "synthetic":
        chosen = run.overrides.get("synthetic_root")
        return Path(chosen).resolve() if chosen else run.layout.synthetic_root(run.profile)
    return Path(run.options.data).expanduser().resolve()


def _data_key(run) -> dict:
    p = run.profile
    return {"data": str(data_root(run)), "seed": run.options.seed, "frames": p.frames,
            "frames_overrides": dict(p.frames_overrides)}


@stage("data", key=_data_key, provides=("root", "dataset", "meta"))
def data_stage(run) -> None:
    """The synthetic kitchens of the profile (generated where missing) or the user's EPIC-Fields root."""
    from egocp.study.run.pipeline import prepare_data

    root, dataset = prepare_data(run.options.data, run.layout, run.profile, run.options.seed, root=data_root(run),
                                 log=run.log, progress=run.progress)
    meta = None
    if run.options.data == "synthetic" or (Path(root) / "egocp_synthetic.json").is_file():
        from egocp.data.synthetic import read_metadata

        meta = read_metadata(root)
    run.memory.update(root=root, dataset=dataset, meta=meta)
    run.record.entries["data"] = {"kind": "synthetic" if run.options.data == "synthetic" else "EPIC-Fields",
                                  "root": str(root), "participants": {pid: p.n_frames for pid, p in dataset.items()},
                                  "videos": sum(len(p.videos) for p in dataset.values())}
    d = run.record.entries["data"]
    run.log(f"data: {d['kind']} under {root}: {len(dataset)} participants, {sum(d['participants'].values())} "
            "registered frames")


def _predictions_key(run) -> dict:
    from egocp.study.run.pipeline import data_digest

    return {"predictors": run.profile.predictor_configs, "horizons": list(run.profile.horizons),
            "data": data_digest(data_root(run)) if data_root(run).is_dir() else None}


@stage("predictions", after=("models", "data"), writes=("results/anchors.parquet",), key=_predictions_key,
       provides=("predictions", "anchors"))
def predictions_stage(run) -> None:
    """Every predictor of the profile over every video and horizon, through the prediction cache,
    and their per-anchor table (``results/anchors.parquet``).

    A predictor whose weights or packages are absent is skipped with its reason; one that fails
    while it runs raises :class:`~egocp.study.run.graph.StageFailure` naming it (nothing after
    this stage runs).
    """
    from egocp.study.run.pipeline import run_predictions

    dataset, meta = run.need("dataset"), run.need("meta")
    prof = run.profile
    run.log(f"predictions ({', '.join(prof.predictors)}; k = {', '.join(map(str, prof.horizons))}), cached under "
            f"{run.layout.cache}")
    ran: dict = {}
    predictors = run_predictions(dataset, prof, run.layout, run.options.workers, run.options.scheduler, anchors=True,
                                 meta=meta, keep=ran)
    run.record.entries["predictors"] = predictors
    run.record.entries["anchors"] = str(run.layout.anchors)
    broken = [f"predictor {n}: {p['error']}" for n, p in predictors.items() if p.get("failed")]
    if broken:   # never "done" after a predictor failed: stop here and say what failed
        raise StageFailure("predictions", broken)
    run.memory["anchors"] = ran.pop("__anchors__", None)
    run.memory["predictions"] = ran


@stage("world", after=("predictions",), key=lambda run: {"data": str(data_root(run))},
       reads=("results/anchors.parquet",))
def world_stage(run) -> None:
    """How the synthetic world meets its targets (``run.json``'s ``world``; synthetic data only)."""
    from egocp.study.run.pipeline import world_report

    if run.need("meta") is None:
        run.record.entries.pop("world", None)
        return
    run.record.entries["world"] = world_report(run.need("root"), run.need("dataset"),
                                               run.record.entries["predictors"])
