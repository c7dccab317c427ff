"""The adaptive stage: difficulty models, every method's regions and the tables over them.

The work is :func:`egocp.study.run.adaptive.build_adaptive`; this stage reuses what an earlier
run stored with the same settings, per-anchor table and library
(:func:`egocp.study.run.adaptive.stale_reason`).
"""

from __future__ import annotations

from egocp.study.run.adaptive import ADAPTIVE_FILES, RECORD, AdaptiveSettings
from egocp.study.run.registry import stage

__all__ = ["adaptive_settings", "adaptive_stage"]


def adaptive_settings(run) -> AdaptiveSettings:
    """The adaptive stage's settings for ``run`` (a notebook's choice where it made one)."""
    if "adaptive" in run.overrides:
        return run.overrides["adaptive"]
    backbone = (run.record.entries.get("backbone") or {}).get("backbone") or run.memory.get("backbone")
    if backbone is None:
        backbone = run.need("backbone")
    p = run.profile
    return AdaptiveSettings(alpha=run.options.alpha, horizons=p.horizons, backbone=backbone, dinov2=run.options.dinov2,
                            stage1_stride=p.stage1_stride, stage1_eval_stride=p.stage1_eval_stride)


def _key(run) -> dict:
    from egocp.study.run.runner import library_fingerprint

    return {"settings": adaptive_settings(run).to_json(), "library": library_fingerprint()}


@stage("adaptive", after=("models", "predictions"), reads=("results/anchors.parquet",), key=_key,
       writes=tuple(f"results/{f}" for f in (*ADAPTIVE_FILES.values(), RECORD)))
def adaptive_stage(run) -> None:
    """Difficulty models, every adaptive method's regions (``results/regions.parquet``) and the
    tables over them, stored under ``results/``; reused where stored with the same settings."""
    from egocp.study.run.adaptive import build_adaptive, load_adaptive, stale_reason
    from egocp.study.run.runner import library_fingerprint

    settings = adaptive_settings(run)
    results = run.layout.results
    dataset = run.need("dataset")
    missing = [p for p in settings.participants() if p not in dataset]
    if missing:
        why = f"the data lack participant(s) {missing} of its splits"
        run.log(f"adaptive stage skipped: {why}")
        run.record.entries["adaptive"] = {"skipped": why}
        return
    why = stale_reason(results, settings)
    stored = load_adaptive(results, settings) if why is None else None
    if stored is not None:
        if stored.record.get("library") == library_fingerprint():
            run.log(f"adaptive stage: reused {results / RECORD}")
            run.record.entries["adaptive"] = {"reused": True, "seconds": stored.record["seconds"]}
            return
        why = "the library changed since"
    predictions, anchors = run.need("predictions"), run.need("anchors")
    if anchors is None or not predictions:
        run.log("adaptive stage skipped: no predictor ran")
        run.record.entries["adaptive"] = {"skipped": "no predictor ran"}
        return
    skipped = {n: p["error"] for n, p in run.record.entries.get("predictors", {}).items() if "error" in p}
    run.log("adaptive stage: difficulty models, every method's regions, Table 3"
            + (f" (stored stage not reused: {why})" if (results / RECORD).exists() else ""))
    record = build_adaptive(dataset, predictions, anchors, settings, results, run.layout.cache, root=run.need("root"),
                            meta=run.need("meta"), skipped=skipped, log=run.log,
                            extra={"library": library_fingerprint()})
    run.record.entries["adaptive"] = {"reused": False, "seconds": record["seconds"], "recomputed_because": why}
