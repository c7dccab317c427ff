"""``egocp reproduce``: the whole study, from data to tables, figures, executed notebooks, site and paper.

:func:`reproduce_study` runs every stage of the study's graph (:mod:`egocp.study.run.graph`;
the stages and what each reads and writes: :mod:`egocp.study.run.stages`) in dependency order.
A stage whose stored outputs are current for the options, its inputs and egocp's code is not
run again; one that runs reuses what an earlier, possibly interrupted, run finished (the
prediction and embedding caches, the stored adaptive stage, notebooks whose inputs did not
change).
``results/run.json`` (:class:`~egocp.study.run.record.RunRecord`) records what ran: profile,
data, backends, versions and the seconds of every stage, written atomically after each stage.
The last lines printed name what to open: the site's ``index.html`` and, where ``latexmk`` is
installed, ``paper/main.pdf``.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import shutil
import time
from pathlib import Path

from tqdm.auto import tqdm

from egocp import __version__
from egocp._io import atomic_write
from egocp.study.run.graph import StageFailure, StudyRun, run_stages
from egocp.study.run.options import ReproduceOptions
from egocp.study.run.pipeline import Layout, check_project
from egocp.study.run.profiles import get_profile
from egocp.study.run.record import RunRecord

__all__ = ["Layout", "reproduce_study", "study_run", "versions"]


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


def study_run(options: ReproduceOptions, profile=None, log=tqdm.write, record: RunRecord | None = None) -> StudyRun:
    """The :class:`~egocp.study.run.graph.StudyRun` of checked ``options``: profile, folders and
    the run record (``record``, else a new one; ``profile`` replaces the named one: a notebook's
    own frames or horizons)."""
    prof = profile or get_profile(options.profile)
    project = Path(options.project).expanduser().resolve()
    layout = Layout(Path(options.output).expanduser().resolve() if options.output else project, project)
    if record is None:
        record = RunRecord(profile=prof.name, profile_budget=prof.budget, started=time.strftime("%Y-%m-%d %H:%M:%S"),
                           alpha=options.alpha, seed=options.seed, horizons=list(prof.horizons),
                           scheduler=options.scheduler, versions=versions())
    return StudyRun(options, prof, layout, record, log=log)


def reproduce_study(options: ReproduceOptions) -> RunRecord:
    """Run the study: every stage of the graph, in order.

    Every option is checked first (:meth:`ReproduceOptions.checked`: a bad one is a
    ``ValueError`` naming it, before anything is generated or written). A predictor whose
    weights or packages are absent is skipped and reported; one that fails while it runs (the
    scheduler unreachable or lost, an error inside the predictor) stops the run after the
    predictions stage; a notebook that fails stops it after the notebooks. The record then
    names what failed (``failed``) and :attr:`RunRecord.status` is 1.

    Parameters
    ----------
    options : ReproduceOptions
        ``project`` is the project folder: a checkout of the repository, whose ``notebooks/``
        are executed and whose ``data/paper_reported.csv``, ``_quarto.yml``, ``index.qmd`` and
        ``paper/main.tex`` are used; outputs go below ``output`` (default: ``project``).
        ``real_data`` left None is ``shared/data/real`` beside the project folder.

    Returns
    -------
    RunRecord
        What ran, as written to ``results/run.json``; ``status`` 0 where everything ran.
    """
    options = options.checked()
    if options.notebooks:
        check_project(options.project)
    run = study_run(options)
    layout = run.layout
    for folder in (layout.results, layout.tables, layout.figures, layout.executed):
        folder.mkdir(parents=True, exist_ok=True)
    run.record.entries["options"] = dataclasses.asdict(options)
    run.record.entries["output_folder"] = str(layout.output)
    run.record.adopt(run.stored_record(), run.record.entries["options"])
    _copy_project_files(layout)
    run.log(f"egocp reproduce --profile {run.profile.name}: {run.profile.budget}")
    skip = [name for name, on in (("notebooks", options.notebooks), ("site", options.site and options.notebooks),
                                  ("paper", options.paper)) if not on]
    try:
        current = run_stages(run, skip=skip)
    except StageFailure as exc:
        _finish(run)
        _summary(run, stopped_after=exc.stage)
        return run.record
    _finish(run)
    _summary(run, current=current)
    return run.record


def _finish(run: StudyRun) -> None:
    run.record.finished = time.strftime("%Y-%m-%d %H:%M:%S")
    run.record.save(run.layout.manifest)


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


def _summary(run: StudyRun, stopped_after: str | None = None, current=()) -> None:
    """What the run made, the seconds of each stage, and last the paths to open."""
    rel = lambda p: os.path.relpath(p, Path.cwd())  # noqa: E731
    layout, rec = run.layout, run.record
    if stopped_after is not None:
        lines = ["", f"egocp reproduce --profile {rec.profile}: FAILED in {rec.wall_seconds:.0f} s "
                     f"(stopped after the {stopped_after} stage; nothing later ran)"]
        lines += [f"  FAILED {f}" for f in rec.failed]
        lines.append(f"  record: {layout.manifest}")
        print("\n".join(lines))
        return
    lines = ["", f"egocp reproduce --profile {rec.profile}: done in {rec.wall_seconds:.0f} s"]
    for name in ("gap.csv", "geo_vs_euclidean.csv", "adaptive.csv", "run.json"):
        p = layout.results / name
        lines.append(f"  {rel(p)}" + ("" if p.is_file() else "  (missing)"))
    lines.append(f"  {rel(layout.tables)}/: {len(list(layout.tables.glob('*.tex')))} LaTeX tables")
    lines.append(f"  {rel(layout.figures)}/: {len(list(layout.figures.glob('*.png')))} figures (PNG + PDF)")
    lines.append(f"  {rel(layout.executed)}/: {len(list(layout.executed.rglob('*.ipynb')))} executed notebooks")
    lines += [f"  stage {k}: {v:.0f} s" for k, v in rec.stages.items()]
    if current:
        lines.append(f"  current, not run: {', '.join(current)}")
    site, paper = rec.entries.get("site"), rec.entries.get("paper")
    lines.append("open:")
    if site and site.get("index"):
        lines.append(f"  site:  {site['index']}")
    else:
        lines.append("  site:  not built (--no-site or --skip-notebooks; `make site` builds it)")
    if paper and paper.get("built"):
        lines.append(f"  paper: {paper['pdf']}")
    elif paper:
        lines.append(f"  paper: {paper['message']}")
    print("\n".join(lines))
