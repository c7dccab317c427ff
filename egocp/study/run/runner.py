"""The papermill runner: execute a notebook in a child process, once per change.

A :class:`NotebookRun` is one execution of a source notebook with parameters into an output
notebook. :func:`execute` runs it with papermill in a child process unless the same notebook,
parameters, run context and egocp code already ran to completion (a marker under
``.done/`` records the fingerprint); a kernel that dies before its first cell is started
again, a failure inside the notebook never is. :func:`declared` keeps only the parameters a
notebook's ``parameters`` cell declares.
"""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm.auto import tqdm

from egocp import __version__
from egocp._io import atomic_write_text

__all__ = ["NotebookRun", "execute", "declared", "library_fingerprint", "kernel_never_started",
           "KERNEL_START_FAILURES"]


def _log(msg: str) -> None:
    tqdm.write(msg)


@dataclass
class NotebookRun:
    """One papermill execution: ``source`` with ``parameters`` into ``output``."""

    name: str
    source: Path
    output: Path
    parameters: dict
    seconds: float = 0.0
    reused: bool = False
    error: str | None = None
    always: bool = False   # rerun even when nothing changed (the index reads the wall times)
    attempts: int = 0      # kernel starts this execution took (see :func:`execute`)
    #: What the results depend on beyond the parameters: which predictors ran with which
    #: backend, a digest of the data, the reported numbers (see :func:`run_context`).
    context: dict = field(default_factory=dict)

    @property
    def marker(self) -> Path:
        return self.output.parent / ".done" / f"{self.output.stem}.json"

    def fingerprint(self) -> str:
        """Hash of the notebook, its parameters (less ``workers``, which changes no number),
        the run context and the egocp code it runs."""
        h = hashlib.sha256(self.source.read_bytes())
        params = {k: v for k, v in self.parameters.items() if k != "workers"}
        h.update(json.dumps(params, sort_keys=True, default=str).encode())
        h.update(json.dumps(self.context, sort_keys=True, default=str).encode())
        h.update(library_fingerprint().encode())
        return h.hexdigest()

    def is_done(self) -> bool:
        if self.always or not (self.output.is_file() and self.marker.is_file()):
            return False
        try:
            marker = json.loads(self.marker.read_text())
        except (OSError, ValueError):
            return False
        # a marker that is not an object (hand-edited, another tool's) means "not done": rerun
        return isinstance(marker, dict) and marker.get("fingerprint") == self.fingerprint()


@functools.lru_cache(maxsize=None)
@functools.lru_cache(maxsize=1)
def library_fingerprint() -> str:
    """Hash of egocp's own source files: an edited library reruns the notebooks (once per
    process: the code a process runs does not change under it)."""
    h = hashlib.sha256(__version__.encode())
    import egocp

    package = Path(egocp.__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: What papermill prints when the kernel never came up. jupyter_client picks free ports, closes
#: them and hands them to the kernel; a kernel started at the same moment can take one first and
#: the loser dies before its first reply (jupyter/jupyter_client#154, nteract/papermill#511).
KERNEL_START_FAILURES = ("Kernel died before replying to kernel_info", "Kernel didn't respond in",
                         "Address already in use")


def kernel_never_started(stderr: str, output: Path) -> bool:
    """True when papermill failed before the kernel ran any cell (so rerunning is safe).

    Parameters
    ----------
    stderr : str
        What the papermill process printed on standard error.
    output : Path
        The notebook papermill was writing (absent when it failed before writing it).
    """
    if not any(sign in stderr for sign in KERNEL_START_FAILURES):
        return False
    if not output.is_file():
        return True
    try:
        cells = json.loads(output.read_text()).get("cells", [])
    except (OSError, ValueError):
        return True
    return all(c.get("execution_count") is None for c in cells if c.get("cell_type") == "code")


def execute(run: NotebookRun, start_timeout: int = 300, start_attempts: int = 3) -> NotebookRun:
    """Execute one notebook with papermill in a child process (unless already done).

    A kernel that dies before running any cell is started again, up to ``start_attempts`` times
    in all; a failure inside the notebook is never retried. Papermill's whole standard error of
    the last attempt is kept next to the marker (``.done/<name>.log``).
    """
    if run.is_done():
        run.reused = True
        return run
    fingerprint = run.fingerprint()   # of what this execution starts from
    run.output.parent.mkdir(parents=True, exist_ok=True)
    run.marker.unlink(missing_ok=True)
    params = run.output.parent / ".done" / f"{run.output.stem}.parameters.json"
    log = run.marker.with_suffix(".log")
    atomic_write_text(params, json.dumps(run.parameters, indent=1, default=str))
    cmd = [sys.executable, "-m", "papermill", str(run.source), str(run.output), "-f", str(params),
           "--cwd", str(run.source.parent), "--no-progress-bar", "--start-timeout", str(start_timeout)]
    t0 = time.perf_counter()
    for attempt in range(1, start_attempts + 1):
        run.attempts = attempt
        run.output.unlink(missing_ok=True)   # an earlier run's notebook must not pass for this one's
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode == 0 or not kernel_never_started(proc.stderr or "", run.output):
            break
        if attempt < start_attempts:
            _log(f"  {run.name}: the kernel did not start (attempt {attempt} of {start_attempts}); "
                 "starting it again")
            time.sleep(0.5 * attempt)
    run.seconds = time.perf_counter() - t0
    atomic_write_text(log, proc.stderr or "")
    if proc.returncode != 0:
        tail = [ln for ln in (proc.stderr or "").splitlines() if ln.strip()][-12:]
        run.error = ("\n".join(tail) or f"papermill exited with status {proc.returncode}") + f"\n(full log: {log})"
        return run
    atomic_write_text(run.marker, json.dumps({"fingerprint": fingerprint, "seconds": run.seconds,
                                              "attempts": run.attempts,
                                              "finished": time.strftime("%Y-%m-%d %H:%M:%S")}))
    return run


@functools.lru_cache(maxsize=None)
def _declared_names(notebook: str) -> frozenset:
    import papermill

    return frozenset(papermill.inspect_notebook(notebook))


def declared(parameters: dict, notebook: Path) -> dict:
    """The entries of ``parameters`` that ``notebook``'s parameters cell declares."""
    names = _declared_names(str(notebook))
    return {k: v for k, v in parameters.items() if k in names}
