"""``egocp reproduce``: the whole study, from data to executed notebooks, tables, figures and site.

Stages (each reuses what an earlier, possibly interrupted, run finished):

1. models: the LightGlue checkpoints are installed when absent (``egocp weights install
   lightglue``); DINOv2 is used where its weights are on this machine, else ``image-stats``;
2. data: the synthetic kitchens of the profile (generated once under
   ``data/synthetic/<profile>``) or the user's EPIC-Fields root;
3. predictions: every predictor of the profile over every video and horizon, in parallel
   (local processes or a Dask cluster), into the prediction cache;
4. adaptive: the difficulty models, every adaptive method's region of every frame
   (``results/regions.parquet``) and the tables over them
   (:func:`egocp.study.run.adaptive.build_adaptive`), beside the per-anchor table;
5. notebooks: ``00_data``, ``01_gap``, one ``01_gap`` page per participant, ``02``, ``03``
   and last the ``index`` page, executed by papermill (a notebook whose source and
   parameters are unchanged since its last successful run is not run again); ``03`` reads
   the adaptive stage's files;
6. the Quarto site, where ``quarto`` is on PATH.

Beside the predictions, where the real-data folder exists: the real estimator's resplits
(``results/real_tum_resplits.csv``) and the sigma methods on the real trajectories
(``results/adaptive_sigma_ranks_real.csv``, :mod:`egocp.study.run.real_ranks`).

``results/run.json`` records what ran: profile, data, backends, versions and wall times.
The stages themselves live in :mod:`egocp.study.run.pipeline` (shared with the notebooks), the papermill
runner in :mod:`egocp.study.run.runner`, the site in :mod:`egocp.study.run.site`; this module plans the notebook
executions and keeps the run record.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from tqdm.auto import tqdm

from egocp import __version__
from egocp._io import atomic_write, atomic_write_text
from egocp.study.run.pipeline import (Layout, check_project, ensure_lightglue, prepare_data, resolve_backbone, run_predictions,
                       world_report)
from egocp.study.run.profiles import Profile, get_profile
from egocp.study.run.adaptive import AdaptiveSettings
from egocp.study.run.options import check_options
from egocp.study.run.runner import NotebookRun, declared, execute, library_fingerprint
from egocp.study.run.site import render_site, site_config_for_runs

__all__ = ["NotebookRun", "Layout", "reproduce_study"]


def _log(msg: str) -> None:
    tqdm.write(msg)


def notebook_runs(layout: Layout, profile: Profile, data: str, root: Path, dataset: dict, seed: int, alpha: float,
                  workers, backbone: str, dinov2, context: dict | None = None, real_data=None) -> tuple[list, dict]:
    """The notebook executions, in waves (runs of one wave are independent of each other),
    and the sections skipped because the data lack the participants of their splits."""
    from egocp.study.protocol import ADAPTIVE_SPLITS, GEO_SPLIT
    src = layout.notebooks_src
    common = {**profile.notebook_parameters(), "alpha": alpha, "seed": seed, "workers": workers,
              "cache_dir": str(layout.cache), "results_dir": str(layout.results),
              "tables_dir": str(layout.tables), "figures_dir": str(layout.figures),
              "real_data": str(Path(real_data).resolve()) if real_data else None}
    if data == "synthetic":
        common.update(data="synthetic", synthetic_root=str(root))
    else:
        common.update(data=str(root))
    reported = layout.reported_csv
    if reported.is_file():
        common["reported_csv"] = str(reported)
    ex = layout.executed

    def run(name, out, **extra):
        source = src / f"{name}.ipynb"
        # only the adaptive page reads the adaptive stage's files: a recomputed stage reruns it alone
        ctx = {k: v for k, v in (context or {}).items() if k != "adaptive" or name == "03_adaptive"}
        return NotebookRun(name, source, out, declared({**common, **extra}, source), context=ctx)

    first = [run("00_data", ex / "00_data.ipynb"), run("01_gap", ex / "01_gap.ipynb")]
    pages = [run("01_gap", ex / "gap" / f"{pid}.ipynb", participant=pid) for pid in dataset]
    for p in pages:
        p.name = f"01_gap ({p.parameters['participant']})"
    needs = {"02_geo_vs_euclidean": [GEO_SPLIT[0], *GEO_SPLIT[1]],
             "03_adaptive": ["P01"] + [p for cal, tests in ADAPTIVE_SPLITS.values() for p in (cal, *tests)]}
    skipped = {name: f"the data lack participant(s) {sorted(set(p for p in pids if p not in dataset))} of its splits"
               for name, pids in needs.items() if any(p not in dataset for p in pids)}
    rest = []
    if "02_geo_vs_euclidean" not in skipped:
        rest.append(run("02_geo_vs_euclidean", ex / "02_geo_vs_euclidean.ipynb"))
    if "03_adaptive" not in skipped:
        rest.append(run("03_adaptive", ex / "03_adaptive.ipynb", backbone=backbone, dinov2=dinov2,
                        stage1_stride=profile.stage1_stride, stage1_eval_stride=profile.stage1_eval_stride))
    index = NotebookRun("index", src / "index.ipynb", ex / "index.ipynb",
                        {"results_dir": str(layout.results), "tables_dir": str(layout.tables),
                         "figures_dir": str(layout.figures), "manifest": str(layout.manifest),
                         **({"reported_csv": common["reported_csv"]} if "reported_csv" in common else {})},
                        always=True)
    return [first, rest + pages, [index]], skipped   # the longest first: two run at a time


def data_digest(root: Path) -> str:
    """Names, sizes and modification times of the pose files under ``root`` (not their
    content: a changed or added video changes the digest without reading gigabytes)."""
    h = hashlib.sha256()
    for path in sorted(Path(root).rglob("*.json")):
        st = path.stat()
        h.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()


def run_context(root: Path, predictors: dict, reported: Path, adaptive: Path | None = None) -> dict:
    """What every notebook's results depend on beyond its parameters (``reported``: the
    paper's reported-numbers CSV; ``adaptive``: the adaptive stage's record, which changes
    whenever that stage recomputed)."""

    def digest(path):
        return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None and path.is_file() else None

    return {"data": data_digest(root),
            "predictors": {n: p.get("backend") or f"skipped: {p.get('error')}" for n, p in predictors.items()},
            "reported": digest(reported), "adaptive": digest(adaptive)}


def versions() -> dict:
    """Versions of the software that produced the numbers."""
    import importlib.metadata as md

    out = {"egocp": __version__, "python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "pandas", "torch", "kornia", "opencv-python-headless", "transformers",
                "numba", "papermill", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    try:
        import torch

        out["device"] = torch.cuda.get_device_name(0) if torch.cuda.is_available() else f"CPU ({os.cpu_count()} cores)"
    except Exception:  # pragma: no cover - torch is a dependency
        out["device"] = f"CPU ({os.cpu_count()} cores)"
    return out


# -- the command ---------------------------------------------------------------------------
def reproduce_study(data: str = "synthetic", profile: str = "default", output=None, scheduler: str | None = None,
                    workers: int | None = None, seed: int = 0, alpha: float = 0.1, backbone: str = "auto",
                    dinov2=None, install_weights: bool = True, notebooks: bool = True, site: bool = True,
                    real_data=None, resplits: int = 1000, project=".") -> int:
    """Run the study; returns the exit status (0: everything ran, 1: a predictor or a
    notebook failed).

    Every option is checked first (:func:`egocp.study.run.options.check_options`: a bad one
    is a ``ValueError`` naming it, before anything is generated or written). A predictor
    whose weights or packages are absent is skipped and reported; one that fails while it
    runs (the scheduler unreachable or lost, an error inside the predictor) stops the run
    after the predictions stage with status 1, the record (``results/run.json``,
    ``failed``) and the summary naming it.

    Parameters
    ----------
    project : str or Path
        The project folder: a checkout of the repository, whose ``notebooks/`` are executed
        and whose ``data/paper_reported.csv``, ``_quarto.yml``, ``index.qmd`` and
        ``paper/main.tex`` are used (default: the current directory). Without its notebooks a
        ``ValueError`` says so (with ``notebooks=False`` they are not needed).
    data : str
        ``"synthetic"`` or an EPIC-Fields root.
    profile : {"quick", "default", "full"}
    output : str or Path, optional
        Folder to write ``results/``, ``paper/tables``, ``paper/figures`` and
        ``data/synthetic`` into (default: ``project``).
    scheduler : str, optional
        Dask scheduler address for the predictions (``tcp://HOST:PORT``; a scheduler must
        answer there when the run starts).
    workers : int, optional
        Local prediction processes, >= 1 (default one per core).
    alpha : float
        Miscoverage level, in (0, 1).
    resplits : int
        Resplits of the real-estimator check, >= 1.
    backbone, dinov2
        Stage-1 backbone choice and a local DINOv2 folder (it must exist and hold
        ``config.json``; weights there that do not load are an error, not a fall back).
    real_data : str or Path, optional
        Folder with the real trajectories (default: ``shared/data/real`` beside the project
        folder, the workplace's layout): the TUM fr1/xyz estimate for the real-estimator
        resplits, and the TUM/KITTI ground truths for the real-data rank table
        (``results/adaptive_sigma_ranks_real.csv``); each is skipped with a note in
        ``run.json`` where absent.
    """
    t_start = time.time()
    opts = check_options(data=data, profile=profile, scheduler=scheduler, workers=workers, alpha=alpha,
                         resplits=resplits, seed=seed, backbone=backbone, dinov2=dinov2, real_data=real_data,
                         output=output)
    scheduler, workers, alpha, resplits, seed = opts.scheduler, opts.workers, opts.alpha, opts.resplits, opts.seed
    backbone, dinov2, real_data = opts.backbone, opts.dinov2, opts.real_data
    prof = get_profile(profile)
    project = check_project(project) if notebooks else Path(project).expanduser().resolve()
    if real_data is None:
        real_data = project.parent / "shared" / "data" / "real"
    layout = Layout(Path(output).resolve() if output else project, project)
    for folder in (layout.results, layout.tables, layout.figures, layout.executed):
        folder.mkdir(parents=True, exist_ok=True)
    stages: dict = {}
    manifest = {"profile": prof.name, "profile_budget": prof.budget, "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                "alpha": alpha, "seed": seed, "horizons": list(prof.horizons), "scheduler": scheduler,
                "versions": versions(), "stages": stages}

    _copy_project_files(layout)
    _log(f"egocp reproduce --profile {prof.name}: {prof.budget}")
    t0 = time.perf_counter()
    if "lightglue" in prof.predictor_configs:
        manifest["lightglue_weights"] = ensure_lightglue(install_weights)
    manifest["backbone"] = resolve_backbone(backbone, dinov2)   # dinov2: absolute (the notebooks run in notebooks/)
    stages["models"] = time.perf_counter() - t0
    _log(f"[1/6] models: LightGlue weights {'present' if manifest.get('lightglue_weights', {}).get('available') else 'absent'}, "
         f"Stage-1 backbone {manifest['backbone']['backbone']} ({manifest['backbone']['note']})")

    t0 = time.perf_counter()
    root, dataset = prepare_data(data, layout, prof, seed)
    stages["data"] = time.perf_counter() - t0
    manifest["data"] = {"kind": "synthetic" if data == "synthetic" else "EPIC-Fields", "root": str(root),
                        "participants": {pid: p.n_frames for pid, p in dataset.items()},
                        "videos": sum(len(p.videos) for p in dataset.values())}
    _log(f"[2/6] data: {manifest['data']['kind']} under {root}: {len(dataset)} participants, "
         f"{sum(manifest['data']['participants'].values())} registered frames")

    t0 = time.perf_counter()
    _log(f"[3/6] predictions ({', '.join(prof.predictors)}; k = {', '.join(map(str, prof.horizons))}), "
         f"cached under {layout.cache}")
    meta = None
    if data == "synthetic":
        from egocp.data.synthetic import read_metadata

        meta = read_metadata(root)
    ran: dict = {}
    manifest["predictors"] = run_predictions(dataset, prof, layout, workers, scheduler, anchors=True, meta=meta,
                                             keep=ran)
    manifest["anchors"] = str(layout.anchors)
    stages["predictions"] = time.perf_counter() - t0
    broken = {n: p["error"] for n, p in manifest["predictors"].items() if p.get("failed")}
    if broken:   # never "done" after a predictor failed: stop here, say what failed, exit 1
        return _stop(layout, manifest, t_start, [f"predictor {n}: {why}" for n, why in broken.items()])
    if data == "synthetic":
        manifest["world"] = world_report(root, dataset, manifest["predictors"])
    _real_resplits(manifest, layout, real_data, alpha, resplits, seed)
    manifest["real_ranks"] = _real_ranks(layout, real_data, dataset, meta, prof.horizons, alpha, seed)

    t0 = time.perf_counter()
    settings = AdaptiveSettings(alpha=alpha, horizons=prof.horizons, backbone=manifest["backbone"]["backbone"],
                                dinov2=dinov2, stage1_stride=prof.stage1_stride,
                                stage1_eval_stride=prof.stage1_eval_stride)
    manifest["adaptive"] = _adaptive_stage(layout, settings, dataset, ran, root, meta, manifest["predictors"])
    stages["adaptive"] = time.perf_counter() - t0
    del ran
    # the notebooks read the run's record (which predictors ran, on which data and profile)
    manifest["wall_seconds"] = time.time() - t_start
    manifest["runs"] = _run_history(layout, manifest)
    atomic_write_text(layout.manifest, json.dumps(manifest, indent=1, default=str))

    failed = []
    if notebooks:
        t0 = time.perf_counter()
        waves, skipped = notebook_runs(layout, prof, data, root, dataset, seed, alpha, workers,
                                       manifest["backbone"]["backbone"], dinov2,
                                       run_context(root, manifest["predictors"], layout.reported_csv,
                                                   layout.results / "adaptive.json"), real_data=real_data)
        manifest["skipped_sections"] = skipped
        for name, why in skipped.items():
            _log(f"  {name} skipped: {why}")
        manifest["site_config"] = _site_config_for(layout, waves)
        total = sum(len(w) for w in waves)
        bar = tqdm(total=total, desc="[5/6] notebooks", unit="notebook")
        runs_done = []
        parallel = max(1, min(2, os.cpu_count() or 1))
        for i, wave in enumerate(waves):
            if i == len(waves) - 1:   # the index page reads the manifest: write it first
                stages["notebooks"] = time.perf_counter() - t0
                manifest["wall_seconds"] = time.time() - t_start
                manifest["notebooks"] = _notebook_records(runs_done, layout)
                manifest["runs"] = _run_history(layout, manifest)
                atomic_write_text(layout.manifest, json.dumps(manifest, indent=1, default=str))
            with ThreadPoolExecutor(max_workers=parallel) as pool:
                for run in pool.map(execute, wave):
                    runs_done.append(run)
                    bar.update(1)
                    state = "reused" if run.reused else ("FAILED" if run.error else f"{run.seconds:.0f} s")
                    _log(f"  {run.name}: {state} -> {run.output}")
                    if run.error:
                        failed.append(run)
                        _log("    " + run.error.replace("\n", "\n    "))
        bar.close()
        stages["notebooks"] = time.perf_counter() - t0
        manifest["notebooks"] = _notebook_records(runs_done, layout)
    else:
        _log("[5/6] notebooks skipped (--skip-notebooks)")

    if not site:
        site_state = {"rendered": False, "message": "site not rendered (--no-site); `make site` renders it"}
    elif not notebooks or failed:
        site_state = {"rendered": False, "message": "site not rendered: the notebooks were skipped or one failed"}
    else:
        site_state = render_site(layout.output, layout.executed)
    manifest["site"] = site_state
    _log(f"[6/6] {site_state['message']}")
    manifest["wall_seconds"] = time.time() - t_start
    manifest["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    manifest["runs"] = _run_history(layout, manifest)
    atomic_write_text(layout.manifest, json.dumps(manifest, indent=1, default=str))
    _summary(layout, manifest, failed)
    return 1 if failed else 0


def _stop(layout: Layout, manifest: dict, t_start: float, failures: list) -> int:
    """End a run whose predictions stage failed: the record says what failed (``failed``),
    the summary names it, and the exit status is 1 (the cached predictions stay for a rerun)."""
    manifest["failed"] = failures
    manifest["wall_seconds"] = time.time() - t_start
    manifest["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    manifest["runs"] = _run_history(layout, manifest)
    atomic_write_text(layout.manifest, json.dumps(manifest, indent=1, default=str))
    lines = ["", f"egocp reproduce --profile {manifest['profile']}: FAILED in {manifest['wall_seconds']:.0f} s "
                 "(stopped after the predictions; nothing later ran)"]
    lines += [f"  FAILED {f}" for f in failures]
    lines.append(f"  record: {layout.manifest}")
    print("\n".join(lines))
    return 1


def _adaptive_stage(layout: Layout, settings, dataset: dict, ran: dict, root: Path, meta, predictors: dict) -> dict:
    """Difficulty models, every method's regions and the adaptive tables, stored under
    ``results/`` (:func:`egocp.study.run.adaptive.build_adaptive`); reused where the stored ones
    were made with the same settings, per-anchor table and library."""
    from egocp.study.run.adaptive import build_adaptive, load_adaptive, stale_reason

    anchors = ran.pop("__anchors__", None)
    missing = [p for p in settings.participants() if p not in dataset]
    if missing or anchors is None or not ran:
        why = (f"the data lack participant(s) {missing} of its splits" if missing else "no predictor ran")
        _log(f"[4/6] adaptive stage skipped: {why}")
        return {"skipped": why}
    why = stale_reason(layout.results, settings)
    stored = load_adaptive(layout.results, settings) if why is None else None
    if stored is not None:
        if stored.record.get("library") == library_fingerprint():
            _log(f"[4/6] adaptive stage: reused {layout.results / 'adaptive.json'}")
            return {"reused": True, "seconds": stored.record["seconds"]}
        why = "the library changed since"
    skipped = {n: p["error"] for n, p in predictors.items() if "error" in p}
    _log("[4/6] adaptive stage: difficulty models, every method's regions, Table 3"
         + (f" (stored stage not reused: {why})" if (layout.results / "adaptive.json").exists() else ""))
    record = build_adaptive(dataset, ran, anchors, settings, layout.results, layout.cache, root=root, meta=meta,
                            skipped=skipped, log=_log, extra={"library": library_fingerprint()})
    return {"reused": False, "seconds": record["seconds"], "recomputed_because": why}


def _site_config_for(layout: Layout, waves: list) -> dict:
    """Write ``_quarto.yml`` for the pages these runs make (:func:`egocp.study.run.site.site_config_for_runs`)."""
    out = site_config_for_runs(layout.output / "_quarto.yml", [r for wave in waves for r in wave])
    if out["rewritten"]:
        _log(f"  wrote {out['path']} for these pages (participants {', '.join(out['participants']) or 'none'}; "
             f"sections {', '.join(out['sections'])})")
    return out


def _copy_project_files(layout: Layout) -> None:
    """An ``--output`` folder other than the repository gets the site configuration and the
    paper source (where it has none), so ``quarto render`` and ``latexmk`` work there too."""
    if layout.output == layout.source:
        return
    for rel in ("_quarto.yml", "index.qmd", "paper/main.tex"):
        src, dst = layout.source / rel, layout.output / rel
        if src.is_file() and not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(dst, lambda tmp, src=src: shutil.copyfile(src, tmp))


def _run_history(layout: Layout, manifest: dict) -> list:
    """Earlier invocations on the same profile and data (whose cached work this one reused),
    then this one: ``[{started, wall_seconds, stages}]``, so the index can state the whole cost."""
    earlier = []
    try:
        previous = json.loads(layout.manifest.read_text())
    except (OSError, ValueError):
        previous = None
    if previous and previous.get("profile") == manifest["profile"] and \
            previous.get("data", {}).get("root") == manifest["data"]["root"]:
        earlier = [r for r in previous.get("runs", []) if r.get("started") != manifest["started"]]
    return earlier + [{"started": manifest["started"], "wall_seconds": manifest["wall_seconds"],
                       "stages": dict(manifest["stages"])}]


def _notebook_records(runs: list, layout: Layout) -> list:
    return [{"name": r.name, "output": str(r.output.relative_to(layout.output)), "seconds": r.seconds,
             "reused": r.reused, "kernel_starts": r.attempts, "error": r.error} for r in runs]


def _real_resplits(manifest: dict, layout: Layout, real_data, alpha: float, resplits: int, seed: int) -> None:
    """Random resplits of a real estimator's errors (TUM fr1/xyz), where the files exist."""
    if real_data is None:
        return
    from egocp.data.trajectories import read_tum
    from egocp.study.protocol import resplit_coverage
    from egocp.pairing import paired_scores

    real = Path(real_data)
    gt, est = real / "tum_fr1_xyz_groundtruth.txt", real / "tum_fr1_xyz_rgbdslam_estimate.txt"
    if not (gt.is_file() and est.is_file()):
        manifest["real_tum"] = {"skipped": f"trajectories not found under {real}"}
        return
    pairs = paired_scores(read_tum(est), read_tum(gt), "geodesic", name=str(est))
    table = resplit_coverage(pairs.scores, alpha=alpha, n_resplits=resplits, seed=seed, progress=True)
    path = layout.results / "real_tum_resplits.csv"
    atomic_write_text(path, table.to_csv(index=False))
    manifest["real_tum"] = {"pairs": int(len(pairs.scores)), "resplits": int(len(table)),
                            "mean_coverage": float(table.coverage.mean()),
                            "expected_coverage": float(table.expected_coverage.iloc[0]), "csv": str(path)}
    _log(f"  real estimator (TUM fr1/xyz RGBD-SLAM): {len(pairs.scores)} pairs, {len(table)} resplits, mean "
         f"coverage {table.coverage.mean():.4f} (exact expectation {table.expected_coverage.iloc[0]:.4f})")


def _real_ranks(layout: Layout, real_data, dataset: dict, meta, horizons, alpha: float, seed: int) -> dict:
    """The sigma methods on the real trajectories (``results/adaptive_sigma_ranks_real.csv``),
    or a note where the folder is absent (:func:`egocp.study.run.real_ranks.real_rank_stage`)."""
    from egocp.study.run.real_ranks import real_rank_stage

    return real_rank_stage(layout.results, real_data, dataset, meta, horizons=horizons, alpha=alpha, seed=seed,
                           log=_log)


def _summary(layout: Layout, manifest: dict, failed: list) -> None:
    rel = lambda p: os.path.relpath(p, Path.cwd())  # noqa: E731
    lines = ["", f"egocp reproduce --profile {manifest['profile']}: "
             + ("done" if not failed else f"{len(failed)} notebook(s) FAILED") + f" in {manifest['wall_seconds']:.0f} s"]
    for name in ("gap.csv", "geo_vs_euclidean.csv", "adaptive.csv", "run.json"):
        p = layout.results / name
        lines.append(f"  {rel(p)}" + ("" if p.is_file() else "  (missing)"))
    tables = sorted(layout.tables.glob("*.tex"))
    lines.append(f"  {rel(layout.tables)}/: {len(tables)} LaTeX tables")
    lines.append(f"  {rel(layout.figures)}/: {len(list(layout.figures.glob('*.png')))} figures (PNG + PDF)")
    lines.append(f"  {rel(layout.executed)}/: {len(list(layout.executed.rglob('*.ipynb')))} executed notebooks")
    lines.append("  " + manifest["site"]["message"])
    lines += [f"  stage {k}: {v:.0f} s" for k, v in manifest["stages"].items()]
    for r in failed:
        lines.append(f"  FAILED {r.name}: see {rel(r.output)}")
    print("\n".join(lines))
