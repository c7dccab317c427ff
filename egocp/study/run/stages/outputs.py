"""The stages a reader opens: the executed notebooks, the site and the paper.

The notebooks (``00_data``, ``01_gap`` and one ``01_gap`` page per participant, ``02``,
``03``, and last the ``index`` page) are executed by papermill into ``results/notebooks``; a
notebook whose source, parameters, run context and library are unchanged since its last
successful run is not run again (:mod:`egocp.study.run.runner`). They read the stages' files
and write none: the stage compares every file of the results (less the pages and the run
record), the paper and the synthetic data before and after the pages ran, and records and
warns of any a page created, changed or removed (``notebooks_wrote`` in ``results/run.json``).
The site is rendered by Quarto where it is on PATH, else built as static HTML
(:mod:`egocp.study.run.static_site`); the paper is built where ``latexmk`` is installed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from tqdm.auto import tqdm

from egocp.study.run.registry import StageFailure, stage
from egocp.study.run.pipeline import data_digest
from egocp.study.run.stages.adaptive import adaptive_settings
from egocp.study.run.stages.inputs import data_root
from egocp.study.run.stages.real import real_folder

__all__ = ["notebook_runs", "run_context", "notebooks_stage", "site_stage", "paper_stage", "section_needs",
           "site_texts", "watched_files", "files_written"]

def section_needs() -> dict:
    """The participants each section's splits need (the section is skipped where the data lack one)."""
    from egocp.study.protocol import ADAPTIVE_SPLITS, GEO_SPLIT

    return {"02_geo_vs_euclidean": [GEO_SPLIT[0], *GEO_SPLIT[1]],
            "03_adaptive": ["P01"] + [p for cal, tests in ADAPTIVE_SPLITS.values() for p in (cal, *tests)]}


def notebook_runs(run) -> tuple[list, dict]:
    """The notebook executions of ``run``, in waves (runs of one wave are independent of each
    other), and the sections skipped because the data lack the participants of their splits."""
    from egocp.study.run.runner import NotebookRun, declared

    layout, o, prof = run.layout, run.options, run.profile
    participants = list(run.record.entries["data"]["participants"])
    src = layout.notebooks_src
    real = real_folder(run)
    common = {**prof.notebook_parameters(), "alpha": o.alpha, "seed": o.seed, "workers": o.workers,
              "cache_dir": str(layout.cache), "results_dir": str(layout.results),
              "real_data": str(real) if real else None, "backbone": o.backbone, "dinov2": o.dinov2}
    if o.data == "synthetic":
        common.update(data="synthetic", synthetic_root=str(data_root(run)))
    else:
        common.update(data=str(data_root(run)))
    if layout.reported_csv.is_file():
        common["reported_csv"] = str(layout.reported_csv)
    ex = layout.executed
    context = run_context(run)

    def make(name, out, **extra):
        source = src / f"{name}.ipynb"
        # only the adaptive page reads the adaptive stage's files: a recomputed stage reruns it alone
        ctx = {k: v for k, v in context.items() if k != "adaptive" or name == "03_adaptive"}
        return NotebookRun(name, source, out, declared({**common, **extra}, source), context=ctx)

    first = [make("00_data", ex / "00_data.ipynb"), make("01_gap", ex / "01_gap.ipynb")]
    own = [p for p in participants if prof.participant_pages is None or p in prof.participant_pages]
    pages = [make("01_gap", ex / "gap" / f"{pid}.ipynb", participant=pid) for pid in own]
    for p in pages:
        p.name = f"01_gap ({p.parameters['participant']})"
    skipped = {name: f"the data lack participant(s) {sorted(set(p for p in pids if p not in participants))} of "
                     "its splits"
               for name, pids in section_needs().items() if any(p not in participants for p in pids)}
    extra = {"03_adaptive": {"stage1_stride": prof.stage1_stride, "stage1_eval_stride": prof.stage1_eval_stride}}
    rest = [make(name, ex / f"{name}.ipynb", **extra.get(name, {}))
            for name in ("02_geo_vs_euclidean", "03_adaptive") if name not in skipped]
    index = NotebookRun("index", src / "index.ipynb", ex / "index.ipynb",
                        declared({"results_dir": str(layout.results), "tables_dir": str(layout.tables),
                                  "figures_dir": str(layout.figures), "manifest": str(layout.manifest),
                                  **({"reported_csv": common["reported_csv"]} if "reported_csv" in common else {})},
                                 src / "index.ipynb"), always=True)
    return [first, rest + pages, [index]], skipped   # the longest first: two run at a time


def run_context(run) -> dict:
    """What every notebook's results depend on beyond its parameters: the data, which predictors
    ran, the paper's reported numbers and the adaptive stage's record (which changes whenever
    that stage recomputed)."""

    def digest(path):
        return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None and path.is_file() else None

    predictors = run.record.entries.get("predictors", {})
    return {"data": data_digest(data_root(run)),
            "predictors": {n: p.get("backend") or f"skipped: {p.get('error')}" for n, p in predictors.items()},
            "reported": digest(run.layout.reported_csv), "adaptive": digest(run.layout.results / "adaptive.json")}


def _notebook_records(runs: list, layout) -> list:
    return [{"name": r.name, "output": str(r.output.relative_to(layout.output)), "seconds": r.seconds,
             "reused": r.reused, "kernel_starts": r.attempts, "error": r.error} for r in runs]


def watched_files(run) -> dict:
    """What the pages must only read: every file under the results (less the executed pages
    and the run record, which the stage itself writes), ``paper/`` and the data where they lie
    in the output folder (the synthetic set; a user's EPIC-Fields folder, which may hold
    millions of frames, is not walked).

    Parameters
    ----------
    run : egocp.study.run.graph.StudyRun

    Returns
    -------
    dict of str to tuple
        ``{path: (size in bytes, modification time in ns, inode)}``, the path relative to the
        output folder: a file replaced changes its inode, one rewritten in place with the same
        bytes its modification time. Links are not followed.
    """
    layout = run.layout
    data = data_root(run)
    folders = [layout.results, layout.output / "paper"] + ([data] if layout.output in data.parents else [])
    states = {}
    for folder in folders:
        if not folder.is_dir():
            continue
        for path in folder.rglob("*"):
            if path == layout.manifest or layout.executed in path.parents:
                continue
            try:
                st = path.lstat()
            except OSError:   # removed while we looked: the comparison after sees it gone
                continue
            if not stat.S_ISDIR(st.st_mode):
                states[str(path.relative_to(layout.output))] = (st.st_size, st.st_mtime_ns, st.st_ino)
    return states


def files_written(before: dict, after: dict) -> list:
    """What changed between two snapshots of :func:`watched_files`.

    Returns
    -------
    list of str
        ``"created: path"``, ``"changed: path"`` or ``"removed: path"``, sorted by path.
    """
    created = [f"created: {p}" for p in after if p not in before]
    removed = [f"removed: {p}" for p in before if p not in after]
    changed = [f"changed: {p}" for p in after if p in before and after[p] != before[p]]
    return sorted(created + changed + removed, key=lambda line: line.split(": ", 1)[1])


def _notebooks_key(run) -> dict:
    o = run.options
    return {"alpha": o.alpha, "seed": o.seed, "profile": run.profile.notebook_parameters(),
            "settings": adaptive_settings(run).to_json()}


@stage("notebooks", after=("figures",), key=_notebooks_key, writes=("results/notebooks/index.ipynb",), always=True)
def notebooks_stage(run) -> None:
    """Every study notebook executed by papermill into ``results/notebooks`` (the site's pages)."""
    from egocp.study.run.runner import execute
    from egocp.study.run.site import site_config_for_runs

    layout, entries = run.layout, run.record.entries
    waves, skipped = notebook_runs(run)
    entries["skipped_sections"] = skipped
    for name, why in skipped.items():
        run.log(f"  {name} skipped: {why}")
    out = site_config_for_runs(layout.output / "_quarto.yml", [r for wave in waves for r in wave])
    if out["rewritten"]:
        run.log(f"  wrote {out['path']} for these pages (participants {', '.join(out['participants']) or 'none'}; "
                f"sections {', '.join(out['sections'])})")
    entries["site_config"] = out
    bar = tqdm(total=sum(len(w) for w in waves), desc="notebooks", unit="notebook")
    done, failed = [], []
    before = watched_files(run)
    parallel = max(1, min(2, os.cpu_count() or 1))
    for i, wave in enumerate(waves):
        if i == len(waves) - 1:   # the index page reads the record's notebooks: write it first
            entries["notebooks"] = _notebook_records(done, layout)
            entries["notebooks_wrote"] = files_written(before, watched_files(run))   # this run's, so far
            run.record.save(layout.manifest)
        with ThreadPoolExecutor(max_workers=parallel) as pool:
            for nb in pool.map(execute, wave):
                done.append(nb)
                bar.update(1)
                state = "reused" if nb.reused else ("FAILED" if nb.error else f"{nb.seconds:.0f} s")
                run.log(f"  {nb.name}: {state} -> {nb.output}")
                if nb.error:
                    failed.append(nb)
                    run.log("    " + nb.error.replace("\n", "\n    "))
    bar.close()
    entries["notebooks"] = _notebook_records(done, layout)
    entries["notebooks_wrote"] = wrote = files_written(before, watched_files(run))
    if wrote:
        from egocp.study.pages.overview_text import WROTE_WHY

        run.log(f"  WARNING: the pages wrote {len(wrote)} file(s) they should only read ({WROTE_WHY}): "
                f"{'; '.join(wrote[:5])}"
                + (" ..." if len(wrote) > 5 else ""))
    if failed:
        raise StageFailure("notebooks", [f"notebook {nb.name}: see {nb.output}" for nb in failed])


def site_texts(run) -> dict:
    """The front page's texts: ``results/site_headline.md`` (the headline figure and its
    sentence) and ``results/site_index.md`` (what ran, the paper's numbers against this run's,
    the findings), from the stored tables and the run record."""
    from egocp.study.pages import overview, overview_text
    from egocp.study.report.paper_text import finding_sentences

    results, figures = run.layout.results, run.layout.figures
    record = run.record.to_json()
    alpha = record.get("alpha", 0.1)
    headline = overview.read_result(results / "adaptive_headline.csv")
    compare = overview.read_result(results / "reported_vs_reproduced.csv")
    by_table = overview.compare_summary(compare) if compare is not None else None
    warnings = overview_text.run_warnings(record)
    summary = overview_text.summary_markdown(record, by_table, warnings, run.layout.executed, run.layout.output,
                                             findings=finding_sentences(results, alpha))
    return {"site_headline.md": overview_text.headline_markdown(headline, figures / "index_headline.png", alpha,
                                                                run.layout.output) + "\n",
            "site_index.md": summary + "\n"}


@stage("site", after=("notebooks",), key=lambda run: {"site": run.options.site}, reads=("results/notebooks/",),
       writes=("results/site_headline.md", "results/site_index.md", "_site/index.html"))
def site_stage(run) -> None:
    """The front page's texts, then the site: ``quarto render`` where Quarto is on PATH, else the
    static HTML site (``_site/index.html``)."""
    from egocp.study.report.files import write_text
    from egocp.study.run.site import render_site
    from egocp.study.run.static_site import build_static_site

    for name, text in site_texts(run).items():
        write_text(text, run.layout.results / name)
    state = render_site(run.layout.output, run.layout.executed) if shutil.which("quarto") else None
    if state is None or not state["rendered"]:
        pages = build_static_site(run.layout.output)
        why = "quarto is not on PATH" if state is None else state["message"].splitlines()[0]
        state = {"rendered": True, "static": True, "index": str(pages[0]),
                 "message": f"{why}: built the static site instead ({len(pages)} pages); open {pages[0]}"}
    else:
        state["index"] = str(run.layout.output / "_site" / "index.html")
    run.record.entries["site"] = state
    run.log(f"  {state['message']}")


@stage("paper", after=("figures", "real-motion", "world-motion"), key=lambda run: {"paper": run.options.paper},
       reads=("paper/tables/", "paper/figures/", "paper/main.tex"), writes=("paper/main.pdf?",))
def paper_stage(run) -> None:
    """``paper/main.pdf`` from ``paper/main.tex``, the tables and the figures, where ``latexmk`` is
    installed (a note in ``run.json`` where it is not)."""
    paper = run.layout.output / "paper"
    latexmk = shutil.which("latexmk")
    if latexmk is None or not (paper / "main.tex").is_file():
        why = "latexmk is not installed" if latexmk is None else f"no {paper / 'main.tex'}"
        run.record.entries["paper"] = {"built": False, "message": f"paper not built: {why} (`make paper` builds it)"}
        run.log(f"  {run.record.entries['paper']['message']}")
        return
    proc = subprocess.run([latexmk, "-pdf", "-interaction=nonstopmode", "-halt-on-error", "main.tex"], cwd=paper,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join(proc.stdout.splitlines()[-15:])
        raise StageFailure("paper", [f"latexmk failed in {paper} (see {paper / 'main.log'}):\n{tail}"])
    run.record.entries["paper"] = {"built": True, "pdf": str(paper / "main.pdf"),
                                   "message": f"paper built: {paper / 'main.pdf'}"}
    run.log(f"  {run.record.entries['paper']['message']}")
