"""Shared fixtures: the real trajectories in ../shared, one torch thread, hypothesis settings."""

import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from helpers import REAL as REAL_DATA

settings.register_profile("egocp", deadline=None, max_examples=200,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("egocp")


@pytest.fixture
def real_data() -> Path:
    """Folder of the real TUM/KITTI files; skips where the shared folder is absent."""
    if not (REAL_DATA / "tum_fr1_xyz_groundtruth.txt").is_file():
        pytest.skip(f"real trajectories not found at {REAL_DATA} (only in the project workspace)")
    return REAL_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def one_torch_thread():
    """Run the test on one torch thread and restore the thread count afterwards.

    Small CPU networks run fastest on one thread, and much faster when CI shares its cores;
    a module takes it for all its tests with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``.
    """
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


PROJECT = Path(__file__).resolve().parents[1]

#: The background quick reproduction of this session (see :func:`pytest_collection_modifyitems`).
_QUICK: dict = {}


def _uses_quick_study(item) -> bool:
    return "quick_study" in getattr(item, "fixturenames", ())


#: The modules whose tests read the quick reproduction (a new one that is not listed still
#: gets it, started after collection instead of before).
QUICK_STUDY_MODULES = ("test_notebook_adaptive.py", "test_notebook_data.py", "test_notebooks_study.py",
                       "test_reproduce.py")


def _may_read_quick_study(config) -> bool:
    """Whether this invocation collects a module that reads the quick reproduction: no
    arguments (the whole suite), a folder, or one of :data:`QUICK_STUDY_MODULES`."""
    if config.option.collectonly:
        return False
    args = [a.split("::")[0] for a in config.args] or ["."]
    return any(Path(a).is_dir() or Path(a).name in QUICK_STUDY_MODULES for a in args)


def pytest_configure(config):
    """Start ``egocp reproduce --profile quick`` before collection (about 20 s of imports)
    where this invocation may need it; :func:`pytest_collection_finish` stops it where no
    collected test does."""
    if _may_read_quick_study(config) and not _QUICK:
        _start_quick_study()
        _one_thread_each()


def pytest_collection_modifyitems(session, config, items):
    """Run the tests that read the quick reproduction last (started in the background by
    :func:`pytest_configure`, or here where it was not).

    The reproduction keeps about one core busy for five minutes while the other tests need
    about one core: started first it overlaps them instead of running before its readers. The
    other tests of a reader's module run with the rest; every group keeps its order.
    """
    if not any(_uses_quick_study(it) for it in items):
        return
    items.sort(key=_uses_quick_study)   # stable: the other tests of a reader's module run first, beside it
    if not _QUICK:
        _start_quick_study()
        _one_thread_each()


def pytest_collection_finish(session):
    """Stop a reproduction started before collection that no selected test reads (``-k``,
    ``-m`` or a module list without its readers)."""
    if _QUICK and not any(_uses_quick_study(it) for it in session.items):
        _stop_quick_study()


def _one_thread_each() -> None:
    """One BLAS/OpenMP thread in this process while the reproduction runs beside it.

    Two processes on two cores that each start a thread per core wait for each other's
    threads (measured: the suite took 633 s instead of about 400); one thread each shares the
    cores without waiting.
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:   # pragma: no cover - torch is a test dependency
        pass


def _start_quick_study() -> None:
    import os
    import shutil
    import subprocess
    import sys
    import tempfile
    import time

    try:
        import papermill  # noqa: F401
    except ImportError:
        return
    out = Path(tempfile.mkdtemp(prefix="egocp-quick-study-"))
    for name in ("_quarto.yml", "index.qmd"):
        shutil.copy(PROJECT / name, out / name)
    (out / "paper").mkdir()
    shutil.copy(PROJECT / "paper" / "main.tex", out / "paper" / "main.tex")
    cmd = [sys.executable, "-m", "egocp.cli", "reproduce", "--profile", "quick", "--project", str(PROJECT),
           "--output", str(out), "--resplits", "200"]
    log = open(out / "reproduce.log", "w+")
    # one thread per process (its prediction workers already use one): see _one_thread_each
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    _QUICK.update(root=out, cmd=cmd, log=log, t0=time.perf_counter(),
                  proc=subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True, env=env))
    threading.Thread(target=_note_the_end, args=(_QUICK["proc"], _QUICK["t0"]), daemon=True).start()


def _note_the_end(proc, t0: float) -> None:
    """Record when the background reproduction ended (for :func:`pytest_terminal_summary`)."""
    import time

    proc.wait()
    _TIMES["ended"] = time.perf_counter() - t0


#: Seconds from the start of the background reproduction: when it ended, and when its first
#: reader asked for it (the suite's longest path is whichever of the two is later).
_TIMES: dict = {}


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """How long the background quick reproduction took and when its readers first needed it."""
    if "ended" in _TIMES and "asked" in _TIMES:
        terminalreporter.write_line(f"egocp reproduce --profile quick in the background: {_TIMES['ended']:.0f} s; "
                                    f"its first reader asked for it at {_TIMES['asked']:.0f} s")


def pytest_unconfigure(config):
    """Stop a reproduction nobody waited for (a run stopped early) and remove its folder."""
    _stop_quick_study()


def _stop_quick_study() -> None:
    import shutil

    proc = _QUICK.get("proc")
    if proc is None:
        return
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except Exception:
            proc.kill()
    _QUICK["log"].close()
    shutil.rmtree(_QUICK["root"], ignore_errors=True)
    _QUICK.clear()


@pytest.fixture(scope="session")
def quick_study():
    """``egocp reproduce --profile quick`` once per test session, into a scratch project.

    Started in the background right after collection (:func:`pytest_collection_modifyitems`);
    this waits for it. The scratch folder gets copies of ``_quarto.yml``, ``index.qmd`` and
    ``paper/main.tex`` so that the site check and the paper build see exactly what a clone
    would. LightGlue weights come from the default torch hub (installed there by the run when
    absent, as ``make reproduce`` does).
    """
    pytest.importorskip("papermill")
    import subprocess
    import time

    if not _QUICK:   # collected without the hook (a plugin reordering or filtering late)
        _start_quick_study()
    _TIMES.setdefault("asked", time.perf_counter() - _QUICK["t0"])
    proc = _QUICK["proc"]
    try:
        proc.wait(timeout=1800)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("egocp reproduce --profile quick ran for more than 30 minutes")
    seconds = time.perf_counter() - _QUICK["t0"]
    log = _QUICK["log"]
    log.flush()
    log.seek(0)
    output = log.read()
    if proc.returncode != 0:
        pytest.fail(f"egocp reproduce --profile quick exited {proc.returncode}:\n{output[-8000:]}")
    out = _QUICK["root"]
    # stdout and stderr go to one log: the tests that read the run's messages read both
    return {"root": out, "results": out / "results", "tables": out / "paper" / "tables",
            "figures": out / "paper" / "figures", "pages": out / "results" / "notebooks",
            "stdout": output, "stderr": output, "seconds": seconds, "cmd": _QUICK["cmd"]}
