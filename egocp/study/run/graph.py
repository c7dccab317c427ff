"""The study as one graph of stages: what each stage reads and writes, and the order they run in.

Every step of the study (data, predictions with the per-anchor table, the real-data checks,
the adaptive stage, Tables 1-3 with ``numbers.tex``, the paper's figures, the notebooks, the
site and the paper) is one :class:`Stage`, registered with :func:`stage`. A stage declares

- ``after``: the stages it needs (run before it, in the same process);
- ``reads`` and ``writes``: the files under the output folder it reads and writes, relative
  to it (``results/gap.csv``, ``paper/tables/numbers.tex``; a trailing ``/`` is a folder;
  ``*`` in a name is a pattern).

``egocp reproduce`` runs every stage whose outputs are not current (:func:`run_stages`); a
notebook asks for the stages it reads from (:func:`ensure`), which does the same for those and
what they need. Both paths call the same stage functions with the same cache and the same
rules: a predictor whose weights or packages are absent is skipped with its reason; one that
fails while it runs raises :class:`StageFailure` naming it.

A stage function takes the :class:`StudyRun` (options, profile, folders, the run record and
what earlier stages left in memory) and returns its entry of ``results/run.json`` (a dict, or
None for none). After each stage the run record is written atomically, with the stage's
seconds from one timer and the key its outputs were made with (:attr:`Stage.key`): a later
:func:`ensure` compares that key to decide whether the stored outputs are current.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from tqdm.auto import tqdm

from egocp.study.run import registry
from egocp.study.run.registry import Stage, StageFailure, stage

__all__ = ["Stage", "stage", "StageFailure", "StudyRun", "plan", "edges", "run_stages", "ensure", "stale_reason"]


def plan(targets=None) -> list:
    """The stages to run for ``targets`` (names; None: every stage), with every stage they
    need, in dependency order."""
    _load()
    if targets is None:
        return list(registry.STAGES.values())
    unknown = [t for t in targets if t not in registry.STAGES]
    if unknown:
        raise ValueError(f"stages {unknown}: not registered (known: {', '.join(registry.STAGES)})")
    need: set = set()

    def visit(name):
        if name not in need:
            need.add(name)
            for a in registry.STAGES[name].after:
                visit(a)

    for t in targets:
        visit(t)
    return [s for n, s in registry.STAGES.items() if n in need]


def edges() -> list:
    """The stage graph's edges, ``(before, stage)`` for every name in a stage's ``after``, in
    registration order: what ``docs/figures/stage_graph.svg`` draws (``docs/figures/stage_graph.py``
    writes it from here; a test compares the two)."""
    _load()
    return [(a, s.name) for s in registry.STAGES.values() for a in s.after]


def _load() -> None:
    """Import the modules that register the study's stages (once; by name, so that the stage
    modules, which import the registry, are not imported back from here)."""
    import importlib

    importlib.import_module("egocp.study.run.stages")


@dataclass
class StudyRun:
    """One run of the graph: its checked options, profile and folders, the record written to
    ``results/run.json``, and what the stages leave in memory for the stages after them.

    Attributes
    ----------
    options : egocp.study.run.options.ReproduceOptions
    profile : egocp.study.run.profiles.Profile
    layout : egocp.study.run.pipeline.Layout
    record : egocp.study.run.record.RunRecord
    memory : dict
        In-memory products: ``root`` (the data folder), ``dataset`` (participants), ``meta``
        (the synthetic metadata or None), ``predictions`` (``{name: {(video, k): Prediction}}``),
        ``anchors`` (the per-anchor table).
    overrides : dict
        Settings a notebook chose for one stage where they differ from the run's (``adaptive``:
        an :class:`~egocp.study.run.adaptive.AdaptiveSettings`); they enter that stage's key.
    log : callable
        Progress lines.
    progress : bool
        Progress bars of the long steps (off in a notebook, whose page would keep them).
    """

    options: object
    profile: object
    layout: object
    record: object
    memory: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)
    log: Callable = tqdm.write
    progress: bool = True

    def stored_record(self) -> dict:
        """The run record stored under ``results/run.json`` ({} where none is readable)."""
        try:
            out = json.loads(self.layout.manifest.read_text())
        except (OSError, ValueError):
            return {}
        return out if isinstance(out, dict) else {}

    def need(self, name: str):
        """The in-memory product ``name`` (see :attr:`memory`), running the stage that provides
        it where no earlier stage left it. A stage whose outputs are current runs without being
        recorded again (the data are read, predictions come from their cache); one that is not
        current runs as in :func:`run_stages`."""
        if name not in self.memory:
            _load()
            provider = next((s for s in registry.STAGES.values() if name in s.provides), None)
            if provider is None:
                raise KeyError(f"no stage provides {name!r}")
            for dep in plan([provider.name]):
                if dep is not provider and (not dep.provides or all(p in self.memory for p in dep.provides)):
                    continue
                if stale_reason(dep, self) is None:
                    dep.run(self)
                else:
                    _run_one(dep, self)
        return self.memory[name]


def _files(folder: Path, pattern: str) -> list:
    pattern = pattern.rstrip("?")
    if pattern.endswith("/"):
        base = folder / pattern.rstrip("/")
        return sorted(p for p in base.rglob("*") if p.is_file() and ".done" not in p.parts) if base.is_dir() else []
    if "*" in pattern:
        return sorted(folder.glob(pattern))
    return [folder / pattern]


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def stage_key(s: Stage, run: StudyRun) -> str:
    """A digest of what ``s``'s outputs depend on: its options (:attr:`Stage.key`), the content
    of the files it reads (a file rewritten with the same bytes changes nothing) and egocp's own
    code (an edited library makes every stage stale; the caches below the stages still hold)."""
    from egocp.study.run.runner import library_fingerprint

    h = hashlib.sha256(json.dumps({"key": s.key(run) if s.key else {}, "library": library_fingerprint()},
                                  sort_keys=True, default=str).encode())
    for pattern in s.reads:
        for path in _files(run.layout.output, pattern):
            rel = path.relative_to(run.layout.output)
            h.update(f"{rel}:{_digest(path) if path.is_file() else 'absent'}".encode())
    return h.hexdigest()


def stale_reason(s: Stage, run: StudyRun) -> str | None:
    """Why the stored outputs of ``s`` are not current for ``run`` (None where they are)."""
    done = run.stored_record().get("graph", {}).get(s.name)
    if not isinstance(done, dict):
        return f"{run.layout.manifest} records no finished {s.name} stage"
    missing = [w for w in s.writes if not w.endswith(("?", "/")) and "*" not in w
               and not (run.layout.output / w).exists()]
    if missing:
        return f"missing {', '.join(missing)}"
    if done.get("key") != stage_key(s, run):
        return f"its inputs or options changed since it finished ({done.get('finished', '?')})"
    return None


def _run_one(s: Stage, run: StudyRun) -> None:
    """Run stage ``s`` and record it; a :class:`StageFailure` is recorded under ``failed`` (the
    record written first) and raised again."""
    t0 = time.perf_counter()
    try:
        s.run(run)
    except StageFailure as exc:
        run.record.failed.extend(exc.failures)
        run.record.save(run.layout.manifest)
        raise
    seconds = time.perf_counter() - t0
    run.record.finish_stage(s.name, seconds, stage_key(s, run))
    run.record.save(run.layout.manifest)


def run_stages(run: StudyRun, targets=None, skip=()) -> list:
    """Run ``targets`` (None: every stage) and what they need, in order, each where its stored
    outputs are not current (:func:`stale_reason`; a stage marked ``always`` runs every time);
    the record is written after every stage that ran.

    Parameters
    ----------
    skip : iterable of str
        Stages left out (``--skip-notebooks``, ``--no-site``).

    Returns
    -------
    list of str
        The stages found current and not run (their record entries are the stored ones).

    Raises
    ------
    StageFailure
        From the stage that failed; the record, written first, names it under ``failed``.
    """
    current = []
    for s in plan(targets):
        if s.name in skip:
            continue
        if not s.always and stale_reason(s, run) is None:
            # current by the stored record: this run's record carries its entry on (the record
            # adopts the stored one only for the same options; the stage key decides here)
            done = run.record.graph.setdefault(s.name, dict(run.stored_record()["graph"][s.name]))
            run.log(f"stage {s.name}: current (outputs of {done.get('finished', '?')}), not run")
            current.append(s.name)
            continue
        _run_one(s, run)
    return current


def ensure(run: StudyRun, targets) -> list:
    """What a notebook asks for: the outputs of the stages ``targets`` current for ``run``.

    A stage whose outputs are current (:func:`stale_reason`) is not run; one that is not runs,
    after what it needs. Returns the names of the stages that ran: empty where everything was
    current, and then nothing is written.
    """
    ran = []
    for s in plan(targets):
        why = stale_reason(s, run)
        if why is None:
            continue
        run.log(f"stage {s.name}: {why}; running it")
        _run_one(s, run)
        ran.append(s.name)
    return ran
