"""The registry of the study's stages: :class:`Stage`, :data:`STAGES` and the :func:`stage` decorator.

The stage modules (:mod:`egocp.study.run.stages`) register themselves here;
:mod:`egocp.study.run.graph` plans and runs what is registered.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["Stage", "STAGES", "stage", "StageFailure"]


class StageFailure(RuntimeError):
    """A stage could not finish (a predictor failed while it ran, a notebook failed): the run
    stops, exits with status 1 and names what failed (:attr:`failures`)."""

    def __init__(self, stage: str, failures: list):
        self.stage = stage
        self.failures = list(failures)
        super().__init__(f"stage {stage} failed: " + "; ".join(self.failures))


@dataclass(frozen=True)
class Stage:
    """One registered stage of the study.

    Attributes
    ----------
    name : str
        The stage's name (``"predictions"``), also its entry in ``run.json``'s ``graph``.
    run : callable
        ``run(study_run) -> None``: does the work, keeps its facts in the run record
        (``study_run.record.entries``) and what later stages compute from in
        ``study_run.memory``.
    after : tuple of str
        The stages it needs.
    reads, writes : tuple of str
        Files under the output folder (``folder/`` for a folder's files, ``*`` patterns, and a
        trailing ``?`` for an output the stage writes only where its inputs exist).
    key : callable or None
        ``key(study_run) -> dict``: the options its outputs depend on; default: none.
    provides : tuple of str
        The :attr:`StudyRun.memory` entries it leaves (:meth:`StudyRun.need` runs it for them).
    always : bool
        Run every time (a stage whose own bookkeeping decides what to redo: the notebooks).
    doc : str
        The first line of the stage function's docstring.
    """

    name: str
    run: Callable
    after: tuple = ()
    reads: tuple = ()
    writes: tuple = ()
    key: Callable | None = None
    provides: tuple = ()
    doc: str = ""
    always: bool = False


#: ``{name: Stage}`` in registration (and dependency) order.
STAGES: dict[str, Stage] = {}


def stage(name: str, *, after=(), reads=(), writes=(), key=None, provides=(), always: bool = False):
    """Decorator: register a function as the stage ``name`` (see :class:`Stage`).

    A stage that needs one not registered yet is refused: stages are registered in an order
    their dependencies allow, so the graph has no cycle by construction.
    """
    unknown = [a for a in after if a not in STAGES]
    if unknown:
        raise ValueError(f"stage {name!r}: after {unknown} are not registered stages (known: {', '.join(STAGES)})")

    def register(func):
        STAGES[name] = Stage(name, func, tuple(after), tuple(reads), tuple(writes), key, tuple(provides),
                             (func.__doc__ or "").strip().split("\n")[0], always)
        return func

    return register
